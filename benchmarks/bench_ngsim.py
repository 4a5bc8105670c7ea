"""Throughput of the NGSIM study's stages on real SUMO scenes; prints its figures.

Each figure is a ratio against a baseline measured in the same run (the machine is shared and
noisy): expert extraction and closed-loop rollouts against bare expert-mode stepping of the same
env, and training with 2 parallel SUMO processes against 1.

    .venv/bin/python benchmarks/bench_ngsim.py [--vehicles 6] [--train-steps 3000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.scenes import simulate_traffic
from ngsim_gail.ngsim.baselines import BCConfig, PolicyActor, constant_velocity, train_bc
from ngsim_gail.ngsim.data import eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.rollouts import Model, Rollouts
from ngsim_gail.ngsim.train import ngsim_config, train


def bare_expert_steps_per_s(traj, ids, horizon) -> float:
    env = NgsimI80Env(traj, horizon=horizon, driver="expert")
    zero, n, t0 = np.zeros(2, np.float32), 0, time.perf_counter()
    try:
        for ego in ids:
            env.reset(seed=0, options={"ego_id": int(ego)})
            done = False
            while not done:
                _, _, term, trunc, _ = env.step(zero)
                done, n = term or trunc, n + 1
    finally:
        env.close()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", type=int, default=6)
    ap.add_argument("--train-steps", type=int, default=3000)
    args = ap.parse_args()
    horizon = 100
    df = simulate_traffic(duration_s=13.0, warmup_s=70.0, seed=3)
    traj = load_trajectories(df)
    ids = eligible_vehicles(traj, horizon)[:args.vehicles].tolist()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = bare_expert_steps_per_s(traj, ids, horizon)
        print(f"baseline: bare expert-mode env stepping {base:7.0f} steps/s ({len(ids)} vehicles x {horizon} steps)")
        t0 = time.perf_counter()
        data = extract_experts(traj, ids, tmp / "e.npz", horizon, progress=False)
        rate = len(data.observations) / (time.perf_counter() - t0)
        print(f"expert extraction:                {rate:7.0f} pairs/s  = {rate / base:.2f} x baseline")
        train_bc(tmp / "e.npz", tmp / "bc.pt", BCConfig(epochs=5), progress=False)
        bc = PolicyActor(tmp / "bc.pt", deterministic=False)
        with Rollouts(traj) as rollouts:  # SUMO's worker process, started (not timed) by a first rollout
            rollouts.run(Model("warm-up", "policy", constant_velocity), ids[:1], 1, horizon, progress=False)
            for model in (Model("constant velocity", "policy", constant_velocity),
                          Model("SUMO driver", "sumo"),
                          Model("BC policy (sampled)", "policy", bc)):
                t0 = time.perf_counter()
                rs = rollouts.run(model, ids, 1, horizon, progress=False)
                rate = rs.steps.sum() / (time.perf_counter() - t0)
                print(f"rollouts, {model.name:22s} {rate:7.0f} steps/s  = {rate / base:.2f} x baseline")
    # training: the trainer needs a Parquet path (each worker process loads it)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        df.to_parquet(tmp / "traj.parquet")
        extract_experts(tmp / "traj.parquet", ids, tmp / "e.npz", horizon, progress=False)
        results = {}
        for n_envs in (1, 2):
            cfg = ngsim_config("wgail-gp", tmp / "traj.parquet", ids, steps=args.train_steps, num_envs=n_envs,
                               overrides={"steps_per_iteration": 1000, "checkpoint_every": 100})
            t0 = time.perf_counter()
            lines = []
            trainer = train(cfg, tmp / f"run{n_envs}", tmp / "e.npz", log=lines.append)
            timing = pd.read_csv(tmp / f"run{n_envs}" / "timing.csv")
            results[n_envs] = timing["env_steps_per_s"].mean(), timing["env_share"].mean()
            print(f"training WGAIL-GP, {n_envs} SUMO process(es): {results[n_envs][0]:6.0f} env steps/s, "
                  f"{100 * results[n_envs][1]:4.1f}% of wall time in SUMO+features "
                  f"({trainer.iteration} iterations, {time.perf_counter() - t0:.0f} s incl. start-up)")
        print(f"training speed-up of 2 SUMO processes over 1: {results[2][0] / results[1][0]:.2f} x")


if __name__ == "__main__":
    main()
