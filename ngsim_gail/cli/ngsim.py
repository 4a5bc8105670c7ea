"""``ngsim-gail ngsim {extract,bc,train,evaluate,thesis,study}``: the driver-imitation study.

    ngsim-gail ngsim extract  --trajectories clean.parquet --vehicle-set train --out runs/experts.npz
    ngsim-gail ngsim bc       --expert runs/experts.npz --out runs/bc.pt
    ngsim-gail ngsim train    --trajectories clean.parquet --expert runs/experts.npz --algo wgail-gp
    ngsim-gail ngsim evaluate --trajectories clean.parquet --policy wgail-gp=runs/train/checkpoint.pt \\
                              --bc runs/bc.pt --out runs/eval
    ngsim-gail ngsim thesis   --trajectories clean.parquet --out runs/thesis
    ngsim-gail ngsim study    --out runs/study            (synthetic I-80 data; --ngsim FILE... for real)

Vehicles are split into train and test by id with ``--seed`` and ``--test-fraction`` (the same
flags give the same split in every command). Exit codes: 0 done, 2 bad input, 1 a run that failed.
"""

from __future__ import annotations

import argparse

from ngsim_gail.base.guard import agents_count, file_name, fraction, frames_s, positive_float, positive_int, seed, sizes
from ngsim_gail.base.schema import FRAME_S
from ngsim_gail.core.config import parse_overrides
from ngsim_gail.envs.safety import SAFETY_BOUNDS
from ngsim_gail.ngsim.data import SETS, NgsimInputError, covering_ids, load_trajectories, split_vehicles


def agents_stages(text: str) -> list:
    """``--agents`` of ``ngsim train``: ``K``, ``all`` or a curriculum ``K1,K2,...,all``."""
    return [agents_count(part.strip()) for part in text.split(",")]


def chosen_egos(args: argparse.Namespace, traj, which: str) -> list[int]:
    """Ego ids from ``--egos`` or from the seeded split (``--vehicle-set``, ``--max-vehicles``)."""
    if getattr(args, "egos", None):
        try:
            return [int(v) for v in args.egos.split(",") if v.strip()]
        except ValueError as exc:
            raise NgsimInputError(f"--egos expects comma-separated vehicle ids, got {args.egos!r}") from exc
    split = split_vehicles(traj, args.horizon, args.seed, args.test_fraction)
    return split.ids(which, args.max_vehicles)


def warm_up_egos(args: argparse.Namespace, traj, warm_up_steps: int) -> tuple[list[int], list[int]]:
    """The evaluation's egos (:func:`chosen_egos`), each also recorded through a warm-up of
    ``warm_up_steps`` (0: none): from the split's set, the first ``--max-vehicles`` that are, and the ids
    of those passed over for it (:func:`~ngsim_gail.ngsim.data.covering_ids`; none without a warm-up, as
    the split holds only vehicles recorded for the horizon); ``--egos`` are taken as given (and refused
    later when too short)."""
    if getattr(args, "egos", None):
        return chosen_egos(args, traj, args.vehicle_set), []
    split = split_vehicles(traj, args.horizon, args.seed, args.test_fraction)
    return covering_ids(traj, split.ids(args.vehicle_set), args.horizon + warm_up_steps, args.max_vehicles)


def _add_common(p: argparse.ArgumentParser, default_set: str | None) -> None:
    p.add_argument("--trajectories", required=True, help="cleaned-trajectory Parquet file")
    p.add_argument("--seed", type=seed, default=0, help="seed of the split, SUMO and learning (default 0)")
    p.add_argument("--test-fraction", type=fraction, default=0.2, help="share of vehicles held out (default 0.2)")
    p.add_argument("--horizon", type=positive_int, default=100, help="steps of 0.1 s per episode (default 100)")
    p.add_argument("--background", choices=("replay", "reactive"), default="replay")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    if default_set is not None:
        p.add_argument("--vehicle-set", dest="vehicle_set", choices=SETS, default=default_set,
                       help=f"which vehicles of the split (default {default_set})")
        p.add_argument("--egos", help="comma-separated vehicle ids instead of --vehicle-set")
        p.add_argument("--max-vehicles", type=positive_int, default=None, help="use only the first N of the set")


