"""Off-policy experts: Stable-Baselines3's SAC (``ngsim-gail expert train --algo sac``).

Experts are a tool here, not the research object: SAC (Haarnoja et al. 2018) from the optional extra
``pip install -e ".[experts]"`` reaches returns that TRPO does not within a few hundred thousand steps.
This module imports ``stable_baselines3`` only when a SAC run starts, so the core works without it.

A run directory holds

* ``config.json``: the :class:`SACConfig` (seed included), ``reference.json`` (random / solved returns
  for the scaled return, as the trainer's);
* ``checkpoint.pt``: the actor in the core's own policy format (:class:`TanhGaussianMLPPolicy`, read by
  :func:`ngsim_gail.core.policies.load_policy` with ``weights_only=True``), so ``ngsim-gail expert
  sample`` and the evaluations work on it unchanged; replaced atomically at every checkpoint and
  evaluation;
* ``best.pt``: the same, of the actor at the evaluation with the highest mean-action return so far
  (Stable-Baselines3's ``EvalCallback`` keeps its best model alike); SAC's evaluations swing by a few
  hundred between neighbouring checkpoints, and an expert is best taken there (with an independent
  estimate of its return from ``expert sample``, as the selection flatters its own evaluation);
* ``sb3/``: the SAC state to resume from, in files that load without executing code:
  ``model_N.pt`` (``torch.save`` of plain state dicts, read with ``weights_only=True``: the policy with
  actor, critics and critic target, the three Adam optimisers, the entropy coefficient, the step,
  update and episode counters, the last training episodes' returns, and the torch / numpy / Python /
  action-space RNG states) and ``replay_buffer_N.npz`` (the buffer's arrays, read with
  ``allow_pickle=False``; see :func:`replay_buffer_arrays`); ``state.json`` naming the pair is written
  last, so a kill at any moment leaves the previous complete pair in force. A resume builds a new SAC
  from ``config.json`` exactly as a new run does and restores these into it (never ``SAC.load`` or
  ``load_replay_buffer``, which unpickle);
* ``metrics.csv``: one row per evaluation (mean action, ``eval_episodes`` fresh episodes).

Hyper-parameters: RL Baselines3 Zoo's tuned SAC settings for the MuJoCo tasks (``hyperparams/sac.yml``:
learning_starts 10,000; otherwise SB3's defaults: lr 3e-4, batch 256, buffer 1e6, τ 0.005, γ 0.99,
train_freq 1, gradient_steps 1, automatic entropy coefficient, net [256, 256]).

A resumed run continues from the last checkpoint with its networks, optimisers, replay buffer and RNG
states; the episode that was running is restarted (the env reset with seed ``seed + env_steps``), and
the transition of the checkpoint step itself, which SB3 stores after the callback that saves, is not in
the saved buffer, so it is not bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ngsim_gail.base.outputs import atomic_path, refuse_occupied_dir, write_text
from ngsim_gail.core.checkpoint import save_checkpoint
from ngsim_gail.core.config import ConfigError, check_resume_config
from ngsim_gail.core.metrics_file import truncate_rows
from ngsim_gail.core.policies import TanhGaussianMLPPolicy, flat_size
from ngsim_gail.core.rollout import make_env_fn, random_policy_return, resolve_env_id, run_episode

INSTALL_HINT = 'pip install -e ".[experts]"'
METRICS_COLUMNS = ("iteration", "env_steps", "wall_time_s", "true_return", "eval_return", "eval_return_std",
                   "scaled_return", "episodes", "steps_per_s", "ent_coef")
"""``true_return``: mean of the last 10 training episodes (exploring policy); ``eval_return``: the mean
action's return over ``eval_episodes`` fresh episodes; ``scaled_return``: that of ``eval_return``."""
EVAL_SEED = 10_000
"""Evaluation episodes use seeds EVAL_SEED + k (as benchmarks/bench_core_returns.py), the same every time."""
RESUME_FORMAT = "ngsim-gail-sac-resume"
RESUME_VERSION = 1
"""Tag and version of the resume state (``state.json``, ``model_N.pt``, ``replay_buffer_N.npz``)."""


class SACUnavailable(ConfigError):
    """``--algo sac`` without the optional extra (Stable-Baselines3) installed."""


