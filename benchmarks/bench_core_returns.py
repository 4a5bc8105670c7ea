"""Returns reached by finished (or running) runs: experts and imitation, per algorithm and env.

For every run directory it prints what training reached (the mean training return, stochastic policy,
over its last 10 iterations; the best such 10-iteration mean; the env steps used) and an evaluation of
the latest checkpoint (its env steps shown) on fresh episodes with the mean action (deterministic) and
with sampled actions. Runs of the
same algorithm and env are then averaged over seeds and compared with the expert's return (the
``expert_return`` of the run's reference.json) and the thesis' scaled return (0 random, 1 solved).

    .venv/bin/python benchmarks/bench_core_returns.py RUN_DIR... [--episodes 10] [--record benchmarks/data]
    .venv/bin/python benchmarks/bench_core_returns.py --committed [--reevaluate]

``--record DIR`` keeps each run's figures in ``DIR/<env id>/results.csv`` (one row per algorithm,
discriminator settings and seed; a run evaluated again replaces its row). ``--committed`` prints the
results table of issue 13 from those files alone: per algorithm and env, mean ± std over seeds of
the return with the mean action and with sampled actions, its ratio to the expert and the thesis'
scaled return, and every seed; ``--reevaluate`` also evaluates each committed ``<algo>_s0.pt`` again
(``<algo>-gru_s0.pt`` for a GRU policy's row) and prints it beside its recorded value.

Targets of issue 4: expert TRPO on Hopper-v5 >= 3000 within 2M steps; GAIL and WGAIL-GP on Hopper-v5
>= 0.9 of the expert's return; GAIL on HalfCheetah-v5 scaled >= 0.8 (mean of 3 seeds, 2M steps).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.policies import Actor, load_policy
from ngsim_gail.core.rollout import make_env_fn, run_episode
from ngsim_gail.core.trainer import scaled_return


def evaluate(checkpoint: Path, env_id: str, episodes: int, deterministic: bool, seed: int = 10_000) -> float:
    policy = load_policy(checkpoint)
    torch.manual_seed(seed)  # sampled actions draw from torch's RNG: the same episodes on every run
    env = make_env_fn(env_id, {})()
    act = Actor(policy, deterministic)
    returns = [run_episode(env, act, seed + k).total_return for k in range(episodes)]
    env.close()
    return float(np.mean(returns))


def discriminator_settings(cfg: dict) -> str:
    """What tells apart runs of one algorithm with different presets or policies (seeds are averaged
    per setting)."""
    if cfg["algo"] == "trpo":
        return ""
    text = f"D {cfg['disc_optimizer']} lr {cfg['disc_lr']:g}"
    text += f" ent {cfg['disc_entropy_coef']:g}" if cfg.get("disc_entropy_coef") else ""
    if cfg["algo"] == "gail" and cfg.get("gail_gp_lambda"):  # preset gail-gp
        text += f" {cfg['disc_steps']}x{cfg['disc_minibatch']} gp {cfg['gail_gp_lambda']:g}"
    return text + (f" GRU {cfg.get('gru_hidden', 32)}" if cfg.get("policy") == "gru" else "")


def committed_stem(algo: str, settings: str) -> str:
    """The name under which a setting's files are committed: ``<stem>_s0.pt``, ``<stem>_sN_metrics.csv``."""
    return algo + ("-gru" if "GRU" in settings else "") + ("-gp" if algo == "gail" and " gp " in settings else "")


RESULT_COLUMNS = ("env_id", "algo", "settings", "seed", "env_steps", "train_last10", "eval_mean_action",
                  "eval_sampled", "episodes", "expert_return", "random_return", "solved_return")
DATA = Path(__file__).resolve().parent / "data"


def record(root: Path, row: dict) -> Path:
    """Put ``row`` into ``root/<env id>/results.csv`` (replacing the row of the same algo, settings, seed)."""
    path = root / row["env_id"] / "results.csv"
    table = pd.read_csv(path) if path.is_file() else pd.DataFrame(columns=RESULT_COLUMNS)
    key = (table["algo"] == row["algo"]) & (table["settings"].fillna("") == row["settings"]) & \
        (table["seed"] == row["seed"])
    table = pd.concat([table[~key], pd.DataFrame([row])[list(RESULT_COLUMNS)]], ignore_index=True)
    table = table.sort_values(["algo", "settings", "seed"])
    tmp = path.with_suffix(".csv.tmp")
    table.to_csv(tmp, index=False, float_format="%.1f")
    tmp.replace(path)
    return path