def _cmd_extract(args: argparse.Namespace) -> int:
    from ngsim_gail.ngsim.extract import extract_experts, sidecar

    traj = load_trajectories(args.trajectories)
    ids = chosen_egos(args, traj, args.vehicle_set)
    data = extract_experts(traj, ids, args.out, args.horizon, args.background, args.seed, args.force)
    print(f"extract: {data.num_episodes} vehicles, {len(data.observations)} (observation, action) pairs "
          f"of {data.obs_shape[0]} features -> {args.out} (record {sidecar(args.out)})")
    return 0


def _cmd_bc(args: argparse.Namespace) -> int:
    from ngsim_gail.ngsim.baselines import BCConfig, train_bc

    summary = train_bc(args.expert, args.out, BCConfig(hidden=args.hidden, policy=args.policy,
                                                       gru_hidden=args.gru_hidden, epochs=args.epochs,
                                                       log_ranges=args.log_ranges, seed=args.seed),
                          force=args.force)
    print(f"bc: {summary['pairs']} pairs, validation log-likelihood {summary['validation_log_likelihood']:.3f} "
          f"(best epoch {summary['best_epoch']}), action std {summary['action_std']} -> {args.out}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from ngsim_gail.ngsim.train import ngsim_config, train

    traj = load_trajectories(args.trajectories)
    ids = chosen_egos(args, traj, args.vehicle_set)
    stages = args.agents if isinstance(args.agents, list) and len(args.agents) > 1 else None
    agents = args.agents[0] if isinstance(args.agents, list) and stages is None else args.agents
    cfg = ngsim_config(args.algo, args.trajectories, ids, args.seed, args.steps, args.num_envs, args.horizon,
                       args.background, preset=args.preset, overrides=parse_overrides(args.set),
                       init_policy=args.init_policy, agents=agents, rail=args.rail,
                       drive_through=args.drive_through, log_ranges=args.log_ranges, safety=args.safety)
    out = args.out or f"runs/ngsim-{args.algo}-s{args.seed}"
    trainer = train(cfg, out, args.expert, resume=args.resume, force=args.force, ray_address=args.ray_address,
                    curriculum=stages)
    unit = "env" if args.agents is None else "agent"
    print(f"train: done, {trainer.env_steps} {unit} steps in {trainer.iteration} iterations; checkpoint "
          f"{trainer.ckpt_path}, timing {out}/timing.csv")
    return 0


def _policy_models(specs: list[str], deterministic: bool, safety: str | None):
    """The checkpoints' models; ``safety``: ``None`` (each with the safety bound it was trained with),
    ``"none"`` or a bound's name (every one with it)."""
    from ngsim_gail.ngsim.baselines import PolicyActor, load_env_policy, model_safety
    from ngsim_gail.ngsim.rollouts import Model

    models = []
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep:
            name, path = "policy", spec
        actor = PolicyActor(path, deterministic, load_env_policy(path))  # checked here: bad input is exit 2
        models.append(Model(name, "policy", actor, deterministic=deterministic, source=path,
                            safety=model_safety(path, safety)))
    return models


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import torch

    from ngsim_gail.ngsim.baselines import constant_velocity

    # one sample at a time through a small net: a second thread only waits for the first, and on a
    # busy machine makes each policy call 20-40x slower (measured: 22 ms against 0.6 ms)
    torch.set_num_threads(1)
    from ngsim_gail.ngsim.evaluate import EvalConfig, evaluate
    from ngsim_gail.ngsim.rollouts import Model

    warm_up_steps = int(round(args.warm_up_s / FRAME_S))
    if args.multi_agent:
        if warm_up_steps:
            raise NgsimInputError(f"--warm-up-s {args.warm_up_s:g}: the multi-agent evaluation has no warm-up (its "
                                  "agents enter the window as recorded); it is for the single-ego evaluation")
        return _evaluate_multi(args)
    traj = load_trajectories(args.trajectories)
    ids, passed_over = warm_up_egos(args, traj, warm_up_steps)
    if passed_over:
        print(f"evaluate: {len(passed_over)} vehicle(s) of the {args.vehicle_set} set passed over, recorded for "
              f"less than the warm-up and the horizon: {passed_over}")
    models = _policy_models(list(args.policy or []) + ([f"bc={args.bc}"] if args.bc else []), args.deterministic,
                            args.safety)
    models += [Model("constant-velocity", "policy", constant_velocity, deterministic=True, source="baseline"),
               Model("sumo", "sumo", source="SUMO's car-following and lane-change models")]
    from ngsim_gail.ngsim.data import check_egos

    check_egos(traj, ids, args.horizon + warm_up_steps)
    cfg = EvalConfig(args.trajectories, tuple(ids), args.rollouts, args.horizon, args.background, args.seed,
                     not args.no_fcd, warm_up_steps=warm_up_steps, left_out_for_warm_up=tuple(passed_over))
    table = evaluate(traj, models, cfg, args.out, force=args.force, workers=args.workers)
    cols = ["model", "rwse_position_5s", "offroad_rate", "collision_rate", "kl_speed_mps", "kl_accel_mps2"]
    print(table[cols].to_string(index=False))
    print(f"evaluate: {args.out}/report.md, metrics.csv, rwse.png, distributions.png, fcd/")
    return 0


def _evaluate_multi(args: argparse.Namespace) -> int:
    from ngsim_gail.ngsim.evaluate_multi import MultiEvalConfig, MultiModel, evaluate_multi

    if args.workers > 1:
        raise NgsimInputError(f"--workers {args.workers}: the multi-agent evaluation runs in one SUMO process; "
                              "--workers splits the single-ego evaluation's models")
    load_trajectories(args.trajectories)  # bad files are refused here, before SUMO starts
    specs = list(args.policy or []) + ([f"bc={args.bc}"] if args.bc else [])
    # each checkpoint checked against the env here (exit 2), then loaded again in SUMO's worker
    models = [MultiModel(m.name, "policy", m.source, args.deterministic, m.safety)
              for m in _policy_models(specs, args.deterministic, args.safety)]
    models.append(MultiModel("sumo", "sumo"))
    cfg = MultiEvalConfig(str(args.trajectories), args.windows, args.duration, args.seed, args.background)
    table = evaluate_multi(args.trajectories, models, cfg, args.out, force=args.force)
    cols = ["model", "agents", "collision_per_agent_step", "offroad_per_agent_step", "hard_brake_per_agent_step",
            "rwse_position_20s"]
    print(table[cols].to_string(index=False))
    print(f"evaluate --multi-agent: {args.out}/report.md, metrics.csv, time_space.png")
    return 0


def _cmd_thesis(args: argparse.Namespace) -> int:
    from ngsim_gail.ngsim.thesis import ThesisConfig, run_thesis

    cfg = ThesisConfig(seeds=tuple(args.seeds), iterations=args.iterations,
                       steps_per_iteration=args.steps_per_iteration, num_envs=args.num_envs,
                       horizon=args.horizon, background=args.background,
                       overrides=parse_overrides(args.set))
    curves = run_thesis(args.trajectories, args.out, cfg, force=args.force)
    print(curves.groupby("algo")["position_error_m"].describe()[["mean", "min", "max"]].to_string())
    print(f"thesis: {args.out}/figure_4_6.png, curves.csv, summary.md")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ngsim_gail.ngsim.study import StudyConfig, run_study

    cfg = StudyConfig() if args.full else StudyConfig.quick()
    sizes = {"rollouts": args.rollouts, "max_test_vehicles": args.test_vehicles,
             "max_train_vehicles": args.train_vehicles, "train_steps": args.train_steps,
             "num_envs": args.num_envs, "policy": args.policy, "safety": args.safety, "warm_up_s": args.warm_up_s}
    cfg = replace(cfg, **{k: v for k, v in sizes.items() if v is not None})
    run_study(args.out, args.seed, args.ngsim, quick=not args.full, force=args.force, config=cfg,
              progress=not args.quiet)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``ngsim`` command group."""
    top = subparsers.add_parser("ngsim", help="driver imitation on NGSIM I-80 (extract, train, evaluate, "
                                "thesis, study)", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="ngsim_command", metavar="COMMAND")
    top.set_defaults(func=lambda args: (top.print_help(), 2)[1])

    p = sub.add_parser("extract", help="replay recorded vehicles in expert mode and write expert data")
    _add_common(p, "train")
    p.add_argument("--out", required=True, type=file_name(".npz"),
                   help="expert file to write (.npz, the core's format)")
    p.set_defaults(func=_cmd_extract)

    p = sub.add_parser("bc", help="fit the behavioural-cloning baseline to an expert file")
    p.add_argument("--expert", required=True)
    p.add_argument("--out", required=True, type=file_name(".pt"), help="checkpoint to write (core format, .pt)")
    p.add_argument("--hidden", type=sizes, default=(100, 100), help="hidden layer sizes (default 100,100)")
    p.add_argument("--policy", choices=("mlp", "gru"), default="mlp",
                   help="feed-forward (--hidden) or recurrent (--gru-hidden units) Gaussian policy (default mlp)")
    p.add_argument("--gru-hidden", type=positive_int, default=32, help="GRU units with --policy gru (default 32)")
    p.add_argument("--log-ranges", action="store_true",
                   help="standardise the log of the beam ranges (near leaders stand out; train with --log-ranges)")
    p.add_argument("--epochs", type=positive_int, default=300)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--force", action="store_true")
    p.set_defaults(func=_cmd_bc)

    p = sub.add_parser("train", help="GAIL / WGAIL / WGAIL-GP on the training vehicles (parallel SUMO envs)")
    _add_common(p, "train")
    p.add_argument("--expert", required=True, help="expert file from 'ngsim extract'")
    p.add_argument("--algo", default="wgail-gp", choices=("trpo", "gail", "wgail", "wgail-gp"))
    p.add_argument("--preset", help="core preset (default per algo)")
    p.add_argument("--steps", type=positive_int, default=200_000, help="total env steps (default 200000)")
    p.add_argument("--num-envs", "--workers", dest="num_envs", type=positive_int, default=2,
                   help="parallel SUMO processes, or Ray actors with --ray-address (default 2)")
    p.add_argument("--agents", type=agents_stages, default=None,
                   help="K or 'all': drive K (or all) training vehicles of each window at once by the shared "
                        "policy (the multi-agent env; --steps counts agent steps); a list such as 10,50,all "
                        "is a curriculum, one stage per equal share of --steps; default: one ego per env")
    p.add_argument("--ray-address", help="sample on Ray actors: HOST:PORT, ray://HOST:PORT, auto, or local "
                                         "(a Ray started here); with --agents")
    p.add_argument("--init-policy", help="start from this policy checkpoint (e.g. 'ngsim bc')")
    p.add_argument("--rail", choices=("binary", "smooth", "strong", "safe"),
                   help="RAIL: subtract collision, off-road and hard-brake penalties from the learned reward "
                        "(binary flags, smoothed ramps, binary at 10x the weights, or that plus a "
                        "time-to-collision penalty; weights in "
                        "ngsim_gail.ngsim.train.RAIL_PENALTIES, or --set reward_penalties=JSON)")
    p.add_argument("--log-ranges", action="store_true",
                   help="the policy and the discriminator see the log of the beam ranges (a BC start needs "
                        "'ngsim bc --log-ranges')")
    p.add_argument("--drive-through", action="store_true",
                   help="collisions, off-road and reversing do not end a training episode: the vehicle drives "
                        "on (as the evaluations drive) and the --rail penalties count every step in them")
    p.add_argument("--safety", choices=tuple(SAFETY_BOUNDS),
                   help="bound the actions by a safety rule in training (gipps: the acceleration by Gipps' safe "
                        "speed behind the leader; gipps-road: also the end of an acceleration lane and the "
                        "road's edges; gipps-lanes: also no lane change into an unsafe gap; gipps-rear: the road bound "
                        "and pulling away from a follower that closes in too fast; gipps-merge: also making room for "
                        "a vehicle changing into the lane; gipps-merge-lanes: gipps-merge and gipps-lanes at once); "
                        "the evaluations "
                        "then apply it to this model too")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override any core config field")
    p.add_argument("--out", help="run directory (default runs/ngsim-ALGO-sSEED)")
    p.add_argument("--resume", action="store_true")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="RWSE, event rates and KL of policies and baselines on held-out vehicles")
    _add_common(p, "test")
    p.add_argument("--policy", action="append", metavar="NAME=CHECKPOINT", help="learned policy (repeatable)")
    p.add_argument("--bc", help="behavioural-cloning checkpoint ('ngsim bc')")
    p.add_argument("--rollouts", type=positive_int, default=20, help="rollouts per vehicle (default 20)")
    p.add_argument("--deterministic", action="store_true", help="mean actions instead of sampling")
    p.add_argument("--no-fcd", action="store_true", help="do not write FCD files")
    p.add_argument("--safety", choices=("none", *SAFETY_BOUNDS),
                   help="the safety bound on the actions of every checkpoint's model, BC's included "
                        "(default: each as it was trained; BC without)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="SUMO processes at once, the models split between them; the figures do not change "
                        "(default 1; single-ego only)")
    p.add_argument("--warm-up-s", type=frames_s, default=0.0,
                   help="seconds each ego follows its recording before the model drives; a model with memory "
                        "(a GRU) reads them, and the horizon's metrics start after them. Vehicles recorded for "
                        "less than the warm-up and the horizon are passed over (default 0; single-ego only)")
    p.add_argument("--multi-agent", action="store_true",
                   help="drive every vehicle of --windows windows by each model at once (the multi-agent env)")
    p.add_argument("--windows", type=positive_int, default=3, help="with --multi-agent: windows (default 3)")
    p.add_argument("--duration", type=positive_float, default=20.0,
                   help="with --multi-agent: seconds per window (default 20)")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("thesis", help="the thesis' single overtaking trajectory: GAIL vs WGAIL-GP (Fig. 4.6)")
    _add_common(p, None)
    p.add_argument("--seeds", type=seed, nargs="+", default=[0, 1, 2])
    p.add_argument("--iterations", type=positive_int, default=50)
    p.add_argument("--steps-per-iteration", type=positive_int, default=1000)
    p.add_argument("--num-envs", type=positive_int, default=2)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override any core config field")
    p.add_argument("--out", required=True)
    p.set_defaults(func=_cmd_thesis)

    p = sub.add_parser("study", help="the whole study: data, experts, BC, WGAIL-GP, evaluation, report")
    p.add_argument("--out", default="runs/study", help="output directory (default runs/study)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--ngsim", nargs="+", metavar="FILE", help="real NGSIM files instead of synthetic data")
    p.add_argument("--full", action="store_true", help="full sizes (900 s of data, 1M steps) instead of quick")
    p.add_argument("--rollouts", type=positive_int, help="rollouts per held-out vehicle (quick 5, full 20)")
    p.add_argument("--test-vehicles", type=positive_int, help="held-out vehicles evaluated (quick and full 50)")
    p.add_argument("--train-vehicles", type=positive_int, help="training vehicles used (quick 80, full all)")
    p.add_argument("--train-steps", type=positive_int,
                   help="WGAIL-GP env steps (quick 300000, full 1000000; the demo 120000)")
    p.add_argument("--num-envs", type=positive_int, help="parallel SUMO processes for training (default 2)")
    p.add_argument("--policy", choices=("mlp", "gru"), help="policy of BC and WGAIL-GP (default mlp)")
    p.add_argument("--safety", choices=tuple(SAFETY_BOUNDS),
                   help="WGAIL-GP trains and is evaluated with this safety bound on its actions; the "
                        "tables add BC under it (default none)")
    p.add_argument("--warm-up-s", type=frames_s,
                   help="seconds each held-out ego follows its recording before the model drives, in the "
                        "single-ego evaluations (as 'ngsim evaluate --warm-up-s'; default 0)")
    p.add_argument("--force", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_study)