@dataclass
class SACConfig:
    """One SAC expert run; saved as ``config.json``. Override a field with ``--set KEY=VALUE``."""

    env_id: str = "HalfCheetah-v5"
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    seed: int = 0
    total_env_steps: int = 1_000_000
    algo: str = "sac"
    learning_rate: float = 3e-4
    buffer_size: int = 1_000_000
    learning_starts: int = 10_000
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str | float = "auto"
    net_arch: tuple[int, ...] = (256, 256)
    checkpoint_every: int = 25_000
    """Env steps between SB3 checkpoints (model + replay buffer) and core-format checkpoints."""
    eval_every: int = 25_000
    """Env steps between evaluations (a metrics.csv row); one more at the end."""
    eval_episodes: int = 10
    log_every: int = 5_000
    """Env steps between progress lines (steps, training return, steps/s)."""
    torch_threads: int = 1

    def __post_init__(self) -> None:
        self.net_arch = tuple(int(n) for n in self.net_arch)
        positive = ("total_env_steps", "buffer_size", "batch_size", "train_freq", "checkpoint_every",
                    "eval_every", "eval_episodes", "log_every", "torch_threads")
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if self.algo != "sac":
            raise ConfigError(f"SACConfig.algo is 'sac', got {self.algo!r}")
        if not 0 <= self.gamma <= 1 or not 0 < self.tau <= 1:
            raise ConfigError(f"gamma must lie in [0, 1] and tau in (0, 1], got {self.gamma}, {self.tau}")
        if self.learning_rate <= 0 or self.learning_starts < 0 or self.gradient_steps == 0:
            raise ConfigError("learning_rate > 0, learning_starts >= 0 and gradient_steps != 0 needed")
        if not self.net_arch or min(self.net_arch) <= 0:
            raise ConfigError(f"net_arch needs positive layer sizes, got {self.net_arch}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SACConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ConfigError(f"unknown SAC config field(s): {', '.join(unknown)} "
                              f"(fields: {', '.join(sorted(names))})")
        try:
            return cls(**values)
        except TypeError as exc:
            raise ConfigError(f"bad SAC config value: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["net_arch"] = list(self.net_arch)
        return d


def require_sb3():
    """The ``stable_baselines3`` module, or :class:`SACUnavailable` with the install command."""
    try:
        import stable_baselines3
    except ImportError as exc:
        raise SACUnavailable(f"--algo sac needs Stable-Baselines3, which is not installed: run "
                             f"{INSTALL_HINT} (the 'experts' extra)") from exc
    return stable_baselines3


def core_policy_from_sac(model) -> TanhGaussianMLPPolicy:
    """The SAC actor of an SB3 ``model`` as a core policy, its weights copied exactly.

    Its mean action equals ``model.predict(obs, deterministic=True)`` (tanh(μ) rescaled from [-1, 1]
    to the action bounds); it observes raw observations (SB3 trains without normalisation here).
    """
    from stable_baselines3.common.torch_layers import FlattenExtractor

    actor = model.actor
    if actor.use_sde or not isinstance(actor.features_extractor, FlattenExtractor) \
            or actor.activation_fn is not torch.nn.ReLU:
        raise ValueError("only SAC actors with a flatten extractor, ReLU layers and no gSDE convert")
    obs_space, act_space = model.observation_space, model.action_space
    policy = TanhGaussianMLPPolicy(flat_size(obs_space), flat_size(act_space), tuple(actor.net_arch),
                                   action_low=act_space.low.reshape(-1), action_high=act_space.high.reshape(-1))
    for name in ("latent_pi", "mu", "log_std"):
        getattr(policy, name).load_state_dict(getattr(actor, name).state_dict())
    return policy.eval()


def evaluate_policy_return(policy, env_id: str, env_kwargs: dict, episodes: int,
                           seed: int = EVAL_SEED) -> tuple[float, float]:
    """Mean and std of the return of ``policy``'s mean action over ``episodes`` seeded episodes."""
    env = make_env_fn(env_id, env_kwargs)()
    try:
        act = lambda obs: policy.act(np.asarray(obs, np.float32).reshape(-1), deterministic=True)
        returns = [run_episode(env, act, seed + k).total_return for k in range(episodes)]
    finally:
        env.close()
    return float(np.mean(returns)), float(np.std(returns))


_NUMPY_GLOBAL_RNG = np.random.mtrand._rand
"""numpy's legacy global ``RandomState`` (``np.random.get_state`` is its method): SB3 samples the replay
buffer with ``np.random.randint``, so its state is part of the resume state."""


def new_sac_model(config: SACConfig, env):
    """The SB3 SAC of a run (a new run's, and the one a resume restores its state into)."""
    from stable_baselines3 import SAC

    return SAC("MlpPolicy", env, learning_rate=config.learning_rate, buffer_size=config.buffer_size,
               learning_starts=config.learning_starts, batch_size=config.batch_size, tau=config.tau,
               gamma=config.gamma, train_freq=config.train_freq, gradient_steps=config.gradient_steps,
               ent_coef=config.ent_coef, policy_kwargs={"net_arch": list(config.net_arch)},
               seed=config.seed, device="cpu", verbose=0)


def sac_state(model) -> dict[str, Any]:
    """Everything of ``model`` but its replay buffer, as tensors and plain values (``torch.save``-able,
    read back with ``weights_only=True``): SB3's ``get_parameters()`` (the policy, i.e. actor, critic and
    critic target, and the actor, critic and entropy optimisers), the entropy coefficient, counters,
    the last training episodes (``ep_info_buffer``) and the global torch / numpy / Python RNG states and
    the action space's (which draws the actions before ``learning_starts``)."""
    np_rng = _NUMPY_GLOBAL_RNG.get_state(legacy=True)
    state: dict[str, Any] = {
        "format": RESUME_FORMAT, "version": RESUME_VERSION, "params": model.get_parameters(),
        "num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "ep_info": [[float(i["r"]), int(i["l"]), float(i["t"])] for i in (model.ep_info_buffer or [])],
        "rng": {"torch": torch.get_rng_state(),
                "numpy": {"keys": torch.from_numpy(np_rng[1].astype(np.int64)), "pos": int(np_rng[2]),
                          "has_gauss": int(np_rng[3]), "cached_gaussian": float(np_rng[4])},
                "python": random.getstate(),
                "action_space": model.action_space.np_random.bit_generator.state}}
    if model.ent_coef_optimizer is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    else:
        state["ent_coef_tensor"] = model.ent_coef_tensor.detach().clone()
    return state


def restore_sac_state(model, state: dict[str, Any]) -> None:
    """Load :func:`sac_state`'s ``state`` into a new ``model`` of the same config (in place)."""
    if state.get("format") != RESUME_FORMAT or state.get("version") != RESUME_VERSION:
        raise ValueError(f"not a {RESUME_FORMAT} version {RESUME_VERSION} state")
    model.set_parameters(state["params"], exact_match=True, device=model.device)
    with torch.no_grad():  # in place: the entropy optimiser holds this very tensor
        if model.ent_coef_optimizer is not None:
            model.log_ent_coef.copy_(state["log_ent_coef"])
        else:
            model.ent_coef_tensor.copy_(state["ent_coef_tensor"])
    model.num_timesteps = int(state["num_timesteps"])
    model._n_updates = int(state["n_updates"])
    model._episode_num = int(state["episode_num"])
    window = model._stats_window_size
    model.ep_info_buffer = deque(({"r": r, "l": n, "t": t} for r, n, t in state["ep_info"]), maxlen=window)
    model.ep_success_buffer = deque(maxlen=window)
    rng = state["rng"]
    torch.set_rng_state(rng["torch"])
    npr = rng["numpy"]
    _NUMPY_GLOBAL_RNG.set_state(("MT19937", npr["keys"].numpy().astype(np.uint32), npr["pos"],
                                 npr["has_gauss"], npr["cached_gaussian"]))
    version, internal, gauss = rng["python"]
    random.setstate((version, tuple(internal), gauss))
    model.action_space.np_random.bit_generator.state = rng["action_space"]


REPLAY_FIELDS = ("observations", "actions", "rewards", "dones", "timeouts")


def _bits(a: np.ndarray) -> np.ndarray:
    """``a`` viewed as unsigned integers of its width when it is a float (exact comparison: -0.0, NaN)."""
    return a.view(np.dtype(f"u{a.itemsize}")) if a.dtype.kind == "f" else a


def replay_buffer_arrays(buffer) -> dict[str, np.ndarray]:
    """The filled part of SB3's ``ReplayBuffer`` as plain arrays for ``np.savez`` (no object arrays).

    Arrays keep SB3's dtypes (observations in the observation space's, e.g. float32 for Pendulum-v1,
    float64 for the MuJoCo envs; actions float32), so the restored buffer is bit-identical and SB3
    samples the same batches. ``next_observations`` is stored only for the rows where it is not the
    next row's observation (episode ends and the write position), as ``next_observations_rows`` with the
    mask ``next_differs``: about half the size of the full arrays.
    """
    if buffer.optimize_memory_usage or type(buffer).__name__ != "ReplayBuffer":
        raise ValueError("only SB3's plain ReplayBuffer (no optimize_memory_usage) is saved")
    n = buffer.buffer_size if buffer.full else buffer.pos
    obs, nxt = buffer.observations[:n], buffer.next_observations[:n]
    differs = np.ones(n, dtype=bool)
    if n > 1:
        differs[:-1] = (_bits(nxt[:-1]) != _bits(obs[1:])).reshape(n - 1, -1).any(axis=1)
        differs[-1] = bool((_bits(nxt[-1]) != _bits(obs[0])).any())
    arrays = {name: getattr(buffer, name)[:n] for name in REPLAY_FIELDS}
    arrays.update(next_observations_rows=nxt[differs], next_differs=differs, pos=np.int64(buffer.pos),
                  full=np.bool_(buffer.full), buffer_size=np.int64(buffer.buffer_size),
                  format=np.array(RESUME_FORMAT), version=np.int64(RESUME_VERSION))
    return arrays


def restore_replay_buffer(buffer, arrays: dict[str, np.ndarray]) -> None:
    """Fill a new ``ReplayBuffer`` (same config) from :func:`replay_buffer_arrays`' ``arrays``."""
    if str(arrays["format"]) != RESUME_FORMAT or int(arrays["version"]) != RESUME_VERSION:
        raise ValueError(f"not a {RESUME_FORMAT} version {RESUME_VERSION} replay buffer")
    if int(arrays["buffer_size"]) != buffer.buffer_size:
        raise ValueError(f"buffer_size {int(arrays['buffer_size'])} saved, {buffer.buffer_size} configured")
    n = len(arrays["observations"])
    for name in REPLAY_FIELDS:
        target, saved = getattr(buffer, name), arrays[name]
        if saved.dtype != target.dtype or saved.shape[1:] != target.shape[1:] or len(saved) != n:
            raise ValueError(f"{name}: saved {saved.dtype} {saved.shape}, the buffer holds "
                             f"{target.dtype} {target.shape}")
        target[:n] = saved
    differs = arrays["next_differs"]
    rows = arrays["next_observations_rows"]
    if differs.shape != (n,) or rows.dtype != buffer.next_observations.dtype or len(rows) != int(differs.sum()):
        raise ValueError("next_observations_rows / next_differs do not match the observations")
    nxt = buffer.next_observations
    if n:
        nxt[:n - 1] = arrays["observations"][1:]
        nxt[n - 1] = arrays["observations"][0]
        nxt[:n][differs] = rows
    buffer.pos, buffer.full = int(arrays["pos"]), bool(arrays["full"])
    if not 0 <= buffer.pos < buffer.buffer_size or n != (buffer.buffer_size if buffer.full else buffer.pos):
        raise ValueError(f"pos {buffer.pos}, full {buffer.full} do not match {n} saved transitions")


class SACRun:
    """A SAC expert run in ``run_dir``: fresh, ``force`` (start over) or ``resume``."""

    def __init__(self, config: SACConfig, run_dir: str | Path, resume: bool = False, force: bool = False,
                 log: Callable[[str], None] = print):
        self.cfg, self.run_dir, self.log = config, Path(run_dir), log
        self.sb3_dir = self.run_dir / "sb3"
        self.ckpt_path = self.run_dir / "checkpoint.pt"
        self.metrics_path = self.run_dir / "metrics.csv"
        sb3 = require_sb3()
        resolve_env_id(config.env_id)
        torch.set_num_threads(config.torch_threads)
        state = self._check_run_dir(resume, force)  # every check before anything is written

        self.env = make_env_fn(config.env_id, config.env_kwargs)()
        self.sb3_version = sb3.__version__
        self.last_row: dict[str, float] | None = None
        self._last_eval_step = self._last_ckpt_step = -1
        if state is None:
            self.reference = {"env_id": config.env_id,
                              "random_return": random_policy_return(config.env_id, 10, config.seed,
                                                                    config.env_kwargs),
                              "expert_return": None, "solved_return": _solved(config.env_id)}
            self.model = new_sac_model(config, self.env)
            self.wall_time, self.evaluations = 0.0, 0
            for name in ("checkpoint.pt", "metrics.csv", "config.json", "reference.json"):
                (self.run_dir / name).unlink(missing_ok=True)
            if self.sb3_dir.is_dir():
                for p in self.sb3_dir.iterdir():
                    p.unlink()
            self.run_dir.mkdir(parents=True, exist_ok=True)
            write_text(self.run_dir / "config.json", json.dumps(config.to_dict(), indent=2) + "\n")
            write_text(self.run_dir / "reference.json", json.dumps(self.reference, indent=2) + "\n")
            write_text(self.metrics_path, ",".join(METRICS_COLUMNS) + "\n")
        else:
            self.reference = json.loads((self.run_dir / "reference.json").read_text())
            self.model = new_sac_model(config, self.env)
            try:
                self._restore(state)
            except Exception as exc:  # a damaged file: say which, keep the run
                self.env.close()
                raise ConfigError(f"{self.sb3_dir}: cannot resume from {state['model']} / "
                                  f"{state['replay_buffer']} ({type(exc).__name__}: {exc})") from exc
            self.wall_time, self.evaluations = float(state["wall_time_s"]), int(state["evaluations"])
            last = truncate_rows(self.metrics_path, METRICS_COLUMNS, "env_steps", int(state["env_steps"]))
            self._last_eval_step, self._last_ckpt_step = -1 if last is None else last, int(state["env_steps"])
            self.log(f"resumed {self.run_dir} at {self.model.num_timesteps} env steps "
                     f"(replay buffer {self.model.replay_buffer.size()} transitions)")

    # ------------------------------------------------------------------------------------------------
    def _check_run_dir(self, resume: bool, force: bool) -> dict | None:
        state_path = self.sb3_dir / "state.json"
        if resume:
            if not state_path.is_file():
                raise ConfigError(f"{self.run_dir}: nothing to resume (no sb3/state.json)")
            saved = SACConfig.from_dict(json.loads((self.run_dir / "config.json").read_text()))
            if check_resume_config(saved, self.cfg, str(self.run_dir), ConfigError):  # --steps changed
                self.log(f"budget {saved.total_env_steps} -> {self.cfg.total_env_steps} env steps")
                write_text(self.run_dir / "config.json", json.dumps(self.cfg.to_dict(), indent=2) + "\n")
            state = json.loads(state_path.read_text())
            if state.get("format") != RESUME_FORMAT:
                raise ConfigError(f"{self.run_dir}: the resume state ({state.get('model')}, "
                                  f"{state.get('replay_buffer')}) is in the old SB3 zip / pickle format, "
                                  f"which is not loaded because loading it executes code; start over "
                                  f"with --force")
            if state.get("version") != RESUME_VERSION:
                raise ConfigError(f"{self.run_dir}: resume state version {state.get('version')}, this "
                                  f"code reads {RESUME_VERSION}")
            return state
        refuse_occupied_dir(self.run_dir, force)
        return None

    @property
    def env_steps(self) -> int:
        return int(self.model.num_timesteps)

    def policy(self) -> TanhGaussianMLPPolicy:
        return core_policy_from_sac(self.model)

    def save_policy(self, path: Path | None = None, **extra) -> Path:
        """The actor in the core's checkpoint format (what ``expert sample`` and ``load_policy`` read),
        at ``path`` (default ``checkpoint.pt``) with ``extra`` entries."""
        policy = self.policy()
        return save_checkpoint(path or self.ckpt_path, {
            "config": self.cfg.to_dict(), "env_steps": self.env_steps, "wall_time_s": self.wall_time,
            "reference": self.reference, "policy_spec": policy.spec(), "policy": policy.state_dict(),
            "trainer": f"stable-baselines3 {self.sb3_version} SAC", **extra})

    def _best_eval_return(self) -> float:
        """The highest mean-action return in ``metrics.csv`` so far (-inf before the first)."""
        if not self.metrics_path.is_file():
            return -math.inf
        with open(self.metrics_path, newline="") as fh:
            values = [float(r["eval_return"]) for r in csv.DictReader(fh) if r.get("eval_return")]
        return max(values, default=-math.inf)

    def save_sb3(self) -> None:
        """The resume state under step-named files (``model_N.pt``: :func:`sac_state`;
        ``replay_buffer_N.npz``: :func:`replay_buffer_arrays`), then ``state.json`` names them (atomic)."""
        n = self.env_steps
        model_name, buffer_name = f"model_{n}.pt", f"replay_buffer_{n}.npz"
        self.sb3_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.sb3_dir / model_name) as tmp:
            torch.save(sac_state(self.model), tmp)
        with atomic_path(self.sb3_dir / buffer_name) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **replay_buffer_arrays(self.model.replay_buffer))
        write_text(self.sb3_dir / "state.json", json.dumps(
            {"format": RESUME_FORMAT, "version": RESUME_VERSION, "env_steps": n,
             "wall_time_s": round(self.wall_time, 3), "evaluations": self.evaluations,
             "model": model_name, "replay_buffer": buffer_name}, indent=2) + "\n")
        for p in self.sb3_dir.iterdir():  # older pairs (and temporaries of a killed save)
            if p.name not in (model_name, buffer_name, "state.json"):
                p.unlink(missing_ok=True)

    def _restore(self, state: dict) -> None:
        """The saved state into the new ``self.model``; the env restarts with seed ``seed + env_steps``."""
        saved = torch.load(self.sb3_dir / state["model"], map_location="cpu", weights_only=True)
        restore_sac_state(self.model, saved)
        with np.load(self.sb3_dir / state["replay_buffer"], allow_pickle=False) as z:
            restore_replay_buffer(self.model.replay_buffer, {k: z[k] for k in z.files})
        if self.env_steps != int(state["env_steps"]):
            raise ValueError(f"{state['model']} holds {self.env_steps} env steps, state.json "
                             f"{state['env_steps']}")
        self.model.env.seed(self.cfg.seed + self.env_steps)  # used by the first reset of learn()

    def evaluate(self, train_return: float, episodes: int, steps_per_s: float) -> dict[str, float]:
        mean, std = evaluate_policy_return(self.policy(), self.cfg.env_id, self.cfg.env_kwargs,
                                           self.cfg.eval_episodes)
        self.evaluations += 1
        if mean > self._best_eval_return():
            self.save_policy(self.run_dir / "best.pt", eval_return=mean, eval_return_std=std)
        ref = self.reference
        span = ref["solved_return"] - ref["random_return"]
        scaled = (mean - ref["random_return"]) / span if span and math.isfinite(span) else float("nan")
        row = {"iteration": self.evaluations, "env_steps": self.env_steps, "wall_time_s": round(self.wall_time, 3),
               "true_return": train_return, "eval_return": mean, "eval_return_std": std,
               "scaled_return": scaled,
               "episodes": episodes, "steps_per_s": round(steps_per_s, 2), "ent_coef": self._ent_coef()}
        with open(self.metrics_path, "a", newline="") as fh:
            csv.DictWriter(fh, METRICS_COLUMNS).writerow(row)
        self.log(f"eval  steps {row['env_steps']:8d}  mean-action return {mean:9.1f} ± {std:7.1f} "
                 f"({self.cfg.eval_episodes} episodes)  scaled {row['scaled_return']:6.3f}")
        return row

    def _ent_coef(self) -> float:
        log_ent = getattr(self.model, "log_ent_coef", None)
        return float(log_ent.detach().exp().item()) if log_ent is not None else float(self.model.ent_coef_tensor)

    def train(self) -> dict[str, float] | None:
        """Run to ``total_env_steps``; checkpoints, evaluations and progress lines on the way."""
        remaining = self.cfg.total_env_steps - self.env_steps
        if remaining > 0:
            self.model.learn(total_timesteps=remaining, reset_num_timesteps=False,
                             callback=_progress_callback(self), progress_bar=False)
        try:
            if self._last_eval_step != self.env_steps:
                self.last_row = self.evaluate(self._train_return(), self._episodes(), float("nan"))
            if self._last_ckpt_step != self.env_steps:
                self.save_policy()
                self.save_sb3()
        finally:
            self.env.close()
        return self.last_row

    def _train_return(self) -> float:
        infos = list(self.model.ep_info_buffer or [])[-10:]
        return float(np.mean([i["r"] for i in infos])) if infos else float("nan")

    def _episodes(self) -> int:
        return int(getattr(self.model, "_episode_num", 0))


