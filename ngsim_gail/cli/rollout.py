"""``ngsim-gail rollout``: drive one scene with a given driver and write SUMO's FCD output.

    ngsim-gail rollout --trajectories trajectories-0400-0415.parquet --ego 1234 \\
        --driver expert|sumo|CHECKPOINT --fcd-output runs/rollout/fcd.xml --seed 0
    ngsim-gail rollout --trajectories trajectories-0400-0415.parquet --agents 50|all \\
        --driver expert|sumo|CHECKPOINT --fcd-output runs/rollout/fcd.xml --seed 0

With ``--agents`` the vehicles of one window (``--t-start``, or drawn with ``--seed``) are all
driven at once (``NgsimI80Parallel-v0``); the FCD file holds them with vehicle type ``agent`` and
the background with SUMO's default type.

The FCD format follows the extension (.xml, .csv, .parquet). Next to it, ``<fcd>.rollout.json``
records the full configuration and the episode's outcome. Existing outputs are kept unless
``--force``. Exit codes: 0 done, 2 bad input, 1 other failure.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.guard import agents_count, positive_int, seed
from ngsim_gail.base.outputs import refuse_existing, write_json
from ngsim_gail.core.checkpoint import CheckpointError
from ngsim_gail.envs.env import NgsimI80Env
from ngsim_gail.envs.episode import Driver, drive_episode, drive_parallel_episode
from ngsim_gail.envs.features import missing_features_hint
from ngsim_gail.envs.parallel import NgsimI80ParallelEnv
from ngsim_gail.envs.safety import SAFETY_BOUNDS


def load_policy_driver(checkpoint: str | Path, env: NgsimI80Env, deterministic: bool = True) -> Driver:
    """A function ``obs -> action`` from a training checkpoint of :mod:`ngsim_gail.core`, checked
    against ``env``'s observation and action sizes.

    The checkpoint is read by :func:`ngsim_gail.core.policies.load_policy` (``torch.load`` with
    ``weights_only=True``), which rebuilds the policy from its ``policy_spec`` and ``policy``
    state dict, observation standardisation included.
    """
    import torch

    from ngsim_gail.core.policies import Actor, load_policy  # torch only when a checkpoint drives

    torch.set_num_threads(1)  # one observation (or one step's agents) at a time: more threads only contend
    policy = load_policy(checkpoint)
    obs_space, act_space = ((env.observation_space, env.action_space) if isinstance(env, NgsimI80Env) else
                            (env.observation_space(None), env.action_space(None)))
    n_obs, n_act = obs_space.shape[0], act_space.shape[0]
    if policy.obs_dim != n_obs or getattr(policy, "act_dim", None) != n_act:
        raise CheckpointError(f"--driver {checkpoint}: the policy maps {policy.obs_dim} observations to "
                              f"{getattr(policy, 'act_dim', '?')} actions; this env has {n_obs} and {n_act}"
                              + missing_features_hint(policy.obs_dim, env.n_beams))
    return Actor(policy, deterministic)


class RolloutRunner:
    """One scene's env (and policy) in a SUMO worker process (:class:`ngsim_gail.ngsim.worker.Worker`):
    a segmentation fault in SUMO ends the worker, not the command."""

    def __init__(self, trajectories: str, horizon: int, driver: str, background: str, fcd_output: str,
                 deterministic: bool, safety: str | None, *env_args):
        env_driver = driver if driver in ("expert", "sumo") else "policy"
        self.env = self._make_env(trajectories, horizon, env_driver, background, fcd_output, safety, *env_args)
        try:
            self.policy = None if env_driver != "policy" else load_policy_driver(driver, self.env, deterministic)
        except BaseException:
            self.env.close()
            raise

    def _make_env(self, trajectories, horizon, driver, background, fcd_output, safety):
        return NgsimI80Env(trajectories, horizon=horizon, driver=driver, background=background, fcd_output=fcd_output,
                           safety=safety)

    def __call__(self, seed: int, ego_id: int | None, t_start_s: float | None) -> dict:
        return drive_episode(self.env, self.policy, seed, ego_id=ego_id, t_start_s=t_start_s)

    def close(self) -> None:
        self.env.close()  # SUMO finishes the FCD file


class ParallelRolloutRunner(RolloutRunner):
    """:class:`RolloutRunner` for one window of the multi-agent env (``--agents``; its extra argument)."""

    def _make_env(self, trajectories, horizon, driver, background, fcd_output, safety, agents):
        return NgsimI80ParallelEnv(trajectories, agents=agents, horizon=horizon, driver=driver,
                                   background=background, fcd_output=fcd_output, safety=safety)

    def __call__(self, seed: int, ego_id: int | None, t_start_s: float | None) -> dict:
        return drive_parallel_episode(self.env, self.policy, seed, t_start_s=t_start_s)


def _safety_of(driver: str, option: str | None) -> str | None:
    """The safety bound of the rollout: none for the recording and SUMO's models; for a checkpoint the one
    it was trained with, unless ``--safety`` names one (``none``: without)."""
    if driver in ("expert", "sumo"):
        return None
    from ngsim_gail.ngsim.baselines import model_safety

    return model_safety(driver, option)


def _cmd_rollout(args: argparse.Namespace) -> int:
    from ngsim_gail.base.errors import RunFailedError
    from ngsim_gail.envs.sumo import remove_partial_fcd
    from ngsim_gail.ngsim.worker import Worker, run_retried

    if args.agents is None and args.ego is None and not args.random:
        raise BadInputError("give --ego ID, --random or --agents K|all")
    fcd = Path(args.fcd_output)
    record = fcd.with_name(fcd.name + ".rollout.json")
    refuse_existing([fcd, record], args.force)
    # the env writes the FCD here; it becomes the output only once the episode has succeeded
    partial = fcd.with_name(f".{fcd.stem}.rollout-{os.getpid()}{fcd.suffix}")
    summary = None
    safety = _safety_of(args.driver, args.safety)
    try:
        runner, extra = (RolloutRunner, ()) if args.agents is None else (ParallelRolloutRunner, (args.agents,))
        with Worker(runner, str(args.trajectories), args.horizon, args.driver, args.background,
                    str(partial), not args.stochastic, safety, *extra) as worker:
            summary, deaths = run_retried(worker, args.seed, None if args.random else args.ego, args.t_start,
                                          what=f"the rollout of {args.trajectories}",
                                          after_death=lambda died: remove_partial_fcd(partial.parent, died.pid))
        if summary is None:
            raise RunFailedError(f"SUMO crashed in both attempts of the rollout ({'; '.join(map(str, deaths))}); "
                                 "nothing written")
    finally:
        if summary is None:
            partial.unlink(missing_ok=True)
    os.replace(partial, fcd)
    config = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()
              if k not in ("func", "command_prog")}
    config["safety"] = safety  # as resolved: a checkpoint's own bound when --safety was not given
    write_json(record, {"config": config, "summary": summary, "fcd_output": str(fcd)})
    if args.agents is None:
        print(f"rollout: ego {summary['ego_id']} from t={summary['t0_s']:.1f} s, {summary['steps']} steps, "
              f"ended by {summary['end']}, {summary['background_vehicles']} background vehicles, "
              f"final position error {summary['final_position_error_m']:.2f} m -> {fcd}")
    else:
        print(f"rollout: {summary['agents']} agents from t={summary['t0_s']:.1f} s, {summary['steps']} steps, "
              f"{summary['agent_steps']} agent steps, ended by {summary['ended_by']}, "
              f"{summary['background_vehicles']} background vehicles, mean final position error "
              f"{summary['final_position_error_m']:.2f} m -> {fcd}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``rollout`` sub-command."""
    p = subparsers.add_parser("rollout", help="drive one I-80 scene in SUMO and write its FCD output",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trajectories", required=True, help="cleaned-trajectory Parquet file")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--ego", type=int, help="vehicle_id of the ego")
    who.add_argument("--random", action="store_true", help="draw the ego (with --seed) among those that fit")
    who.add_argument("--agents", type=agents_count, help="drive K (drawn with --seed) or all vehicles of a window "
                                                         "at once (the multi-agent env)")
    p.add_argument("--driver", required=True,
                   help="'expert' (the recording), 'sumo' (SUMO's own models) or a policy checkpoint path")
    p.add_argument("--fcd-output", required=True, help="FCD file to write (.xml, .csv or .parquet)")
    p.add_argument("--seed", type=seed, required=True, help="seed of the episode (ego draw, SUMO)")
    p.add_argument("--t-start", type=float, default=None,
                   help="window start, data time in s (default: ego's first frame)")
    p.add_argument("--horizon", type=positive_int, default=100, help="steps of 0.1 s (default 100)")
    p.add_argument("--background", choices=("replay", "reactive"), default="replay")
    p.add_argument("--stochastic", action="store_true", help="sample the policy instead of its mean")
    p.add_argument("--safety", choices=("none", *SAFETY_BOUNDS),
                   help="the safety bound on a checkpoint's actions (default: the one it was trained with)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=_cmd_rollout)
