"""The training loop: TRPO on the true reward (experts) or GAIL / WGAIL / WGAIL-GP (thesis algorithms 5, 6).

Per iteration i:

1. sample ``steps_per_iteration`` steps with π_θ from the vector envs (envs restart, seeded, right after
   every checkpoint so that a resumed run samples exactly what an uninterrupted one would);
2. update the running observation statistics with the batch (they are then fixed: π_old uses them too);
3. rewards: the env's (``trpo``), or the discriminator's after its update on expert vs. policy pairs;
4. GAE(γ, λ) advantages and returns with V_φ, bootstrapping on truncation only;
5. one TRPO step on π_θ (none in the first ``policy_warmup_iterations``; late in a run with ``final_std``,
   σ is then pulled towards its final value), then V_φ regression on the returns;
6. one metrics line (printed and appended to ``metrics.csv``); a checkpoint every ``checkpoint_every``.

A run directory holds ``config.json``, ``reference.json`` (random / expert / solved returns for the
scaled return), ``versions.json`` (Python and the package versions it ran on: started, and each resume
under other versions), ``metrics.csv`` and ``checkpoint.pt`` (the latest good state, replaced atomically).

:meth:`Trainer.new` starts a run, :meth:`Trainer.resume` continues one from its checkpoint; neither runs
an episode (the random policy's reference return is measured by :meth:`Trainer.start`, when training
starts). :meth:`Trainer.train` takes callbacks (:mod:`ngsim_gail.core.callbacks`). A NaN or inf is
reported where it is found, as :class:`TrainingDiverged`.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ngsim_gail.base.errors import BadInputError, RunFailedError
from ngsim_gail.base.outputs import file_sha256, refuse_occupied_dir, write_text
from ngsim_gail.base.provenance import software_versions, version_changes
from ngsim_gail.core.callbacks import Callback, CallbackList
from ngsim_gail.core.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from ngsim_gail.core.config import IMITATION_ALGOS, Config, ConfigError, check_resume_config
from ngsim_gail.core.discriminators import Discriminator
from ngsim_gail.core.divergence import TrainingDiverged, check_parameters
from ngsim_gail.core.expert_data import ExpertData, load_expert_data
from ngsim_gail.core.gae import compute_gae
from ngsim_gail.core.metrics_file import truncate_rows
from ngsim_gail.core.multiagent import AgentSampler, make_agent_workers, parallel_random_return
from ngsim_gail.core.policies import RunningMeanStd, ValueNet, load_policy, make_policy
from ngsim_gail.core.rollout import (
    ENV_WORKER_DIED,
    EpisodeWindow,
    Rollout,
    Sampler,
    base_env_id,
    check_env_id,
    env_name,
    is_parallel_env,
    make_vector_env,
    random_policy_return,
)
from ngsim_gail.core.trpo import TRPOStats, fit_value, trpo_step

METRICS_COLUMNS = ("iteration", "env_steps", "wall_time_s", "true_return", "scaled_return", "disc_loss",
                   "wasserstein", "kl", "entropy", "value_loss", "disc_expert_acc", "disc_policy_acc",
                   "surrogate_gain", "line_search_steps", "episodes", "reward_absorbing", "sampling_s",
                   "learning_s")

# Returns at which the thesis calls an env solved (scaled return 1); otherwise the expert's return is used.
SOLVED_RETURNS = {"HalfCheetah": 4800.0, "Hopper": 3800.0}


class RunDirError(BadInputError):
    """A run directory cannot be used as asked (exists without --force/--resume, or nothing to resume)."""


def solved_return(env_id: str, expert_return: float | None) -> float:
    name = env_name(env_id)
    if name in SOLVED_RETURNS:
        return SOLVED_RETURNS[name]
    if expert_return is not None and math.isfinite(expert_return):
        return float(expert_return)
    if is_parallel_env(env_id):
        return float("nan")
    spec = gym.spec(base_env_id(env_id))
    return float(spec.reward_threshold) if spec.reward_threshold is not None else float("nan")


def scaled_return(value: float, random_return: float, solved: float) -> float:
    """Thesis §4.1: 0 = a random policy, 1 = solved."""
    return (value - random_return) / (solved - random_return) if solved != random_return else float("nan")


def state_action_inputs(obs: np.ndarray, actions: np.ndarray, action_space: gym.Space) -> torch.Tensor:
    """x = (s, a, 0) rows for the discriminator; discrete actions one-hot; the last column is the
    absorbing-state indicator (0 for every real pair)."""
    obs = np.asarray(obs, np.float32).reshape(len(obs), -1)
    if isinstance(action_space, gym.spaces.Discrete):
        acts = np.eye(int(action_space.n), dtype=np.float32)[np.asarray(actions, np.int64).reshape(-1)]
    else:
        acts = np.asarray(actions, np.float32).reshape(len(actions), -1)
    return torch.from_numpy(np.concatenate([obs, acts, np.zeros((len(obs), 1), np.float32)], axis=1))


def augmented_rewards(rewards: np.ndarray, rollout: Rollout, penalties: dict[str, float]) -> np.ndarray:
    """RAIL's reward augmentation: ``rewards`` (T, N) less ``weight * info[key]`` of each step's own
    info, for each ``key: weight`` of ``penalties``; :class:`ConfigError` for a key the env never reports."""
    out = np.array(rewards, dtype=np.float64)
    for key, weight in penalties.items():
        values = rollout.step_info(key)
        if np.isnan(values).all():
            raise ConfigError(f"reward_penalties: the env's infos hold no {key!r}")
        out -= float(weight) * np.nan_to_num(values, nan=0.0)
    return out


class RewardScaler:
    """r / std(discounted return), the running std kept per run (SB3's VecNormalize reward scaling)."""

    def __init__(self, num_envs: int, gamma: float):
        self.gamma = gamma
        self.rms = RunningMeanStd(())
        self.ret = np.zeros(num_envs)

    def scale(self, rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        out = np.empty_like(rewards)
        for t in range(len(rewards)):
            self.ret = self.ret * self.gamma + rewards[t]
            self.rms.update(torch.as_tensor(self.ret))
            out[t] = rewards[t] / math.sqrt(float(self.rms.var) + 1e-8)
            self.ret[dones[t]] = 0.0
        return out


class Trainer:
    """One run in ``run_dir``: :meth:`new` or :meth:`resume` it, then :meth:`train` (or :meth:`iterate`).

    The constructor is both (``resume=True`` continues, ``force=True`` lets a new run replace the one in
    ``run_dir``) and runs named steps: validate (every check before anything is deleted or written, so
    bad input loses nothing), build the envs, build the models, then restore the checkpoint or prepare
    the run directory. It runs no episode.
    """

    def __init__(self, config: Config, run_dir: str | Path, expert: str | Path | None = None,
                 resume: bool = False, force: bool = False, log: Callable[[str], None] = print,
                 ray_address: str | None = None):
        self.cfg = config
        self.run_dir = Path(run_dir)
        self.log = log
        self.ray_address = ray_address  # multi-agent envs: sample on Ray actors (not in the config: it
        # changes where the envs run, not what they sample)
        self.ckpt_path = self.run_dir / "checkpoint.pt"
        self.metrics_path = self.run_dir / "metrics.csv"
        torch.set_num_threads(config.torch_threads)

        resume_state = self._validate(resume, force)
        if resume_state is not None and expert is None and resume_state.get("expert_path"):
            expert = resume_state["expert_path"]
        self.expert_path = None if expert is None else str(Path(expert).resolve())
        data = self._load_expert(expert)
        self.input_digests = self._input_digests()
        if resume_state is not None:
            self._check_same_inputs(resume_state)
        self._build_envs()
        try:
            self._check_expert(data, expert)
            self._build_models(start_policy=resume_state is None)
        except BaseException:
            self.envs.close()
            raise
        self.iteration = 0
        self.last_row: dict[str, float] | None = None
        """The metrics of the latest iteration (as written to ``metrics.csv``)."""
        self.env_steps = 0
        self.wall_time = 0.0
        self.window = EpisodeWindow(max(10, config.num_envs))
        self.reference: dict[str, Any] | None = None
        """Returns of the scaled return (:meth:`start` measures them for a new run)."""
        if resume_state is not None:
            self._restore(resume_state)
        else:
            self._prepare_run_dir()
        self._record_versions(resume_state is not None)

    @classmethod
    def new(cls, config: Config, run_dir: str | Path, expert: str | Path | None = None, force: bool = False,
            log: Callable[[str], None] = print, ray_address: str | None = None) -> Trainer:
        """A new run of ``config`` in ``run_dir``; an occupied ``run_dir`` is refused unless ``force``
        (then its run is replaced)."""
        return cls(config, run_dir, expert, force=force, log=log, ray_address=ray_address)

    @classmethod
    def resume(cls, run_dir: str | Path, config: Config | None = None, expert: str | Path | None = None,
               log: Callable[[str], None] = print, ray_address: str | None = None) -> Trainer:
        """The run in ``run_dir``, continued from its checkpoint. ``config`` (default: the checkpoint's)
        must be the run's own; ``expert`` defaults to the run's expert file."""
        run_dir = Path(run_dir)
        if config is None:
            config = Config.from_dict(_checkpoint_to_resume(run_dir)["config"])
        return cls(config, run_dir, expert, resume=True, log=log, ray_address=ray_address)

    # ------------------------------------------------------------------------------------------------
    def _validate(self, resume: bool, force: bool) -> dict | None:
        """Check the env id and the run directory; the checkpoint to resume from, or None for a new run."""
        check_env_id(self.cfg.env_id)
        if resume:
            state = _checkpoint_to_resume(self.run_dir)
            saved = Config.from_dict(state["config"])
            if check_resume_config(saved, self.cfg, str(self.ckpt_path), RunDirError):  # --steps changed
                self.log(f"budget {saved.total_env_steps} -> {self.cfg.total_env_steps} env steps")
                write_text(self.run_dir / "config.json", self.cfg.to_json() + "\n")
            return state
        refuse_occupied_dir(self.run_dir, force)
        return None

    def _input_digests(self) -> dict[str, str]:
        """SHA-256 of every file the run reads: the expert file and file paths among ``env_kwargs``."""
        files = {"expert": self.expert_path} if self.expert_path else {}
        files |= {f"env_kwargs.{k}": v for k, v in self.cfg.env_kwargs.items()
                  if isinstance(v, str) and Path(v).is_file()}
        return {name: file_sha256(path) for name, path in files.items()}

    def _check_same_inputs(self, state: dict) -> None:
        """A resume must read the same bytes as the run did (checkpoints from before digests pass)."""
        saved = state.get("input_digests") or {}
        for name, digest in saved.items():
            if self.input_digests.get(name, digest) != digest:
                path = self.expert_path if name == "expert" else self.cfg.env_kwargs[name.split(".", 1)[1]]
                was = state.get("expert_path") if name == "expert" else path
                raise RunDirError(f"{self.ckpt_path}: --resume with {name} {path}: the run was trained on {was} "
                                  f"(sha256 {digest[:12]}), this file's content differs "
                                  f"(sha256 {self.input_digests[name][:12]}); resume with the run's own input, "
                                  "or start a new run")

    def _load_expert(self, expert: str | Path | None) -> ExpertData | None:
        if self.cfg.algo not in IMITATION_ALGOS:
            return None
        if expert is None:
            raise ConfigError(f"algo {self.cfg.algo!r} needs an expert file (--expert)")
        return load_expert_data(expert)

    def _build_envs(self) -> None:
        cfg = self.cfg
        if is_parallel_env(cfg.env_id):  # multi-agent: every live agent of every env acts each step
            options = getattr(getattr(self, "sampler", None), "reset_options", {})  # kept over a rebuild
            self.envs = make_agent_workers(cfg.env_id, cfg.num_envs, cfg.vector_env, cfg.env_kwargs, self.ray_address)
            self.sampler = AgentSampler(self.envs)
            self.sampler.reset_options = dict(options)
        else:
            self.envs = make_vector_env(cfg.env_id, cfg.num_envs, cfg.vector_env, cfg.env_kwargs)
            self.sampler = Sampler(self.envs)
        self.action_space = self.envs.single_action_space

    def _check_expert(self, data: ExpertData | None, source: str | Path | None) -> None:
        """Keep the expert's first ``expert_trajectories`` once its env and shapes match the envs'."""
        self.expert: ExpertData | None = None
        self._expert_return: float | None = None
        if data is None:
            return
        data.check_env(self.cfg.env_id, tuple(self.envs.single_observation_space.shape),
                       tuple(self.action_space.shape or ()), source)
        self.expert = data.first(self.cfg.expert_trajectories)
        self._expert_return = self.expert.mean_return

    def _build_models(self, start_policy: bool) -> None:
        """Policy (from ``init_policy`` when ``start_policy``), V_φ, reward scaler and discriminator."""
        config = self.cfg
        torch.manual_seed(config.seed)
        self.generator = torch.Generator().manual_seed(config.seed)
        try:
            self.policy = make_policy(self.envs.single_observation_space, self.action_space, config.policy_hidden,
                                      config.init_log_std, config.obs_clip, config.policy, config.gru_hidden,
                                      config.log_inputs)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"policy {config.policy!r} for {config.env_id}: {exc}") from exc
        if config.init_policy is not None and start_policy:
            self._start_from(config.init_policy)
        if config.final_std is not None:
            self._gaussian_log_std("final_std", config.final_std)
        self.value = ValueNet(self.policy.obs_dim, config.value_hidden)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=config.value_lr)
        self.reward_scaler = RewardScaler(self.sampler.num_columns, config.gamma) if config.normalize_reward else None
        self.disc: Discriminator | None = None
        if self.expert is not None:
            self.expert_x = state_action_inputs(self.expert.observations, self.expert.actions, self.action_space)
            self.disc = Discriminator(config.algo, self.policy.obs_dim, self.expert_x.shape[1],
                                      self.expert_x.numpy(), config.discriminator_hidden, config.disc_lr,
                                      config.disc_optimizer, config.disc_steps, config.disc_minibatch,
                                      config.weight_clip, config.disc_gp_lambda, config.disc_entropy_coef,
                                      config.reward_transform, config.obs_clip, config.log_inputs)
            if config.use_absorbing:  # one absorbing sample per terminated expert episode (its last pair)
                last = np.cumsum(self.expert.episode_lengths)[self.expert.episode_terminated] - 1
                self.expert_x = torch.cat([self.expert_x, self.disc.absorbing_inputs(self.expert_x[last])])

    def _record_versions(self, resumed: bool) -> None:
        """``versions.json``: the software of a new run; a resume under other versions is logged and
        appended (same seed and config give the same figures only under the same versions)."""
        path, now = self.run_dir / "versions.json", software_versions()
        if not resumed:
            record = {"started": now, "resumed": []}
        elif not path.is_file():  # a run started before versions were recorded
            record = {"started": None, "resumed": [{"iteration": self.iteration, "versions": now}]}
        else:
            record = json.loads(path.read_text())
            changes = version_changes(record["resumed"][-1]["versions"] if record["resumed"] else record["started"],
                                      now)
            if not changes:
                return
            self.log(f"resumed under other software versions: {', '.join(changes)}")
            record["resumed"].append({"iteration": self.iteration, "versions": now})
        write_text(path, json.dumps(record, indent=2) + "\n")

    def _prepare_run_dir(self) -> None:
        """Replace what a previous run left in the directory with this run's config and metrics header."""
        for name in ("checkpoint.pt", "metrics.csv", "config.json", "reference.json", "versions.json"):
            (self.run_dir / name).unlink(missing_ok=True)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        write_text(self.run_dir / "config.json", self.cfg.to_json() + "\n")
        write_text(self.metrics_path, ",".join(METRICS_COLUMNS) + "\n")

    def start(self) -> None:
        """Measure the reference returns of a new run (``reference.json``); nothing once they exist."""
        if self.reference is not None:
            return
        cfg = self.cfg
        random_return = parallel_random_return if is_parallel_env(cfg.env_id) else random_policy_return
        random_ret = random_return(cfg.env_id, 10, cfg.seed, cfg.env_kwargs)
        self.reference = {"env_id": cfg.env_id, "random_return": random_ret, "expert_return": self._expert_return,
                          "solved_return": solved_return(cfg.env_id, self._expert_return)}
        write_text(self.run_dir / "reference.json", json.dumps(self.reference, indent=2) + "\n")

    # ------------------------------------------------------------------------------------------------
    def _start_from(self, path: str) -> None:
        """Copy the weights and observation statistics of the policy checkpoint ``path``."""
        start = load_policy(path)
        if start.recurrent != self.policy.recurrent:
            have, want = ("a recurrent (GRU)", "a feed-forward (MLP)") if start.recurrent else \
                ("a feed-forward (MLP)", "a recurrent (GRU)")
            raise ConfigError(f"init_policy {path}: {have} policy checkpoint cannot start a run whose policy is "
                              f"{want} one (config policy={self.cfg.policy!r}); give a checkpoint of the same kind")
        shape = ("kind", "obs_dim", "act_dim", "n_actions", "hidden")
        if [start.spec().get(k) for k in shape] != [self.policy.spec().get(k) for k in shape]:
            raise ConfigError(f"init_policy {path}: policy {start.spec()} cannot start a run whose policy is "
                              f"{self.policy.spec()} (same kind, sizes and hidden layers needed)")
        have, want = start.spec().get("log_inputs", []), list(self.cfg.log_inputs)
        if have != want:  # the statistics and weights copied below were fitted to those inputs
            raise ConfigError(f"init_policy {path}: the policy standardises the log of observation entries {have}, "
                              f"this run's config log_inputs is {want}; give the run the same log_inputs (for "
                              "NGSIM, --log-ranges in both 'ngsim bc' and 'ngsim train', or in neither)")
        self.policy.load_state_dict(start.state_dict())
        floor = self.cfg.init_std_floor
        if floor is not None:
            log_std = self._gaussian_log_std("init_std_floor", floor)
            with torch.no_grad():  # σ ← max(σ, floor), per action dimension
                log_std.copy_(torch.maximum(log_std, torch.tensor(floor).clamp_min(1e-12).log()))

    def _gaussian_log_std(self, name: str, values: tuple[float, ...]) -> torch.nn.Parameter:
        """The policy's log σ, once ``values`` (config field ``name``) has one value per dimension."""
        log_std = getattr(self.policy, "log_std", None)
        if not isinstance(log_std, torch.nn.Parameter) or len(values) != log_std.numel():
            have = f"{log_std.numel()} Gaussian action dimension(s)" if isinstance(log_std, torch.nn.Parameter) \
                else "no state-independent σ (a softmax policy)"
            raise ConfigError(f"{name} {list(values)} has {len(values)} value(s); the policy has {have}")
        return log_std

    def _lower_std(self, steps_per_batch: int) -> None:
        """``final_std``: once ``final_std_from`` of the run is sampled, move each log σ above its final
        value 1/(iterations left, this one included) of the way down to it."""
        cfg = self.cfg
        if cfg.final_std is None or self.env_steps < cfg.final_std_from * cfg.total_env_steps:
            return
        left = max(1, -(-(cfg.total_env_steps - self.env_steps) // steps_per_batch))
        log_std = self.policy.log_std  # its shape was checked against final_std when the policy was built
        final = torch.tensor(cfg.final_std, dtype=log_std.dtype)
        with torch.no_grad():
            target = torch.where(final > 0, final.clamp_min(1e-12).log(), log_std)
            log_std.sub_((log_std - target).clamp_min(0.0) / left)

    def state(self) -> dict[str, Any]:
        return {
            "config": self.cfg.to_dict(), "iteration": self.iteration, "env_steps": self.env_steps,
            "wall_time_s": self.wall_time, "expert_path": self.expert_path, "reference": self.reference,
            "input_digests": self.input_digests,
            "policy_spec": self.policy.spec(), "policy": self.policy.state_dict(),
            "value": self.value.state_dict(), "value_optimizer": self.value_opt.state_dict(),
            "discriminator": None if self.disc is None else self.disc.state_dict(),
            "discriminator_optimizer": None if self.disc is None else self.disc.optimizer.state_dict(),
            "reward_scaler": None if self.reward_scaler is None else
            {"rms": self.reward_scaler.rms.state_dict(), "ret": torch.as_tensor(self.reward_scaler.ret)},
            "episode_window": list(self.window.values),
            "rng_torch": torch.get_rng_state(), "rng_generator": self.generator.get_state(),
        }

    def _restore(self, s: dict[str, Any]) -> None:
        try:
            self.policy.load_state_dict(s["policy"])
            self.value.load_state_dict(s["value"])
            self.value_opt.load_state_dict(s["value_optimizer"])
            if self.disc is not None:
                self.disc.load_state_dict(s["discriminator"])
                self.disc.optimizer.load_state_dict(s["discriminator_optimizer"])
            if self.reward_scaler is not None:
                self.reward_scaler.rms.load_state_dict(s["reward_scaler"]["rms"])
                self.reward_scaler.ret = s["reward_scaler"]["ret"].numpy().copy()
            torch.set_rng_state(s["rng_torch"])
            self.generator.set_state(s["rng_generator"])
        except (KeyError, RuntimeError, TypeError) as exc:
            raise CheckpointError(f"{self.ckpt_path}: checkpoint does not fit this run ({exc})") from exc
        self.iteration, self.env_steps, self.wall_time = s["iteration"], s["env_steps"], s["wall_time_s"]
        self.reference = s["reference"]
        self.window = EpisodeWindow(self.window.values.maxlen, s["episode_window"])
        truncate_rows(self.metrics_path, METRICS_COLUMNS, "iteration", self.iteration)
        self.log(f"resumed {self.run_dir} at iteration {self.iteration} ({self.env_steps} env steps)")

    # ------------------------------------------------------------------------------------------------
    def iterate(self) -> dict[str, float]:
        """One iteration (see the module doc); its metrics row."""
        return self._iterate()[1]

    def _collect(self) -> Rollout:
        """One batch. An env worker process that dies (a simulator's segfault) costs the batch
        only: the env processes are started again, reset with a seed of their own, and the
        batch is sampled again once; a second death ends the run (it can go on with --resume)."""
        cfg = self.cfg
        try:
            return self.sampler.collect(self.policy, cfg.rollout_length)
        except ENV_WORKER_DIED as exc:
            self.log(f"iteration {self.iteration + 1}: an env worker process died ({exc.__class__.__name__}); "
                     "env processes restarted, the batch is sampled again")
            self.sampler.close(terminate=True)
            self._build_envs()
            self.sampler.reset(int(np.random.SeedSequence([cfg.seed, self.iteration, 1]).generate_state(1)[0]))
        try:
            return self.sampler.collect(self.policy, cfg.rollout_length)
        except ENV_WORKER_DIED as exc:
            raise RunFailedError(f"{self.run_dir}: env worker processes died twice in iteration "
                                 f"{self.iteration + 1} ({exc.__class__.__name__}); the run continues from its "
                                 f"checkpoint (iteration {self._last_ckpt_iteration()}) with --resume") from exc

    def _iterate(self) -> tuple[Rollout, dict[str, float]]:
        cfg = self.cfg
        self.start()
        # the start, right after a checkpoint, or a resume from the final one with a larger budget
        if self.iteration % cfg.checkpoint_every == 0 or self.sampler.obs is None:
            self.sampler.reset(int(np.random.SeedSequence([cfg.seed, self.iteration]).generate_state(1)[0]))
        t0 = time.perf_counter()
        ro = self._collect()
        t_sampled = time.perf_counter()
        T, N = ro.env_rewards.shape
        obs = torch.from_numpy(ro.obs.reshape(T * N, -1))
        actions = torch.from_numpy(ro.actions.reshape(T * N, *ro.actions.shape[2:]))
        if cfg.update_obs_stats:
            self.policy.obs_rms.update(obs)

        disc_stats = None
        terminated, truncated = ro.terminated, ro.truncated
        v_absorbing, r_absorbing = None, np.full(0, np.nan)
        if self.disc is not None:
            x_policy = state_action_inputs(ro.obs.reshape(T * N, -1), actions.numpy(), self.action_space)
            ended = terminated if cfg.use_absorbing else np.zeros_like(terminated)
            x_absorbing = self.disc.absorbing_inputs(x_policy[ended.reshape(-1)], torch.from_numpy(ro.next_obs[ended]))
            disc_stats = self.disc.update(self.expert_x, torch.cat([x_policy, x_absorbing]), self.generator)
            rewards, r_absorbing = self.disc.reward(x_policy, x_absorbing)
            rewards = rewards.reshape(T, N)
            if cfg.use_absorbing:
                # A terminated step leads to its absorbing state, worth r_abs at every later step.
                v_absorbing = r_absorbing / (1.0 - cfg.gamma) if cfg.gamma < 1 else r_absorbing
                truncated, terminated = truncated | terminated, np.zeros_like(terminated)
        elif self.reward_scaler is not None:
            rewards = self.reward_scaler.scale(ro.env_rewards, ro.terminated | ro.truncated)
        else:
            rewards = ro.env_rewards
        if cfg.reward_penalties:
            rewards = augmented_rewards(rewards, ro, cfg.reward_penalties)
        if not np.isfinite(rewards).all():
            raise TrainingDiverged("rewards contain NaN or inf")

        with torch.no_grad():
            values = self.value(self.policy.normalize(obs)).numpy().reshape(T, N)
            next_values = self.value(self.policy.normalize(torch.from_numpy(ro.next_obs.reshape(T * N, -1))))
            next_values = next_values.numpy().reshape(T, N)
        if v_absorbing is not None:
            next_values[ro.terminated] = v_absorbing
        adv, returns = compute_gae(rewards, values, next_values, terminated, truncated,
                                   cfg.gamma, cfg.gae_lambda)
        adv = adv.reshape(-1)
        if not np.isfinite(adv).all():
            raise TrainingDiverged("advantages contain NaN or inf (from the values or rewards)")
        if cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        adv_t = torch.as_tensor(adv, dtype=torch.float32)

        segments = ro.segments()  # a recurrent policy's sequences (None for an MLP)
        if self.iteration < cfg.policy_warmup_iterations:  # the policy is held; critic and V_φ learn
            with torch.no_grad():
                entropy = self.policy.distribution(obs, segments).entropy().mean().item()
            stats = TRPOStats(0.0, entropy, 0.0, 0.0, 0, False)
        else:
            stats = trpo_step(self.policy, obs, actions, adv_t, cfg.max_kl, cfg.cg_iters, cfg.cg_damping,
                              cfg.entropy_coef, cfg.line_search_steps, cfg.line_search_backtrack, segments)
            self._lower_std(ro.num_steps)
            check_parameters(self.policy, "policy")
        value_loss = fit_value(self.value, self.value_opt, self.policy.normalize(obs).detach(),
                               torch.as_tensor(returns.reshape(-1), dtype=torch.float32),
                               cfg.value_epochs, cfg.value_minibatch, self.generator)
        if not math.isfinite(value_loss):
            raise TrainingDiverged(f"value loss is {value_loss}")
        check_parameters(self.value, "value function")

        self.iteration += 1
        self.env_steps += ro.num_steps
        t_end = time.perf_counter()
        self.wall_time += t_end - t0
        self.window.extend(ro.episode_returns)
        true_ret = self.window.mean()
        ref = self.reference
        row = {
            "iteration": self.iteration, "env_steps": self.env_steps, "wall_time_s": round(self.wall_time, 3),
            "true_return": true_ret,
            "scaled_return": scaled_return(true_ret, ref["random_return"], ref["solved_return"]),
            "disc_loss": disc_stats.loss if disc_stats else float("nan"),
            "wasserstein": disc_stats.wasserstein if disc_stats else float("nan"),
            "kl": stats.kl, "entropy": stats.entropy, "value_loss": value_loss,
            "disc_expert_acc": disc_stats.expert_accuracy if disc_stats else float("nan"),
            "disc_policy_acc": disc_stats.policy_accuracy if disc_stats else float("nan"),
            "surrogate_gain": stats.surrogate_gain, "line_search_steps": stats.line_search_steps,
            "episodes": len(ro.episode_returns),
            "reward_absorbing": float(r_absorbing.mean()) if r_absorbing.size else float("nan"),
            # sampling = envs + policy inference + transfers; learning = discriminator, GAE, TRPO, V_φ
            "sampling_s": round(t_sampled - t0, 4), "learning_s": round(t_end - t_sampled, 4),
        }
        self.last_row = row
        return ro, row

    def train(self, callbacks: Iterable[Callback] = ()) -> dict[str, float] | None:
        """Run to ``total_env_steps`` calling ``callbacks`` (:mod:`ngsim_gail.core.callbacks`); the last
        metrics row (None if the run had already reached its budget). The envs are closed at the end.
        On NaN/inf: :class:`TrainingDiverged` naming the iteration; the last good checkpoint is kept."""
        cfg = self.cfg
        cbs = CallbackList(callbacks)
        row = None
        try:
            self.start()
            cbs.on_training_start(self)
            try:
                while self.env_steps < cfg.total_env_steps:
                    try:
                        ro, row = self._iterate()
                    except TrainingDiverged as exc:
                        raise TrainingDiverged(
                            f"iteration {self.iteration + 1} of {self.run_dir}: {exc}; stopped. The last good "
                            f"checkpoint (iteration {self._last_ckpt_iteration()}) is kept at {self.ckpt_path}"
                        ) from exc
                    self._append_metrics(row)
                    note = cbs.on_iteration(self, ro, row)
                    self.log(_format_row(row) if note is None else f"{_format_row(row)}  | {note}")
                    if self.iteration % cfg.checkpoint_every == 0 or self.env_steps >= cfg.total_env_steps:
                        save_checkpoint(self.ckpt_path, self.state())
                        cbs.on_checkpoint(self, self.ckpt_path)
            finally:
                cbs.on_training_end(self)
        finally:
            self.sampler.close()
        return row

    def _last_ckpt_iteration(self) -> int | str:
        try:
            return load_checkpoint(self.ckpt_path)["iteration"]
        except CheckpointError:
            return "none"

    def _append_metrics(self, row: dict[str, float]) -> None:
        with open(self.metrics_path, "a", newline="") as fh:
            csv.DictWriter(fh, METRICS_COLUMNS).writerow(row)


def _format_row(row: dict[str, float]) -> str:
    return (f"iter {row['iteration']:4d}  steps {row['env_steps']:8d}  t {row['wall_time_s']:7.1f}s  "
            f"return {row['true_return']:8.1f}  scaled {row['scaled_return']:6.3f}  "
            f"disc {row['disc_loss']:8.4f}  W {row['wasserstein']:8.4f}  kl {row['kl']:.4f}  "
            f"ent {row['entropy']:6.3f}  vloss {row['value_loss']:9.3f}")


def _checkpoint_to_resume(run_dir: Path) -> dict:
    path = run_dir / "checkpoint.pt"
    if not path.is_file():
        raise RunDirError(f"{run_dir}: nothing to resume (no checkpoint.pt)")
    return load_checkpoint(path)

