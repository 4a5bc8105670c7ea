"""``ngsim-gail rollout``: drive one scene with a given driver and write SUMO's FCD output.

    ngsim-gail rollout --trajectories trajectories-0400-0415.parquet --ego 1234 \\
        --driver expert|sumo|CHECKPOINT --fcd-output runs/rollout/fcd.xml --seed 0

The FCD format follows the extension (.xml, .csv, .parquet). Next to it, ``<fcd>.rollout.json``
records the full configuration and the episode's outcome. Existing outputs are kept unless
``--force``. Exit codes: 0 done, 2 bad input, 1 other failure.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from preprocessing.outputs import write_json

from .env import NgsimI80Env
from .replay import SimulationError
from .scene import SceneError
from .sumo import SumoStartError

Driver = Callable[[np.ndarray], np.ndarray]


def load_policy_driver(checkpoint: str | Path, deterministic: bool = True) -> Driver:
    """A function ``obs -> action`` from a training checkpoint of :mod:`ngsim_gail.core`.

    The checkpoint is read by :func:`ngsim_gail.core.policies.load_policy` (``torch.load`` with
    ``weights_only=True``), which rebuilds the policy from its ``policy_spec`` and ``policy``
    state dict, observation standardisation included. This is the one seam between the
    simulation and the learner: any callable with this signature can drive a rollout.
    """
    from ngsim_gail.core.policies import load_policy  # noqa: PLC0415  (torch only for checkpoints)

    policy = load_policy(checkpoint)
    return lambda obs: policy.act(obs, deterministic=deterministic)


def rollout(env: NgsimI80Env, driver: Driver | None, seed: int, ego_id: int | None = None,
            t_start_s: float | None = None) -> dict:
    """Run one episode; ``driver`` maps observations to actions (None for the expert and SUMO
    drivers, whose actions the env ignores). Returns the episode's summary."""
    obs, info = env.reset(seed=seed, options={"ego_id": ego_id, "t_start_s": t_start_s})
    zero = np.zeros(2, dtype=np.float32)
    low, high = env.action_space.low, env.action_space.high
    steps, terminated, truncated = 0, False, False
    position_error = []
    while not (terminated or truncated):
        action = zero if driver is None else np.clip(np.asarray(driver(obs), dtype=np.float32), low, high)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        position_error.append(np.hypot(info["ego_x_m"] - info["recorded_x_m"], info["ego_y_m"] - info["recorded_y_m"]))
    reason = "horizon" if truncated else next(f for f in ("collision", "offroad", "reversing") if info[f])
    return {"ego_id": int(info["ego_id"]), "t0_s": round(env._scene.t0_s, 3), "steps": steps, "end": reason,
            "background_vehicles": env._scene.n_background,
            "final_position_error_m": float(position_error[-1]),
            "mean_position_error_m": float(np.mean(position_error))}


def _cmd_rollout(args: argparse.Namespace) -> int:
    fcd = Path(args.fcd_output)
    record = fcd.with_name(fcd.name + ".rollout.json")
    existing = [str(p) for p in (fcd, record) if p.exists()]
    if existing and not args.force:
        print(f"ngsim-gail rollout: {', '.join(existing)} exist(s); pass --force to overwrite", file=sys.stderr)
        return 2
    if args.driver in ("expert", "sumo"):
        env_driver, policy = args.driver, None
    else:
        env_driver = "policy"
        try:
            policy = load_policy_driver(args.driver, deterministic=not args.stochastic)
        except (ValueError, OSError, KeyError) as exc:  # CheckpointError is a ValueError
            print(f"ngsim-gail rollout: --driver {args.driver}: {exc}", file=sys.stderr)
            return 2
    # the env writes the FCD here; it becomes the output only once the episode has succeeded
    partial = fcd.with_name(f".{fcd.stem}.rollout-{os.getpid()}{fcd.suffix}")
    try:
        env = NgsimI80Env(args.trajectories, horizon=args.horizon, driver=env_driver,
                          background=args.background, fcd_output=partial)
    except ValueError as exc:  # SceneError is a ValueError
        print(f"ngsim-gail rollout: {exc}", file=sys.stderr)
        return 2
    code = 0
    try:
        summary = rollout(env, policy, args.seed, ego_id=None if args.random else args.ego,
                          t_start_s=args.t_start)
    except ValueError as exc:  # bad scene or action: SceneError is a ValueError
        print(f"ngsim-gail rollout: {exc}", file=sys.stderr)
        code = 2
    except (SimulationError, SumoStartError) as exc:
        print(f"ngsim-gail rollout: {exc}", file=sys.stderr)
        code = 1
    finally:
        env.close()  # SUMO finishes the FCD file
        if code:
            partial.unlink(missing_ok=True)
    if code:
        return code
    os.replace(partial, fcd)
    config = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k != "func"}
    write_json(record, {"config": config, "summary": summary, "fcd_output": str(fcd)})
    print(f"rollout: ego {summary['ego_id']} from t={summary['t0_s']:.1f} s, {summary['steps']} steps, "
          f"ended by {summary['end']}, {summary['background_vehicles']} background vehicles, "
          f"final position error {summary['final_position_error_m']:.2f} m -> {fcd}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``rollout`` sub-command."""
    p = subparsers.add_parser("rollout", help="drive one I-80 scene in SUMO and write its FCD output",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trajectories", required=True, help="cleaned-trajectory Parquet file")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--ego", type=int, help="vehicle_id of the ego")
    who.add_argument("--random", action="store_true", help="draw the ego (with --seed) among those that fit")
    p.add_argument("--driver", required=True,
                   help="'expert' (the recording), 'sumo' (SUMO's own models) or a policy checkpoint path")
    p.add_argument("--fcd-output", required=True, help="FCD file to write (.xml, .csv or .parquet)")
    p.add_argument("--seed", type=int, required=True, help="seed of the episode (ego draw, SUMO)")
    p.add_argument("--t-start", type=float, default=None, help="window start, data time in s (default: ego's first frame)")
    p.add_argument("--horizon", type=int, default=100, help="steps of 0.1 s (default 100)")
    p.add_argument("--background", choices=("replay", "reactive"), default="replay")
    p.add_argument("--stochastic", action="store_true", help="sample the policy instead of its mean")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=_cmd_rollout)
