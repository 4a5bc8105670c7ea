"""Our GAIL against the `imitation` library's GAIL (1.0.1), on the same expert trajectories.

    python benchmarks/bench_vs_imitation.py [--env Hopper|HalfCheetah|Walker2d] [--seed 0]
    python benchmarks/bench_vs_imitation.py --summary runs/bench-vs-imitation/ENV-sSEED/results.json

Both learners get the 18 committed expert trajectories of ``benchmarks/data/<Env>-v5/expert_18traj.npz``
and one torch thread. They run one after the other in this process's run, on the same machine, so
that their wall times compare:

* **ours**: ``Trainer`` with the GAIL default preset (``gail-small-batch``, or ``--preset``) on ``<Env>-v5``;
* **imitation**: imitation 1.0.1's ``GAIL`` with its own tuned settings for the env
  (``benchmarking/example_gail_seals_<env>_best_hp_eval.json`` of its repository: PPO generator,
  ``BasicRewardNet`` with running normalisation of inputs and outputs, 8 envs), on ``<Env>-v4``:
  imitation pins gymnasium 0.29, whose MuJoCo envs stop at v4. It runs in a virtual environment
  of its own (``--venv``, default ``.venv-imitation``), which this script makes on first use
  (about 2 minutes: torch's CPU build, imitation, gymnasium[mujoco] 0.29.1, numpy < 2).

Each learner's mean-action return (10 episodes, seeded) is evaluated every ``--eval-every`` env
steps (250 k); evaluation time is not counted in its wall time. Each stops at the first evaluation
that reaches ``--fraction`` (0.95) of the expert's mean return, or at ``--max-steps``. Printed: env
steps and wall time to get there, for both, and their ratio (where only ours gets there, a bound on
it: imitation's wall time at its last evaluation). ``--summary`` prints that table again from a
finished run's ``results.json``. ``results.json`` and one CSV of
evaluations per learner go to ``--out``.

imitation's settings come from its seals benchmark: seals' envs have fixed-length episodes, Gymnasium's
v4 envs end on a fall, so its trainer runs with ``allow_variable_horizon=True`` (its own switch for
this). The expert file holds each step's observation, not the one after the last step; imitation's
trajectories need it, so the last observation is repeated there (its reward net sees (s, a) only).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

# imitation's tuned GAIL settings (benchmarking/example_gail_seals_*_best_hp_eval.json, imitation 1.0.1).
IMITATION_SETTINGS = {
    "Hopper": {"demo_batch_size": 128, "gen_replay_buffer_capacity": 4096, "n_disc_updates_per_round": 8,
               "rl_batch_size": 4096, "policy": "mlp64-relu",
               "ppo": {"batch_size": 512, "clip_range": 0.1, "ent_coef": 0.001255299425412744, "gae_lambda": 0.98,
                       "gamma": 0.995, "learning_rate": 4.3984856156897565e-5, "max_grad_norm": 0.9, "n_epochs": 20,
                       "vf_coef": 0.20315938606555833}},
    "HalfCheetah": {"demo_batch_size": 8192, "gen_replay_buffer_capacity": 512, "n_disc_updates_per_round": 8,
                    "rl_batch_size": 4096, "policy": "feedforward32",
                    "ppo": {"batch_size": 64, "clip_range": 0.1, "ent_coef": 3.992371122209408e-6, "gae_lambda": 0.95,
                            "gamma": 0.95, "learning_rate": 0.00026250519057717037, "max_grad_norm": 0.8,
                            "n_epochs": 5, "vf_coef": 0.11483689492120866}},
    "Walker2d": {"demo_batch_size": 512, "gen_replay_buffer_capacity": 16384, "n_disc_updates_per_round": 16,
                 "rl_batch_size": 16384, "policy": "mlp64-relu",
                 "ppo": {"batch_size": 128, "clip_range": 0.4, "ent_coef": 0.0007566389899529574, "gae_lambda": 0.92,
                         "gamma": 0.98, "learning_rate": 1.943992487657563e-5, "max_grad_norm": 0.6, "n_epochs": 20,
                         "vf_coef": 0.6167177795726859}},
}
N_ENVS = 8  # imitation's benchmark default (environment.num_vec)
VENV_PACKAGES = ["imitation==1.0.1", "gymnasium[mujoco]==0.29.1", "numpy<2", "mujoco==2.3.7"]

# Runs in imitation's own virtual environment; prints one JSON object per evaluation.
IMITATION_CHILD = r'''
import json, sys, time
import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from imitation.algorithms.adversarial.gail import GAIL
from imitation.data.types import Trajectory
from imitation.policies.base import FeedForward32Policy, NormalizeFeaturesExtractor
from imitation.rewards.reward_nets import BasicRewardNet, NormalizedRewardNet
from imitation.util import logger as imit_logger
from imitation.util.networks import RunningNorm
from imitation.util.util import make_vec_env

a = json.loads(sys.argv[1])
s = a["settings"]
torch.set_num_threads(1)
d = np.load(a["expert"], allow_pickle=False)
trajs, start = [], 0
for length, term in zip(d["episode_lengths"], d["episode_terminated"]):
    obs = d["observations"][start:start + length]
    trajs.append(Trajectory(obs=np.concatenate([obs, obs[-1:]]), acts=d["actions"][start:start + length],
                            infos=None, terminal=bool(term)))
    start += length
rng = np.random.default_rng(a["seed"])
venv = make_vec_env(a["env_id"], rng=rng, n_envs=a["n_envs"])
extractor = {"features_extractor_class": NormalizeFeaturesExtractor,
             "features_extractor_kwargs": {"normalize_class": RunningNorm}}
if s["policy"] == "feedforward32":
    policy, policy_kwargs = FeedForward32Policy, extractor
else:
    policy, policy_kwargs = "MlpPolicy", {**extractor, "activation_fn": torch.nn.ReLU,
                                          "net_arch": {"pi": [64, 64], "vf": [64, 64]}}
learner = PPO(policy=policy, env=venv, seed=a["seed"], n_steps=s["rl_batch_size"] // a["n_envs"],
              policy_kwargs=policy_kwargs, **s["ppo"])
reward_net = NormalizedRewardNet(BasicRewardNet(venv.observation_space, venv.action_space,
                                                normalize_input_layer=RunningNorm), RunningNorm)
trainer = GAIL(demonstrations=trajs, demo_batch_size=s["demo_batch_size"], venv=venv, gen_algo=learner,
               reward_net=reward_net, gen_replay_buffer_capacity=s["gen_replay_buffer_capacity"],
               n_disc_updates_per_round=s["n_disc_updates_per_round"], allow_variable_horizon=True,
               custom_logger=imit_logger.configure(a["log_dir"], ["csv"]))
env = gym.make(a["env_id"])
clock = {"train": 0.0, "t0": time.perf_counter(), "next_eval": a["eval_every"]}

class Reached(Exception):
    pass

def evaluate():
    returns = []
    for k in range(a["episodes"]):
        obs, _ = env.reset(seed=a["eval_seed"] + k)
        done, total = False, 0.0
        while not done:
            action, _ = trainer.gen_algo.policy.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
        returns.append(total)
    return float(np.mean(returns))

def callback(round_):
    steps = (round_ + 1) * trainer.gen_train_timesteps
    if steps < clock["next_eval"]:
        return
    clock["train"] += time.perf_counter() - clock["t0"]
    clock["next_eval"] += a["eval_every"]
    ret = evaluate()
    print(json.dumps({"env_steps": steps, "train_wall_s": clock["train"], "eval_return": ret}), flush=True)
    if ret >= a["target"]:
        raise Reached
    clock["t0"] = time.perf_counter()

try:
    trainer.train(a["max_steps"], callback=callback)
except Reached:
    pass
'''


def ensure_venv(venv: Path) -> Path:
    """imitation's virtual environment (made on first use); its python."""
    python = venv / "bin" / "python"
    if python.exists() and subprocess.run([str(python), "-c", "import imitation, mujoco"],
                                          capture_output=True).returncode == 0:
        return python
    print(f"making imitation's virtual environment in {venv} (about 2 minutes) ...", flush=True)
    subprocess.run([shutil.which("python3.11") or sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(python), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "--upgrade", "pip"], check=True)
    subprocess.run([*pip, "torch==2.13.0"], check=True)   # the CPU build first: imitation would pull CUDA's
    subprocess.run([*pip, *VENV_PACKAGES], check=True)
    return python


