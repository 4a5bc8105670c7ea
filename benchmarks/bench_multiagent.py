"""Many drivers in one SUMO (``NgsimI80Parallel-v0``) against the single-ego env, on the same scene, in
one run (the machine is shared and noisy: every figure is a ratio to a baseline measured here).

Prints:

1. env throughput: agent steps/s of the multi-agent env with K agents (expert driver, so nobody
   crashes out) against env steps/s of ``NgsimI80-v0`` on the same window (target: K = 50 at least
   10x; K = 1 within 5 %);
2. lidar and features together (:func:`ngsim_gail.envs.observation.observe`) per agent at K agents
   (target <= 20 us at 50);
3. training throughput (sampling and learning, from the training log's ``timing.csv``) of
   ``ngsim train --agents 50`` against single-ego training, both on 2 SUMO processes (target >= 8x);
4. sampling on Ray: 2 local actors against 1 (target >= 1.5x; needs two idle cores);
5. the safety bounds' cost per agent and step, mid-episode at K agents: the features with the side
   neighbours, the own lane's follower and the merging vehicles (what the bounds that read them make
   the env find) against the plain features, and each bound's ``apply`` of
   :data:`~ngsim_gail.envs.safety.SAFETY_BOUNDS` (no target).

    .venv/bin/python benchmarks/bench_multiagent.py [--agents 50] [--horizon 100] [--seed 0]
        [--train-steps 12000] [--skip-ray] [--skip-training]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

import ngsim_gail.envs  # noqa: F401  (registers the envs)
from ngsim_gail.core.multiagent import AgentSampler, make_agent_workers
from ngsim_gail.core.policies import make_policy
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.lanes import lane_map
from ngsim_gail.envs.multiscene import window_candidates
from ngsim_gail.envs.observation import Rectangles, observe
from ngsim_gail.envs.parallel import LIVE, NgsimI80ParallelEnv
from ngsim_gail.envs.safety import SAFETY_BOUNDS, BoundInputs, make_safety
from ngsim_gail.envs.scenes import simulate_traffic
from ngsim_gail.ngsim.data import PARALLEL_ENV_ID, eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.train import ngsim_config, train


def single_steps_per_s(traj, ego: int, t0: float, horizon: int, repeats: int) -> float:
    env = NgsimI80Env(traj, horizon=horizon, driver="expert")
    zero, rates = np.zeros(2, np.float32), []
    try:
        for r in range(repeats + 1):
            env.reset(seed=r, options={"ego_id": ego, "t_start_s": t0})
            n, start, done = 0, time.perf_counter(), False
            while not done:
                _, _, term, trunc, _ = env.step(zero)
                done, n = term or trunc, n + 1
            if r:  # the first episode warms caches up
                rates.append(n / (time.perf_counter() - start))
    finally:
        env.close()
    return float(np.median(rates))


def multi_steps_per_s(traj, agents, t0: float, horizon: int, repeats: int) -> tuple[float, float]:
    """(agent steps/s, mean live agents) of the multi-agent env."""
    env = NgsimI80ParallelEnv(traj, agents=agents, horizon=horizon, t_start_s=t0, driver="expert")
    rates, live = [], []
    try:
        for r in range(repeats + 1):
            env.reset(seed=r)
            n, steps, start = 0, 0, time.perf_counter()
            while env.agents:
                acts = {a: np.zeros(2) for a in env.agents}
                n, steps = n + len(acts), steps + 1
                env.step(acts)
            if r:
                rates.append(n / (time.perf_counter() - start))
                live.append(n / steps)
    finally:
        env.close()
    return float(np.median(rates)), float(np.mean(live))


def features_us_per_agent(traj, agents: list[int], t0: float, horizon: int, repeats: int = 300,
                          side: bool = False) -> tuple[float, BoundInputs, tuple]:
    """Microseconds per agent of one :func:`observe` call for every agent, mid-episode (``side``: with
    the neighbours the side-reading bounds need), what the bounds then see, and the action bounds."""
    env = NgsimI80ParallelEnv(traj, agents=agents, horizon=horizon, t_start_s=t0, driver="expert")
    try:
        env.reset(seed=0)
        for _ in range(horizon // 2):
            env.step({a: np.zeros(2) for a in env.agents})
        a, k = env.scene.agents, env._k
        live = np.flatnonzero(env._status == LIVE)
        bg = env.background.state_many(env.scene, k)
        p = env._pose[:, live]
        cx = np.concatenate([bg.cx, p[0]])
        cy = np.concatenate([bg.cy, p[1]])
        others = Rectangles(cx, cy, np.concatenate([bg.heading, p[2]]), np.concatenate([bg.length, a.length[live]]),
                            np.concatenate([bg.width, a.width[live]]), np.concatenate([bg.vx, p[3] * np.cos(p[2])]),
                            np.concatenate([bg.vy, p[3] * np.sin(p[2])]))
        own = len(bg.cx) + np.arange(live.size)
        gone = np.zeros(live.size, bool)
        times = []
        for _ in range(repeats):
            seg = env._segment[live].copy()
            t = time.perf_counter()
            seen = observe(env.lanes, p[0], p[1], p[2], p[3], a.length[live], a.width[live], others, own, gone,
                           env.beam_rel, env.max_range_m, env.feature_index, seg, side=side)
            times.append(time.perf_counter() - t)
        return 1e6 * float(np.median(times)) / live.size, BoundInputs.of(seen, p[3], a.width[live]), env._action_bounds
    finally:
        env.close()


def bounds_us_per_agent(inputs: BoundInputs, action_bounds, repeats: int = 300) -> dict[str, float]:
    """Microseconds per agent of each safety bound's ``apply`` on ``inputs`` (zero actions)."""
    n = inputs.speed_mps.size
    acts, out = np.zeros((n, 2)), {}
    for name in SAFETY_BOUNDS:
        bound, spent = make_safety(name), []
        for _ in range(repeats):
            t = time.perf_counter()
            bound.apply(acts, inputs, *action_bounds)
            spent.append(time.perf_counter() - t)
        out[name] = 1e6 * float(np.median(spent)) / n
    return out


