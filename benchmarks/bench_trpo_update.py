"""Cost of TRPO's conjugate-gradient solve for the demo's GRU policy, at the demo's batch shape.

The solve needs ``cg_iters`` Fisher-vector products. Measured in one run, so that the ratio holds on
a noisy machine:

* baseline: each product rebuilds π_θ, the KL and ∇_θ D̄_KL (one unrolled pass of the sequences and
  a backward pass with its graph, then the second backward);
* the trainer's: :func:`~ngsim_gail.core.trpo.fisher_product` builds ∇_θ D̄_KL once per update and
  each product is the second backward alone.

Both must give the same step (checked). The batch: 16,000 rows, 50 agent columns of 320 steps,
episodes of 100 steps (the demo's ``steps_per_iteration`` and windows), 52 inputs, a GRU of 32.

    .venv/bin/python benchmarks/bench_trpo_update.py [--repeats 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from ngsim_gail.core.policies import GaussianGRUPolicy
from ngsim_gail.core.sequences import segments_of
from ngsim_gail.core.trpo import conjugate_gradient, fisher_product, fisher_vector_product, flat_grad


def batch(columns: int = 50, steps: int = 320, episode: int = 100, obs_dim: int = 52, hidden: int = 32):
    """A policy and a batch of random inputs in the trainer's sequence layout."""
    torch.manual_seed(0)
    policy = GaussianGRUPolicy(obs_dim, 2, hidden)
    obs = torch.randn(columns * steps, obs_dim)
    actions = torch.randn(columns * steps, 2)
    starts = np.zeros((steps, columns), bool)
    starts[::episode] = True
    segments = segments_of(starts, np.zeros((int(starts.sum()), hidden), np.float32))
    return policy, obs, actions, segments


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the trainer's default: 1)")
    parser.add_argument("--cg-iters", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    policy, obs, actions, segments = batch()
    params = list(policy.parameters())
    g = flat_grad(policy.distribution(obs, segments).log_prob(actions).mean(), params)

    def rebuilt() -> torch.Tensor:
        return conjugate_gradient(lambda v: fisher_vector_product(policy, obs, v, 0.1, segments), g, args.cg_iters)

    def built_once() -> torch.Tensor:
        return conjugate_gradient(fisher_product(policy, obs, 0.1, segments), g, args.cg_iters)

    times: dict[str, list[float]] = {"rebuilt per product": [], "built once": []}
    steps: dict[str, torch.Tensor] = {}
    for _ in range(args.repeats):
        for name, solve in (("rebuilt per product", rebuilt), ("built once", built_once)):
            t0 = time.perf_counter()
            steps[name] = solve()
            times[name].append(time.perf_counter() - t0)
    torch.testing.assert_close(steps["built once"], steps["rebuilt per product"], rtol=1e-5, atol=1e-7)
    base = float(np.median(times["rebuilt per product"]))
    print(f"conjugate gradient, {args.cg_iters} Fisher-vector products, GRU policy, {obs.shape[0]} rows in "
          f"{segments.mask.shape[1]} sequences of up to {segments.mask.shape[0]} steps, {args.threads} thread(s):")
    for name, ts in times.items():
        med = float(np.median(ts))
        print(f"  {name:20s} median {med:6.3f} s over {len(ts)} repeats   ratio to the baseline {med / base:5.2f}")
    print("  both solves give the same step (checked)")


if __name__ == "__main__":
    main()