def run_ours(env: str, expert: Path, seed: int, max_steps: int, eval_every: int, episodes: int, target: float,
             out: Path, preset: str | None = None) -> list[dict]:
    import torch

    from ngsim_gail.core.config import Config
    from ngsim_gail.core.policies import Actor
    from ngsim_gail.core.rollout import make_env_fn, run_episode
    from ngsim_gail.core.trainer import Trainer

    cfg = Config.for_algo("gail", preset, env_id=f"{env}-v5", seed=seed, total_env_steps=max_steps, torch_threads=1)
    trainer = Trainer.new(cfg, out / "ours-run", expert, force=True, log=lambda _line: None)
    trainer.start()
    eval_env = make_env_fn(f"{env}-v5")()
    rows, train_s, next_eval = [], 0.0, eval_every
    try:
        while trainer.env_steps < max_steps:
            t0 = time.perf_counter()
            trainer.iterate()
            train_s += time.perf_counter() - t0
            if trainer.env_steps < next_eval:
                continue
            next_eval += eval_every
            with torch.no_grad():
                act = Actor(trainer.policy, deterministic=True)
                ret = float(np.mean([run_episode(eval_env, act, 10_000 + k).total_return for k in range(episodes)]))
            rows.append({"env_steps": trainer.env_steps, "train_wall_s": train_s, "eval_return": ret})
            print(f"  ours       {trainer.env_steps:9d} steps  {train_s:7.1f} s  mean-action return {ret:8.1f}",
                  flush=True)
            if ret >= target:
                break
    finally:
        eval_env.close()
        trainer.sampler.close()
    return rows