def _progress_callback(run: SACRun):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """Every env step: progress lines, evaluations and checkpoints at their intervals."""

        def __init__(self, run: SACRun):
            super().__init__()
            self.run = run

        def _on_training_start(self) -> None:
            self.t_last, self.n_last = time.perf_counter(), self.run.env_steps
            self.t_rate, self.n_rate, self.rate = self.t_last, self.n_last, float("nan")

        def _tick(self) -> None:
            now = time.perf_counter()
            self.run.wall_time += now - self.t_last
            self.t_last = now

        def _on_step(self) -> bool:
            run, cfg, n = self.run, self.run.cfg, self.run.env_steps
            if n % cfg.log_every == 0:
                self._tick()
                now = time.perf_counter()
                self.rate = (n - self.n_rate) / max(now - self.t_rate, 1e-9)
                self.t_rate, self.n_rate = now, n
                run.log(f"steps {n:8d}/{cfg.total_env_steps}  t {run.wall_time:8.1f}s  return(last 10) "
                        f"{run._train_return():9.1f}  episodes {run._episodes():5d}  steps/s {self.rate:6.1f}")
            if n % cfg.eval_every == 0:
                self._tick()
                run.last_row = run.evaluate(run._train_return(), run._episodes(), self.rate)
                run._last_eval_step = n
                run.save_policy()
            if n % cfg.checkpoint_every == 0:
                self._tick()
                run.save_policy()
                run.save_sb3()
                run._last_ckpt_step = n
                run.log(f"checkpoint at {n} env steps: {run.sb3_dir}")
            return True

        def _on_training_end(self) -> None:
            self._tick()

    return Progress(run)


