"""Training throughput of the learning core on Hopper-v5 (env steps per second, everything included).

Measured in one run, so the ratios hold on a noisy shared machine:

* baseline: the bare vector env stepped with random actions (no policy, no learning);
* sampling only: the same env driven by the Gaussian policy (batched inference over the envs);
* full iterations of ``trpo`` (true reward), ``gail`` and ``wgail-gp``: sampling, discriminator update,
  rewards, GAE, TRPO (CG + line search) and value regression, with the thesis presets.

The imitation runs need an expert file: ``--expert FILE`` (e.g. ``benchmarks/data/Hopper-v5/expert_18traj.npz``);
without one, the benchmark writes a stand-in from random-policy rollouts (the discriminator's cost
does not depend on what the data shows) and says so.

    .venv/bin/python benchmarks/bench_core_throughput.py [--iterations 4] [--num-envs 8] [--expert FILE]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from ngsim_gail.core.config import Config
from ngsim_gail.core.expert_data import write_expert_data
from ngsim_gail.core.policies import make_policy
from ngsim_gail.core.rollout import Sampler, make_vector_env, run_episode
from ngsim_gail.core.trainer import Trainer

ENV = "Hopper-v5"


def bare_env_rate(num_envs: int, steps: int) -> float:
    envs = make_vector_env(ENV, num_envs)
    envs.reset(seed=0)
    envs.action_space.seed(0)
    t0 = time.perf_counter()
    for _ in range(steps // num_envs):
        envs.step(envs.action_space.sample())
    rate = (steps // num_envs) * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def sampling_rate(num_envs: int, steps: int) -> float:
    envs = make_vector_env(ENV, num_envs)
    sampler = Sampler(envs)
    policy = make_policy(envs.single_observation_space, envs.single_action_space)
    sampler.reset(0)
    t0 = time.perf_counter()
    ro = sampler.collect(policy, steps // num_envs)
    rate = ro.num_steps / (time.perf_counter() - t0)
    sampler.close()
    return rate


def stand_in_expert(path: Path) -> Path:
    env = gym.make(ENV)
    env.action_space.seed(0)
    episodes = []
    while sum(len(e.rewards) for e in episodes) < 18_000:
        episodes.append(run_episode(env, lambda _obs: env.action_space.sample(), len(episodes)))
    return write_expert_data(path, np.concatenate([e.observations for e in episodes]),
                             np.concatenate([e.actions for e in episodes]), [len(e.rewards) for e in episodes],
                             ENV)


def full_rate(preset: str, expert: Path | None, num_envs: int, iterations: int, work: Path) -> dict:
    cfg = Config.from_preset(preset, env_id=ENV, num_envs=num_envs, seed=0,
                             total_env_steps=10**9, checkpoint_every=10**6)
    trainer = Trainer.new(cfg, work / preset, expert=expert if cfg.algo != "trpo" else None, force=True,
                          log=lambda _m: None)
    trainer.iterate()  # warm-up (the reference return, first-call allocations)
    t0 = time.perf_counter()
    steps0 = trainer.env_steps
    for _ in range(iterations):
        trainer.iterate()
    elapsed = time.perf_counter() - t0
    trainer.sampler.close()
    return {"steps_per_s": (trainer.env_steps - steps0) / elapsed, "batch": cfg.steps_per_iteration,
            "s_per_iter": elapsed / iterations}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--expert", type=Path)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (the trainer's default is 1)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"Hopper-v5 throughput, {args.num_envs} sync envs, torch {torch.__version__} with "
          f"{torch.get_num_threads()} thread(s)")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        expert = args.expert
        if expert is None:
            expert = stand_in_expert(work / "stand_in_expert.npz")
            print("expert data: stand-in from random rollouts (18,000 pairs); pass --expert for a real one")
        base = bare_env_rate(args.num_envs, 20_000)
        print(f"{'bare env, random actions (baseline)':44s} {base:8.0f} steps/s   1.00x")
        samp = sampling_rate(args.num_envs, 20_000)
        print(f"{'sampling with batched policy inference':44s} {samp:8.0f} steps/s   {samp / base:.2f}x")
        one = sampling_rate(1, 5_000)
        print(f"{'sampling, 1 env (unbatched inference)':44s} {one:8.0f} steps/s   {one / base:.2f}x")
        for preset in ("expert-trpo", "thesis-gail", "thesis-wgail-gp", "thesis-wgail"):
            r = full_rate(preset, expert, args.num_envs, args.iterations, work)
            print(f"{'full training, ' + preset:44s} {r['steps_per_s']:8.0f} steps/s   "
                  f"{r['steps_per_s'] / base:.2f}x   ({r['batch']} steps/iter, {r['s_per_iter']:.2f} s/iter)")


if __name__ == "__main__":
    main()