def run_imitation(python: Path, env: str, expert: Path, seed: int, max_steps: int, eval_every: int, episodes: int,
                  target: float, out: Path) -> list[dict]:
    args = {"env_id": f"{env}-v4", "expert": str(expert), "seed": seed, "settings": IMITATION_SETTINGS[env],
            "n_envs": N_ENVS, "max_steps": max_steps, "eval_every": eval_every, "episodes": episodes,
            "eval_seed": 10_000, "target": target, "log_dir": str(out / "imitation-log")}
    script = out / "imitation_child.py"
    script.write_text(IMITATION_CHILD)
    rows = []
    proc = subprocess.Popen([str(python), str(script), json.dumps(args)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"})
    for line in proc.stdout:
        if line.startswith("{"):
            row = json.loads(line)
            rows.append(row)
            print(f"  imitation  {row['env_steps']:9d} steps  {row['train_wall_s']:7.1f} s  mean-action return "
                  f"{row['eval_return']:8.1f}", flush=True)
    if proc.wait() != 0:
        raise SystemExit(f"imitation's run failed (exit {proc.returncode}); see the output above")
    return rows


def reached(rows: list[dict], target: float) -> dict | None:
    return next((r for r in rows if r["eval_return"] >= target), None)


def write_rows(path: Path, rows: list[dict]) -> None:
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, newline="") as fh:
        writer = csv.DictWriter(fh, ["env_steps", "train_wall_s", "eval_return"])
        writer.writeheader()
        writer.writerows(rows)
    os.replace(fh.name, path)


def summary(results: dict) -> list[str]:
    """The closing table of a run (``results.json``'s dict): env steps and wall time to the target per
    learner, and their ratio; where only ours got there, imitation's wall time up to its last
    evaluation bounds the ratio from above."""
    lines = [f"{'learner':<10} {'env steps to target':>20} {'wall time (s)':>14} {'best eval':>10}"]
    for name in ("ours", "imitation"):
        if name not in results:
            continue
        hit, rows = results[name]["reached"], results[name]["evaluations"]
        best = max((r["eval_return"] for r in rows), default=float("nan"))
        lines.append(f"{name:<10} {hit['env_steps'] if hit else 'not reached':>20} "
                     f"{hit['train_wall_s'] if hit else float('nan'):>14.1f} {best:>10.1f}")
    ours, theirs = (results.get(n, {}).get("reached") for n in ("ours", "imitation"))
    if ours and theirs:
        lines.append(f"wall-time ratio ours / imitation: {ours['train_wall_s'] / theirs['train_wall_s']:.3f} "
                     f"(1/{theirs['train_wall_s'] / ours['train_wall_s']:.2f}); env steps ratio "
                     f"{ours['env_steps'] / theirs['env_steps']:.3f}")
    elif ours and results.get("imitation", {}).get("evaluations"):
        last = results["imitation"]["evaluations"][-1]
        lines.append(f"wall-time ratio ours / imitation < {ours['train_wall_s'] / last['train_wall_s']:.3f} "
                     f"(1/{last['train_wall_s'] / ours['train_wall_s']:.2f}): imitation had not reached the "
                     f"target after {last['env_steps']} env steps, {last['train_wall_s']:.1f} s")
    return lines


def main() -> int:
    from ngsim_gail.core.config import DEFAULT_PRESET, PRESETS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", choices=sorted(IMITATION_SETTINGS), default="Hopper")
    p.add_argument("--seed", type=int, default=0)
    gail_presets = sorted(name for name, values in PRESETS.items() if values["algo"] == "gail")
    p.add_argument("--preset", choices=gail_presets, default=DEFAULT_PRESET["gail"],
                   help=f"our GAIL's preset (default {DEFAULT_PRESET['gail']}; gail-gp for HalfCheetah)")
    p.add_argument("--max-steps", type=int, default=2_000_000)
    p.add_argument("--eval-every", type=int, default=250_000)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--fraction", type=float, default=0.95, help="of the expert's mean return (default 0.95)")
    p.add_argument("--venv", type=Path, default=REPO / ".venv-imitation")
    p.add_argument("--only", choices=("ours", "imitation"), help="run one learner only")
    p.add_argument("--out", type=Path, help="default runs/bench-vs-imitation/ENV-sSEED")
    p.add_argument("--summary", type=Path, metavar="RESULTS_JSON",
                   help="print the closing table of a finished run's results.json and exit (trains nothing)")
    args = p.parse_args()
    if args.summary:
        try:
            print("\n".join(summary(json.loads(args.summary.read_text()))))
        except OSError as exc:
            print(f"error: cannot read {args.summary}: {exc.strerror}", file=sys.stderr)
            return 2
        except (ValueError, KeyError, TypeError) as exc:
            print(f"error: {args.summary}: not a results.json of this script ({exc!r})", file=sys.stderr)
            return 2
        return 0
    expert = REPO / "benchmarks" / "data" / f"{args.env}-v5" / "expert_18traj.npz"
    if not expert.is_file():
        print(f"error: no committed expert trajectories {expert}", file=sys.stderr)
        return 2
    with np.load(expert, allow_pickle=False) as d:
        expert_return = float(d["mean_return"])
    target = args.fraction * expert_return
    out = args.out or REPO / "runs" / "bench-vs-imitation" / f"{args.env}-s{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    print(f"{args.env}: expert {expert_return:.1f}, target {args.fraction} x = {target:.1f}; evaluations every "
          f"{args.eval_every} steps, {args.episodes} episodes, mean action; at most {args.max_steps} steps each")
    python = ensure_venv(args.venv) if args.only != "ours" else None
    results = {"env": args.env, "seed": args.seed, "expert_return": expert_return, "target": target,
               "settings": {"ours": f"{args.preset} preset, {args.env}-v5",
                            "imitation": {**IMITATION_SETTINGS[args.env], "n_envs": N_ENVS, "env": args.env + "-v4"}}}
    for name in ("ours", "imitation"):
        if args.only not in (None, name):
            continue
        print(f"{name}:", flush=True)
        rows = (run_ours(args.env, expert, args.seed, args.max_steps, args.eval_every, args.episodes, target, out,
                         args.preset)
                if name == "ours" else
                run_imitation(python, args.env, expert, args.seed, args.max_steps, args.eval_every, args.episodes,
                              target, out))
        write_rows(out / f"{name}.csv", rows)
        results[name] = {"evaluations": rows, "reached": reached(rows, target)}
    (out / "results.json.tmp").write_text(json.dumps(results, indent=2) + "\n")
    os.replace(out / "results.json.tmp", out / "results.json")

    print()
    print("\n".join(summary(results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