def _solved(env_id: str) -> float:
    from ngsim_gail.core.trainer import solved_return

    return solved_return(env_id, None)


def build_sac_config(env_id: str, seed: int, steps: int | None, overrides: dict[str, Any] | None = None,
                     run_dir: str | Path | None = None, resume: bool = False) -> SACConfig:
    """The config of a run from the command's values. On ``resume`` the fields the command does not set
    are the run's own (``config.json``), so the original command plus ``--resume`` and a bare
    ``--resume`` both continue it; a value that differs from the run's is refused later."""
    values: dict[str, Any] = {}
    saved = Path(run_dir) / "config.json" if run_dir is not None else None
    if resume and saved is not None and saved.is_file():
        values.update(json.loads(saved.read_text()))
    values.update({"env_id": env_id, "seed": seed})
    if steps is not None:
        values["total_env_steps"] = steps
    values.update(overrides or {})
    return SACConfig.from_dict(values)


def train_sac_expert(env_id: str, seed: int, steps: int | None, out: str | Path, resume: bool = False,
                     force: bool = False, overrides: dict[str, Any] | None = None,
                     log: Callable[[str], None] = print) -> dict[str, float] | None:
    """Train (or continue) a SAC expert in ``out``; returns the final evaluation row.

    Bad input (missing extra, unknown env, occupied directory, a resume with another config) raises
    :class:`ConfigError` or :class:`ngsim_gail.core.rollout.EnvIdError` before anything is written.
    """
    require_sb3()
    cfg = build_sac_config(env_id, seed, steps, overrides, out, resume)
    run = SACRun(cfg, out, resume=resume, force=force, log=log)
    log(f"run {out}: SAC (stable-baselines3 {run.sb3_version}) on {cfg.env_id}, seed {cfg.seed}, "
        f"{cfg.total_env_steps} env steps, learning_starts {cfg.learning_starts}, "
        f"{cfg.torch_threads} torch thread(s)")
    row = run.train()
    log(f"done: {run.env_steps} env steps, mean-action return {row['eval_return']:.1f}, scaled "
        f"{row['scaled_return']:.3f}; checkpoint {run.ckpt_path}")
    return row
