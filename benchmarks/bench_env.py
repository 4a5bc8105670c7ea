"""Speed of the NgsimI80 environment against a bare libsumo replay of the same scene.

Prints: env steps/s (ego + features + checks) and bare-replay steps/s measured back to back, in
pairs, in the same process on the same scene (the machine is shared and noisy), their ratio, the reset
time, one 20-beam lidar scan against 150 vehicles (numpy vs. a shapely reference), and the machine's load.

    .venv/bin/python benchmarks/bench_env.py [--pairs 10] [--horizon 150] [--seed 0]

Targets (issue 3): ratio >= 0.67, >= 500 env steps/s, reset <= 50 ms, lidar <= 150 us.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import libsumo
import numpy as np

import ngsim_gail.envs  # noqa: F401  (registers the env)
from ngsim_gail.envs import geometry
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.replay import add_routes, replay_step
from ngsim_gail.envs.scene import Trajectories
from ngsim_gail.envs.scenes import simulate_traffic
from ngsim_gail.envs.sumo import SumoSession


def bare_replay(session: SumoSession, scene) -> float:
    """Seconds for a plain libsumo replay of ``scene``'s background: the env's own replay calls
    (:func:`~ngsim_gail.envs.replay.replay_step`) and SUMO steps, no ego, features or checks."""
    session.load(scene.t0_s, seed=0)
    add_routes()
    start = time.perf_counter()
    for k in range(scene.horizon + 1):
        replay_step(scene, k)
        libsumo.simulationStep()
    return time.perf_counter() - start


def env_episode(env: NgsimI80Env, ego_id: int, t0: float, actions: np.ndarray | None = None
                ) -> tuple[float, float, int]:
    """(reset seconds, step-loop seconds, steps) of one episode; ``actions`` per step (zeros when
    None, which the expert driver ignores)."""
    t = time.perf_counter()
    env.reset(seed=0, options={"ego_id": ego_id, "t_start_s": t0})
    reset_s = time.perf_counter() - t
    if actions is None:
        actions = np.zeros((env.horizon, 2), dtype=np.float32)
    steps = 0
    t = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    return reset_s, time.perf_counter() - t, steps


def busiest_ego(traj: Trajectories, horizon: int) -> tuple[int, float]:
    """The candidate ego whose window holds the most vehicles, and its start time."""
    best = (-1, 0, 0.0)
    start = int(traj.frame[0])
    for vid in traj.candidates(horizon, start)[:40]:
        rows = traj.rows(start, start + horizon)
        x = traj.x[rows][traj.vid[rows] == vid][0]
        crowd = int(np.sum(np.abs(traj.x[rows][traj.frame[rows] == start] - x) < 100.0))
        if crowd > best[1]:
            best = (int(vid), crowd, traj.time_of(start))
    return best[0], best[2]


def lidar_timing(scene, repeats: int = 2000):
    """Median microseconds of one scan vs. the 150-ish vehicles of a frame; numpy and shapely."""
    import shapely

    bg = scene.bg
    r = bg.step_rows[0]
    h, ln, wd = bg.heading[r], bg.length[r], bg.width[r]
    (cx, cy), (vx, vy) = bg.centres, bg.velocity
    cx, cy, vx, vy = cx[r], cy[r], vx[r], vy[r]
    ecx, ecy = geometry.box_centres(scene.ego_x[0], scene.ego_y[0], scene.ego_heading[0], scene.ego_length)
    rel = geometry.beam_angles(20)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        geometry.lidar_scan((ecx, ecy), scene.ego_heading[0], cx, cy, h, ln, wd, vx, vy, (0.0, 0.0), rel)
        times.append(time.perf_counter() - t)
    polys = shapely.polygons(geometry.box_corners(cx, cy, h, ln, wd))
    tree = shapely.STRtree(polys)
    ang = scene.ego_heading[0] + rel
    ends = np.stack([ecx + 100 * np.cos(ang), ecy + 100 * np.sin(ang)], 1)
    origin = shapely.points(ecx, ecy)
    s_times = []
    for _ in range(max(repeats // 20, 20)):
        t = time.perf_counter()
        rays = shapely.linestrings([[(ecx, ecy), tuple(e)] for e in ends])
        hit_rays, hit_polys = tree.query(rays, predicate="intersects")
        shapely.distance(origin, shapely.intersection(rays[hit_rays], polys[hit_polys]))
        s_times.append(time.perf_counter() - t)
    return 1e6 * float(np.median(times)), 1e6 * float(np.median(s_times)), int(len(cx))


def many_lidar_timing(scene, n_agents: int = 50, repeats: int = 200) -> tuple[float, float, int]:
    """Microseconds per agent of one :func:`geometry.lidar_scan_many` call for ``n_agents`` of the
    frame's vehicles (issue 11's multi-agent lidar), and of ``n_agents`` single scans."""
    bg = scene.bg
    r = bg.step_rows[0]
    h, ln, wd = bg.heading[r], bg.length[r], bg.width[r]
    (cx, cy), (vx, vy) = bg.centres, bg.velocity
    cx, cy, vx, vy = cx[r], cy[r], vx[r], vy[r]
    agents = np.arange(min(n_agents, len(cx)))
    origins = np.stack([cx[agents], cy[agents]], 1)
    ev = np.stack([vx[agents], vy[agents]], 1)
    rel = geometry.beam_angles(20)
    batch, single = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        geometry.lidar_scan_many(origins, h[agents], ev, cx, cy, h, ln, wd, vx, vy, rel, own=agents)
        batch.append(time.perf_counter() - t)
    for _ in range(max(repeats // 10, 5)):
        t = time.perf_counter()
        for a in agents:
            geometry.lidar_scan(origins[a], h[a], cx, cy, h, ln, wd, vx, vy, ev[a], rel)
        single.append(time.perf_counter() - t)
    n = len(agents)
    return 1e6 * float(np.median(batch)) / n, 1e6 * float(np.median(single)) / n, n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=10, help="back-to-back (bare, env) episode pairs")
    parser.add_argument("--horizon", type=int, default=150, help="steps per episode")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic SUMO traffic")
    args = parser.parse_args()
    print("config:", json.dumps(vars(args)))
    print("load before (uptime):", os.popen("uptime").read().strip())
    t = time.perf_counter()
    frame = simulate_traffic(duration_s=args.horizon * 0.1 + 2.0, seed=args.seed)
    traj = Trajectories(frame)
    ego_id, t0 = busiest_ego(traj, args.horizon)
    env = NgsimI80Env(traj, ego_id=ego_id, t_start_s=t0, horizon=args.horizon, driver="expert")
    env.reset(seed=0)
    scene = env.scene
    counts = [r.stop - r.start for r in scene.bg.step_rows]
    print(f"scene: {scene.name}: {scene.n_background} background vehicles, {min(counts)}-{max(counts)} "
          f"at once (mean {np.mean(counts):.1f}); built in {time.perf_counter() - t:.1f} s")
    bare, envs, resets = [], [], []
    for pair in range(args.pairs + 1):  # pair 0 warms caches up and is not counted
        # the bare replay reloads the env's own SUMO session, as every env reset does
        b_rate = (scene.horizon + 1) / bare_replay(env._sumo, scene)
        reset_s, loop_s, steps = env_episode(env, ego_id, t0)
        if pair:
            bare.append(b_rate)
            envs.append(steps / loop_s)
            resets.append(reset_s)
    expert_actions = np.clip(scene.expert_actions(), env.action_space.low, env.action_space.high).astype(np.float32)
    env.close()
    policy = NgsimI80Env(traj, ego_id=ego_id, t_start_s=t0, horizon=args.horizon, driver="policy")
    pol = [env_episode(policy, ego_id, t0, expert_actions) for _ in range(3)]
    policy.close()
    reactive = NgsimI80Env(traj, ego_id=ego_id, t_start_s=t0, horizon=args.horizon, background="reactive",
                           driver="expert")
    react = [env_episode(reactive, ego_id, t0) for _ in range(3)]
    reactive.close()
    b, e = float(np.median(bare)), float(np.median(envs))
    ratios = np.array(envs) / np.array(bare)
    print(f"bare libsumo replay : {b:7.0f} steps/s median, {max(bare):.0f} best  "
          f"(runs: {', '.join(f'{x:.0f}' for x in bare)})")
    print(f"env (expert driver) : {e:7.0f} steps/s median, {max(envs):.0f} best  "
          f"(runs: {', '.join(f'{x:.0f}' for x in envs)})")
    print(f"ratio env / bare    : {float(np.median(ratios)):7.2f} median of {len(ratios)} back-to-back pairs "
          f"(range {ratios.min():.2f}-{ratios.max():.2f}; target >= 0.67; env target >= 500 steps/s)")
    print(f"reset               : {1e3 * float(np.median(resets)):7.1f} ms median, "
          f"{1e3 * max(resets):.1f} ms max over {len(resets)} resets (target <= 50 ms)")
    print(f"env, policy driver fed the expert's actions (informative): "
          f"{float(np.median([s / t for _, t, s in pol])):.0f} steps/s, {pol[0][2]} steps")
    print(f"env, reactive background (informative): "
          f"{float(np.median([s / t for _, t, s in react])):.0f} steps/s")
    numpy_us, shapely_us, n = lidar_timing(scene)
    print(f"lidar 20 beams vs {n} vehicles: {numpy_us:.1f} us numpy (target <= 150), "
          f"{shapely_us:.0f} us shapely STRtree reference")
    per_agent, per_single, n_agents = many_lidar_timing(scene)
    print(f"lidar 20 beams for {n_agents} agents vs {n} vehicles in one call: {per_agent:.1f} us per agent "
          f"({per_single:.1f} us per agent as {n_agents} single scans; issue 11 target <= 20 us with the features)")
    print("load after (uptime):", os.popen("uptime").read().strip())


if __name__ == "__main__":
    main()