def training_rate(cfg, run_dir: Path, expert: Path) -> float:
    """Mean agent (or env) steps per second over the run's iterations after the first (timing.csv)."""
    train(cfg, run_dir, expert, force=True, log=lambda _: None)
    timing = pd.read_csv(run_dir / "timing.csv")
    return float(timing["env_steps_per_s"].iloc[1:].mean())


def ray_rate(path: str, workers: int, agents: int, horizon: int, rows: int) -> float:
    import ray

    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        w = make_agent_workers(PARALLEL_ENV_ID, workers, env_kwargs={"trajectories": path, "agents": agents,
                                                                      "horizon": horizon}, ray_address="local")
        sampler = AgentSampler(w)
        torch.manual_seed(0)
        policy = make_policy(w.single_observation_space, w.single_action_space, (100, 100), -1.0, 10.0)
        sampler.reset(0)
        sampler.collect(policy, 200)  # warm-up
        start = time.perf_counter()
        ro = sampler.collect(policy, rows // workers)
        rate = ro.num_steps / (time.perf_counter() - start)
        sampler.close()
        return rate
    finally:
        ray.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", type=int, default=50)
    parser.add_argument("--horizon", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic SUMO traffic")
    parser.add_argument("--repeats", type=int, default=3, help="episodes per env figure (median)")
    parser.add_argument("--train-steps", type=int, default=12000, help="steps of each training run")
    parser.add_argument("--skip-ray", action="store_true")
    parser.add_argument("--skip-training", action="store_true", help="skip figure 3 (the longest)")
    args = parser.parse_args()
    print("config:", json.dumps(vars(args)))
    print("load before (uptime):", os.popen("uptime").read().strip())
    tmp = Path(tempfile.mkdtemp(prefix="bench-multiagent-"))
    frame = simulate_traffic(duration_s=args.horizon * 0.1 + 20.0, seed=args.seed)
    path = tmp / "traffic.parquet"
    frame.to_parquet(path)
    traj = load_trajectories(path)
    start = int(traj.frame[0]) + 10
    t0 = traj.time_of(start)
    full = traj.candidates(args.horizon, start)  # recorded over the whole window: steady agent counts
    cands = window_candidates(traj, lane_map(), start, args.horizon)
    ego = int(full[len(full) // 2])
    chosen = sorted(np.random.default_rng(0).choice(full, size=min(args.agents, len(full)), replace=False).tolist())
    print(f"scene: window t0={t0:.1f} s, {args.horizon} steps; {len(cands)} vehicles can be agents, {len(full)} "
          f"recorded over the whole window; {args.agents} agents drawn among those")

    single = single_steps_per_s(traj, ego, t0, args.horizon, args.repeats)
    one, _ = multi_steps_per_s(traj, [ego], t0, args.horizon, args.repeats)
    many, live = multi_steps_per_s(traj, chosen, t0, args.horizon, args.repeats)
    single2 = single_steps_per_s(traj, ego, t0, args.horizon, args.repeats)  # the baseline again, after
    base = 0.5 * (single + single2)
    print(f"single-ego env (expert driver)  : {single:7.0f} / {single2:.0f} env steps/s (before / after)")
    print(f"multi-agent env, K = 1          : {one:7.0f} agent steps/s = {one / base:.3f}x the single-ego env "
          f"(target within 5 %: 0.95-1.05)")
    print(f"multi-agent env, K = {len(chosen):<3d}        : {many:7.0f} agent steps/s ({live:.1f} live on average) "
          f"= {many / base:.1f}x the single-ego env (target >= 10x)")
    us, _, _ = features_us_per_agent(traj, chosen, t0, args.horizon)
    print(f"lidar + features, {len(chosen)} agents       : {us:7.1f} us per agent (target <= 20)")
    us_side, inputs, action_bounds = features_us_per_agent(traj, chosen, t0, args.horizon, side=True)
    print(f"  with side neighbours, follower, merging: {us_side:7.1f} us per agent = {us_side / us:.2f}x")
    for name, cost in bounds_us_per_agent(inputs, action_bounds).items():
        print(f"  {name:<17s} apply: {cost:7.2f} us per agent")
    if not args.skip_training:
        training(args, tmp, traj, path)
    if not args.skip_ray:
        rows = 20000
        one_w = ray_rate(str(path), 1, args.agents, args.horizon, rows)
        two_w = ray_rate(str(path), 2, args.agents, args.horizon, rows)
        print(f"sampling on Ray, {args.agents} agents each: 1 actor {one_w:.0f}, 2 actors {two_w:.0f} agent steps/s "
              f"= {two_w / one_w:.2f}x (target >= 1.5x)")
    print("load after (uptime):", os.popen("uptime").read().strip())


def training(args, tmp: Path, traj, path: Path) -> None:
    """Figure 3: single-ego training against ``--agents`` training, both on 2 SUMO processes."""

    expert = tmp / "experts.npz"
    ids = eligible_vehicles(traj, args.horizon)[:40].tolist()
    extract_experts(traj, ids, expert, horizon=args.horizon, progress=False)
    pool = traj.first_frame.index.tolist()
    common = {"overrides": {"steps_per_iteration": 4000}}
    cfg1 = ngsim_config("gail", path, ids, steps=args.train_steps, num_envs=2, horizon=args.horizon, **common)
    cfg50 = ngsim_config("gail", path, pool, steps=args.train_steps * 3, num_envs=2, horizon=args.horizon,
                         agents=args.agents, **{"overrides": {"steps_per_iteration": 12000}})
    r1 = training_rate(cfg1, tmp / "train-single", expert)
    r50 = training_rate(cfg50, tmp / "train-agents", expert)
    print(f"training, single ego, 2 SUMO    : {r1:7.0f} env steps/s (sampling and learning)")
    print(f"training, --agents {args.agents}, 2 SUMO : {r50:7.0f} agent steps/s = {r50 / r1:.1f}x (target >= 8x)")


if __name__ == "__main__":
    main()