def committed(root: Path, reevaluate: bool, episodes: int) -> None:
    """The results table from the committed ``results.csv`` files (see the module doc)."""
    files = sorted(root.glob("*/results.csv"))
    if not files:
        raise SystemExit(f"no {root}/*/results.csv: record runs first (--record)")
    table = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
    table["settings"] = table["settings"].fillna("")
    print(f"{'env':14s} {'algo':9s} {'seeds':>5s} {'mean action':>17s} {'of expert':>9s} {'scaled':>6s} "
          f"{'sampled':>17s} {'of expert':>9s} {'scaled':>6s}  per seed (mean action)")
    for (env, algo, settings), g in table.groupby(["env_id", "algo", "settings"], sort=True):
        ref = g.iloc[0]
        line = f"{env:14s} {algo:9s} {len(g):5d}"
        for col in ("eval_mean_action", "eval_sampled"):
            v = g[col].to_numpy(float)
            line += (f" {v.mean():8.1f} ± {v.std():6.1f} {v.mean() / ref['expert_return']:9.2f} "
                     f"{scaled_return(v.mean(), ref['random_return'], ref['solved_return']):6.2f}")
        seeds = " / ".join(f"s{int(s)} {v:.1f}" for s, v in zip(g["seed"], g["eval_mean_action"]))
        print(f"{line}  {seeds}" + (f"  [{settings}]" if settings else ""))
        ckpt = root / env / f"{committed_stem(algo, settings)}_s0.pt"
        if reevaluate and ckpt.is_file() and (g["seed"] == 0).any():
            was = float(g.loc[g["seed"] == 0, "eval_mean_action"].iloc[0])
            print(f"{'':30s} {ckpt.name} evaluated again: mean action {evaluate(ckpt, env, episodes, True):.1f} "
                  f"(recorded {was:.1f})")
    experts = sorted({(r.env_id, r.expert_return) for r in table.itertuples()})
    print("experts: " + ", ".join(f"{e} {r:.1f}" for e, r in experts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="*", type=Path)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--record", type=Path, metavar="DIR", help="keep the figures in DIR/<env id>/results.csv")
    ap.add_argument("--committed", action="store_true", help="print the table from benchmarks/data/*/results.csv")
    ap.add_argument("--reevaluate", action="store_true", help="with --committed: evaluate <algo>_s0.pt again")
    args = ap.parse_args()
    if args.committed:
        committed(DATA, args.reevaluate, args.episodes)
        return
    if not args.run_dirs:
        ap.error("give run directories, or --committed")
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    print(f"{'run':38s} {'steps':>9s} {'train(last10)':>13s} {'train best':>10s} {'ckpt steps':>10s} "
          f"{'eval det':>9s} {'eval stoch':>10s}")
    for run in args.run_dirs:
        cfg = json.loads((run / "config.json").read_text())
        ref = json.loads((run / "reference.json").read_text())
        m = pd.read_csv(run / "metrics.csv")
        last10 = float(m["true_return"].tail(10).mean())
        best = float(m["true_return"].rolling(10, min_periods=1).mean().max())
        det = evaluate(run / "checkpoint.pt", cfg["env_id"], args.episodes, True)
        sto = evaluate(run / "checkpoint.pt", cfg["env_id"], args.episodes, False)
        ckpt_steps = load_checkpoint(run / "checkpoint.pt")["env_steps"]
        label = f"{run.parent.name}/{run.name}"
        print(f"{label:38s} {int(m['env_steps'].iloc[-1]):9d} {last10:13.1f} {best:10.1f} {ckpt_steps:10d} "
              f"{det:9.1f} {sto:10.1f}")
        groups[(cfg["algo"], cfg["env_id"], discriminator_settings(cfg))].append(
            {"last10": last10, "det": det, "sto": sto, "ref": ref})
        if args.record is not None:
            record(args.record, {"env_id": cfg["env_id"], "algo": cfg["algo"], "settings": discriminator_settings(cfg),
                                 "seed": cfg["seed"], "env_steps": ckpt_steps, "train_last10": last10,
                                 "eval_mean_action": det, "eval_sampled": sto, "episodes": args.episodes,
                                 "expert_return": ref.get("expert_return"), "random_return": ref["random_return"],
                                 "solved_return": ref["solved_return"]})
    print()
    for (algo, env, settings), rows in sorted(groups.items()):
        ref = rows[0]["ref"]
        line = f"{algo:9s} {env:14s} {settings:22s} seeds {len(rows)}:"
        for key, label in (("last10", "train"), ("det", "eval det"), ("sto", "eval stoch")):
            values = np.array([r[key] for r in rows])
            line += f"  {label} {values.mean():7.1f} ± {values.std():6.1f}"
            if ref.get("expert_return") is not None:
                line += f" ({values.mean() / ref['expert_return']:.2f} of expert)"
            line += f" [scaled {scaled_return(values.mean(), ref['random_return'], ref['solved_return']):.2f}]"
        if ref.get("expert_return") is not None:
            line += f"  expert {ref['expert_return']:.1f}"
        print(line)


if __name__ == "__main__":
    main()
