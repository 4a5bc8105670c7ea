"""``ngsim-gail expert {train,sample}``, ``train``, ``plot`` and ``sweep``: the learning core's commands.

Exit codes: 0 success, 2 bad input (unknown env / algo / preset, wrong or corrupt file, occupied run
directory), 1 a run that diverged (NaN) or failed otherwise.

``python -m ngsim_gail.cli.core`` runs the same commands without the other parts' parsers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ngsim_gail.base.errors import RunFailedError
from ngsim_gail.base.guard import Parser, file_name, positive_int, run_command, seed
from ngsim_gail.core.config import IMITATION_ALGOS, PRESETS, ConfigError, build_config, parse_overrides
from ngsim_gail.core.rollout import base_env_id

PROG = "ngsim-gail"


def _train(args: argparse.Namespace, algo: str) -> int:
    from ngsim_gail.core.trainer import Trainer

    cfg = build_config(algo, args.env, args.seed, args.preset, args.steps, args.num_envs, args.vector_env,
                       args.set)
    out = Path(args.out or f"runs/{algo}-{base_env_id(args.env)}-s{args.seed}")
    expert = getattr(args, "expert", None)
    trainer = (Trainer.resume(out, cfg, expert) if args.resume else
               Trainer.new(cfg, out, expert, force=args.force))
    print(f"run {out}: {algo} on {cfg.env_id}, seed {cfg.seed}, {cfg.total_env_steps} env steps, "
          f"{cfg.num_envs} {cfg.vector_env} envs", flush=True)
    row = trainer.train()
    if row is not None:
        print(f"done: iteration {row['iteration']}, {row['env_steps']} env steps, true return "
              f"{row['true_return']:.1f}, scaled {row['scaled_return']:.3f}; checkpoint {trainer.ckpt_path}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    if args.algo not in IMITATION_ALGOS:
        raise ConfigError(f"unknown algo {args.algo!r}: expected one of {', '.join(IMITATION_ALGOS)} "
                          f"(use 'ngsim-gail expert train' for TRPO on the true reward)")
    if not args.expert and not args.resume:
        raise ConfigError("--expert FILE is required")
    return _train(args, args.algo)


def _train_sac(args: argparse.Namespace) -> int:
    from ngsim_gail.core.sac import train_sac_expert  # SB3 only when asked for (the 'experts' extra)

    given = [flag for flag, value in (("--preset", args.preset), ("--num-envs", args.num_envs),
                                      ("--vector-env", args.vector_env)) if value is not None]
    if given:
        raise ConfigError(f"{', '.join(given)}: not used by --algo sac (it takes --set KEY=VALUE, SACConfig's fields)")
    out = Path(args.out or f"runs/sac-{base_env_id(args.env)}-s{args.seed}")
    train_sac_expert(args.env, args.seed, args.steps, out, resume=args.resume, force=args.force,
                     overrides=parse_overrides(args.set))
    return 0


def _cmd_expert_train(args: argparse.Namespace) -> int:
    if args.algo == "sac":
        return _train_sac(args)
    return _train(args, "trpo")


def _cmd_expert_sample(args: argparse.Namespace) -> int:
    from ngsim_gail.core.experts import sample_expert

    data = sample_expert(args.checkpoint, args.trajectories, args.out, seed=args.seed,
                         deterministic=not args.stochastic, force=args.force, env_id=args.env)
    print(f"wrote {args.out}: {data.num_episodes} trajectories, {len(data.observations)} steps of "
          f"{data.env_id}; expert mean return {data.mean_return:.1f} "
          f"(std {data.episode_returns.std():.1f})")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from ngsim_gail.core.plot import plot_runs

    path = plot_runs(args.run_dirs, args.out, metric=args.metric, force=args.force, title=args.title)
    print(f"wrote {path}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ngsim_gail.core.sweep import run_sweep

    results = run_sweep(algos=args.algos, envs=args.envs, seeds=args.seeds, experts=args.expert,
                        out=Path(args.out), workers=args.workers, ray_address=args.ray_address,
                        steps=args.steps, overrides=args.set, force=args.force, resume=args.resume)
    for r in results:
        print(f"{r['run_dir']}: exit {r['returncode']}")
    failed = [r for r in results if r["returncode"] != 0]
    if failed:
        raise RunFailedError(f"{len(failed)} of {len(results)} runs failed: "
                             + ", ".join(f"{r['run_dir']} (exit {r['returncode']}, log {r['run_dir']}.log)"
                                         for r in failed[:3]) + (" …" if len(failed) > 3 else ""))
    return 0


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", required=True, help="Gymnasium env id, e.g. Hopper-v5 (module:Id also works)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--out", help="run directory (default runs/ALGO-ENV-sSEED)")
    p.add_argument("--steps", type=positive_int,
                   help="total env steps (default: the preset's, 2,000,000; SAC: 1,000,000)")
    p.add_argument("--preset", choices=sorted(PRESETS), help="hyperparameter preset (default per algo)")
    p.add_argument("--num-envs", type=positive_int, help="parallel envs (default 8)")
    p.add_argument("--vector-env", choices=("sync", "async"), help="sync (in-process) or async (processes)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override any config field")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--force", action="store_true", help="overwrite an existing run in --out")


def register(subparsers: argparse._SubParsersAction) -> None:
    expert = subparsers.add_parser("expert", help="train a TRPO expert / sample expert trajectories")
    esub = expert.add_subparsers(dest="expert_command", metavar="{train,sample}")
    expert.set_defaults(func=lambda a: (expert.print_help(), 2)[1])
    et = esub.add_parser("train", help="TRPO (or SAC, --algo sac) on the env's true reward")
    et.add_argument("--algo", choices=("trpo", "sac"), default="trpo",
                    help="trpo (default) or sac (Stable-Baselines3, pip install -e \".[experts]\")")
    _add_run_options(et)
    et.set_defaults(func=_cmd_expert_train)
    es = esub.add_parser("sample", help="write expert trajectories from a policy checkpoint")
    es.add_argument("--checkpoint", required=True, help="checkpoint.pt of an expert run")
    es.add_argument("--trajectories", type=positive_int, default=18)
    es.add_argument("--out", required=True, type=file_name(".npz"), help="expert .npz to write")
    es.add_argument("--env", help="env id (default: the checkpoint's)")
    es.add_argument("--seed", type=seed, default=12345)
    es.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
    es.add_argument("--force", action="store_true")
    es.set_defaults(func=_cmd_expert_sample)

    tr = subparsers.add_parser("train", help="GAIL / WGAIL / WGAIL-GP imitation of an expert file")
    tr.add_argument("--algo", required=True, help=f"one of {', '.join(IMITATION_ALGOS)}")
    tr.add_argument("--expert", help="expert .npz (from 'expert sample' or the NGSIM part)")
    _add_run_options(tr)
    tr.set_defaults(func=_cmd_train)

    pl = subparsers.add_parser("plot", help="scaled return vs iterations, mean ±1 std over seeds")
    pl.add_argument("run_dirs", nargs="+")
    pl.add_argument("--out", required=True, help="image file to write (.png, .pdf, .svg)")
    pl.add_argument("--metric", default="scaled_return", help="metrics.csv column (default scaled_return)")
    pl.add_argument("--title")
    pl.add_argument("--force", action="store_true")
    pl.set_defaults(func=_cmd_plot)

    sw = subparsers.add_parser("sweep", help="a grid algos × envs × seeds, local processes or Ray")
    sw.add_argument("--algos", nargs="+", required=True)
    sw.add_argument("--envs", nargs="+", required=True)
    sw.add_argument("--seeds", nargs="+", type=seed, default=[0, 1, 2])
    sw.add_argument("--expert", action="append", default=[], metavar="ENV=FILE",
                    help="expert file per env (repeat), or one FILE for all envs")
    sw.add_argument("--out", required=True, help="directory for the runs (one sub-directory per run)")
    sw.add_argument("--workers", type=positive_int, default=2, help="parallel runs on this machine")
    sw.add_argument("--ray-address", help="run on this Ray cluster ('local' = Ray's local mode)")
    sw.add_argument("--steps", type=positive_int)
    sw.add_argument("--set", action="append", metavar="KEY=VALUE")
    sw.add_argument("--resume", action="store_true")
    sw.add_argument("--force", action="store_true")
    sw.set_defaults(func=_cmd_sweep)


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog=PROG, description="The learning core's commands.")
    register(parser.add_subparsers(dest="command", metavar="COMMAND"))
    return run_command(parser, argv)


if __name__ == "__main__":
    sys.exit(main())
