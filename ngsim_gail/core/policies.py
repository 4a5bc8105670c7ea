"""Policies, value network and running observation standardisation (thesis §4.1).

* :class:`GaussianMLPPolicy`: two tanh hidden layers of 100, a linear mean and a learned,
  state-independent log standard deviation: π(a|s) = N(μ_θ(s), diag(exp(2·log σ))).
* :class:`GaussianGRUPolicy`: a recurrent Gaussian (Kuefler et al. 2017's GAIL-GRU): a GRU over the
  standardised observations, h_t = GRU(ŝ_t, h_{t−1}) with h = 0 at an episode's start, a linear mean
  μ_θ(h_t) and the same state-independent log σ. Batches reach it as :class:`~ngsim_gail.core.sequences.Segments`.
* :class:`CategoricalMLPPolicy`: the same trunk with a softmax over discrete actions.
* :class:`TanhGaussianMLPPolicy`: SAC's actor (Stable-Baselines3's layout): a ReLU trunk, a linear mean μ
  and a linear, state-dependent log σ (clamped to [-20, 2]); a = centre + half-range · tanh(u),
  u ~ N(μ, σ²), so the mean action is tanh(μ) scaled to the action bounds (``ngsim_gail.core.sac``).
* :class:`ValueNet`: V_φ(s), the same trunk with a linear output.

Every policy answers ``step(obs, state) -> (π(·|…), next state)`` (the state is None for the
feed-forward ones) and ``act(obs, deterministic, keys)``, which keeps a recurrent policy's state per
key (a row index, or an agent's id) until :meth:`Policy.reset_state`: call it at each episode start.

Each policy owns a :class:`RunningMeanStd` so that the standardisation travels with it: a checkpoint's
``policy`` state dict holds the weights *and* the observation statistics. :func:`load_policy` rebuilds
a policy from a checkpoint for other parts of the project (``ngsim-gail rollout``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import (
    AffineTransform,
    Categorical,
    Distribution,
    Independent,
    Normal,
    TanhTransform,
    TransformedDistribution,
)

from ngsim_gail.core.checkpoint import CheckpointError, load_checkpoint
from ngsim_gail.core.sequences import Segments

LOG_INPUT_FLOOR = 0.1
"""Inputs seen through their log (``log_inputs``) are floored here first (a range of 0 m, inside
another vehicle, reads as log 0.1)."""


def log_inputs(x: torch.Tensor, index: tuple[int, ...]) -> torch.Tensor:
    """``x`` (rows of inputs) with the columns ``index`` replaced by log(max(x, LOG_INPUT_FLOOR)); the
    other columns unchanged. For non-negative, range-like inputs whose small values matter most, which
    a linear standardisation squeezes together when large values set the std (docs/ngsim.md: the
    beam ranges of the NGSIM env)."""
    if not index:
        return x
    x = x.clone()
    x[..., list(index)] = torch.log(x[..., list(index)].clamp_min(LOG_INPUT_FLOOR))
    return x


class RunningMeanStd(nn.Module):
    """Running mean and variance of observations (Chan et al.'s parallel update), as torch buffers.
    ``log_index`` (set by :meth:`Policy.set_log_inputs`): observation entries standardised as their
    log (:func:`log_inputs`), in the statistics and in :meth:`forward` alike."""

    def __init__(self, shape: tuple[int, ...], clip: float = 10.0, eps: float = 1e-8):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(eps, dtype=torch.float64))
        self.clip = clip
        self.eps = eps
        self.log_index: tuple[int, ...] = ()

    @torch.no_grad()
    def update(self, x: np.ndarray | torch.Tensor) -> None:
        x = log_inputs(torch.as_tensor(x, dtype=torch.float64).reshape(-1, *self.mean.shape), self.log_index)
        batch_mean, batch_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta = batch_mean - self.mean
        total = self.count + n
        m2 = self.var * self.count + batch_var * n + delta.pow(2) * self.count * n / total
        self.mean.copy_(self.mean + delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = log_inputs(x, self.log_index)
        z = (x - self.mean.to(x.dtype)) / torch.sqrt(self.var.to(x.dtype) + self.eps)
        return z.clamp(-self.clip, self.clip)


def mlp(sizes: list[int], activation: type[nn.Module] = nn.Tanh, out_gain: float = 1.0) -> nn.Sequential:
    """Fully connected net; orthogonal init (hidden gain √2, output ``out_gain``), zero biases."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        linear = nn.Linear(sizes[i], sizes[i + 1])
        last = i == len(sizes) - 2
        nn.init.orthogonal_(linear.weight, gain=out_gain if last else np.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers.append(linear)
        if not last:
            layers.append(activation())
    return nn.Sequential(*layers)


def flat_size(space: gym.Space) -> int:
    if isinstance(space, gym.spaces.Discrete):
        return 1
    return int(np.prod(space.shape))


class Policy(nn.Module):
    """Base: observation standardisation + a distribution head. Subclasses define ``distribution``."""

    discrete: bool
    recurrent = False
    """Whether π depends on the observations before the current one (a hidden state)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], obs_clip: float):
        super().__init__()
        self.obs_dim = obs_dim
        self.hidden = tuple(hidden)
        self.obs_rms = RunningMeanStd((obs_dim,), clip=obs_clip)
        self._act_states: dict[Any, torch.Tensor] = {}

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_rms(obs.reshape(-1, self.obs_dim)).float()

    def set_log_inputs(self, index) -> Policy:
        """Standardise the observation entries ``index`` as their log (:func:`log_inputs`), before any
        statistics are gathered; ValueError for an index outside the observation."""
        index = tuple(sorted({int(i) for i in index}))
        if index and not (0 <= index[0] and index[-1] < self.obs_dim):
            raise ValueError(f"log_inputs {list(index)}: the policy observes {self.obs_dim} values "
                             f"(indices 0..{self.obs_dim - 1})")
        self.obs_rms.log_index = index
        return self

    def spec(self) -> dict[str, Any]:
        """What :func:`policy_from_spec` rebuilds the policy from (its kind, sizes and inputs)."""
        spec = self._spec()
        if self.obs_rms.log_index:  # absent when none: the specs of earlier checkpoints read the same
            spec["log_inputs"] = list(self.obs_rms.log_index)
        return spec

    def _spec(self) -> dict[str, Any]:
        raise NotImplementedError

    def distribution(self, obs: torch.Tensor, segments: Segments | None = None) -> Distribution:
        """π_θ(·|s) for raw (unstandardised) observations ``obs`` (rows); log_prob sums over action
        dims. ``segments``: the rows' sequence layout, which a recurrent policy needs (others ignore it)."""
        raise NotImplementedError

    def initial_state(self, n: int) -> torch.Tensor | None:
        """The state of ``n`` episodes at their start (None: the policy has no state)."""
        return None

    def step(self, obs: torch.Tensor, state: torch.Tensor | None) -> tuple[Distribution, torch.Tensor | None]:
        """π for one step of ``len(obs)`` episodes in ``state``, and their state after it."""
        return self.distribution(obs), None

    def mode(self, dist: Distribution) -> torch.Tensor:
        raise NotImplementedError

    def reset_state(self) -> None:
        """Forget the states :meth:`act` keeps (a new episode, or new episodes, start)."""
        self._act_states.clear()

    def step_keyed(self, obs: torch.Tensor, keys: list, states: dict) -> tuple[Distribution, torch.Tensor]:
        """:meth:`step` for rows named by ``keys`` whose running states ``states`` holds (a key it
        lacks starts an episode); ``states`` gets their states after the step. Returns π and the
        states the rows went in with (recurrent policies only)."""
        fresh = self.initial_state(1)[0]
        state_in = torch.stack([states.get(k, fresh) for k in keys]) if keys else self.initial_state(0)
        dist, state = self.step(obs, state_in)
        states.update(zip(keys, state))
        return dist, state_in

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = True, keys: list | None = None) -> np.ndarray:
        """Actions for a numpy observation (one or a batch); continuous actions are clipped to bounds.

        A recurrent policy carries each row's state to the next call by ``keys`` (default: the row
        index): rows with a key it has not seen since :meth:`reset_state` start an episode."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        single = obs_t.ndim == 1
        obs_t = obs_t.reshape(-1, self.obs_dim)
        if self.recurrent:
            keys = list(range(len(obs_t))) if keys is None else list(keys)
            dist, _ = self.step_keyed(obs_t, keys, self._act_states)
        else:
            dist = self.distribution(obs_t)
        action = self.mode(dist) if deterministic else dist.sample()
        action = self.to_env(action.numpy())
        return action[0] if single else action

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return action


def _bounds(module: nn.Module, act_dim: int, low: np.ndarray | None, high: np.ndarray | None) -> None:
    """Register the action bounds as buffers (±inf where not given): the env gets clipped samples."""
    low = np.full(act_dim, -np.inf) if low is None else np.asarray(low, np.float64)
    high = np.full(act_dim, np.inf) if high is None else np.asarray(high, np.float64)
    module.register_buffer("action_low", torch.as_tensor(low, dtype=torch.float64))
    module.register_buffer("action_high", torch.as_tensor(high, dtype=torch.float64))


class DiagonalGaussianPolicy(Policy):
    """Base of the Gaussian policies: N(μ, diag(exp(2·log σ))) with a learned, state-independent
    log σ; subclasses compute μ. Samples are clipped to the action bounds for the env."""

    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], init_log_std: float,
                 obs_clip: float, action_low: np.ndarray | None, action_high: np.ndarray | None):
        super().__init__(obs_dim, hidden, obs_clip)
        self.act_dim = act_dim
        self.init_log_std = init_log_std
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        _bounds(self, act_dim, action_low, action_high)

    def _gaussian(self, mu: torch.Tensor) -> Distribution:
        return Independent(Normal(mu, self.log_std.exp().expand_as(mu)), 1)

    def mode(self, dist: Distribution) -> torch.Tensor:
        return dist.mean

    def to_env(self, action: np.ndarray) -> np.ndarray:
        # The Gaussian is unbounded; the env gets the sample clipped to its Box (log-probs use the sample).
        return np.clip(action, self.action_low.numpy(), self.action_high.numpy()).astype(np.float32)


class GaussianMLPPolicy(DiagonalGaussianPolicy):
    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (100, 100),
                 init_log_std: float = 0.0, obs_clip: float = 10.0,
                 action_low: np.ndarray | None = None, action_high: np.ndarray | None = None):
        super().__init__(obs_dim, act_dim, hidden, init_log_std, obs_clip, action_low, action_high)
        self.mean_net = mlp([obs_dim, *hidden, act_dim], out_gain=0.01)

    def distribution(self, obs: torch.Tensor, segments: Segments | None = None) -> Distribution:
        return self._gaussian(self.mean_net(self.normalize(obs)))

    def _spec(self) -> dict[str, Any]:
        return {"kind": "gaussian", "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "init_log_std": self.init_log_std,
                "obs_clip": self.obs_rms.clip}


class GaussianGRUPolicy(DiagonalGaussianPolicy):
    """π(a_t | s_1..s_t) = N(μ_θ(h_t), diag(exp(2·log σ))), h_t = GRU(ŝ_t, h_{t−1}), h_0 = 0.

    The GRU is PyTorch's (``nn.GRUCell``'s weights and gate order: r, z, n), written out step by step
    so that the Fisher-vector product can differentiate it twice on any device:

        r = σ(W_ir ŝ + b_ir + W_hr h + b_hr),  z = σ(W_iz ŝ + b_iz + W_hz h + b_hz)
        n = tanh(W_in ŝ + b_in + r ⊙ (W_hn h + b_hn)),  h' = (1 − z) ⊙ n + z ⊙ h
    """

    recurrent = True

    def __init__(self, obs_dim: int, act_dim: int, hidden_size: int = 32, init_log_std: float = 0.0,
                 obs_clip: float = 10.0, action_low: np.ndarray | None = None,
                 action_high: np.ndarray | None = None):
        super().__init__(obs_dim, act_dim, (int(hidden_size),), init_log_std, obs_clip, action_low, action_high)
        self.hidden_size = int(hidden_size)
        self.gru = nn.GRUCell(obs_dim, self.hidden_size)
        self.mean_head = mlp([self.hidden_size, act_dim], out_gain=0.01)

    def initial_state(self, n: int) -> torch.Tensor:
        return torch.zeros(n, self.hidden_size)

    def _unroll(self, inputs: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """Hidden states (L, S, H) of S sequences of L standardised inputs (L, S, obs_dim) from h (S, H)."""
        gru = self.gru
        gates_in = F.linear(inputs, gru.weight_ih, gru.bias_ih)  # every step's input part at once
        out = []
        for gi in gates_in:
            i_r, i_z, i_n = gi.chunk(3, -1)
            h_r, h_z, h_n = F.linear(h, gru.weight_hh, gru.bias_hh).chunk(3, -1)
            r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
            h = (1 - z) * torch.tanh(i_n + r * h_n) + z * h
            out.append(h)
        return torch.stack(out) if out else inputs.new_zeros(0, *h.shape)

    def distribution(self, obs: torch.Tensor, segments: Segments | None = None) -> Distribution:
        if segments is None:
            raise ValueError("a recurrent policy needs its rows' sequence layout (segments); "
                             "use step() for one step of running episodes")
        hidden = self._unroll(segments.pad(self.normalize(obs)), segments.h0.to(torch.float32))
        return self._gaussian(segments.unpad(self.mean_head(hidden)))

    def step(self, obs: torch.Tensor, state: torch.Tensor | None) -> tuple[Distribution, torch.Tensor]:
        state = self.initial_state(len(obs)) if state is None else state
        h = self._unroll(self.normalize(obs)[None], state)[0]
        return self._gaussian(self.mean_head(h)), h

    def _spec(self) -> dict[str, Any]:
        return {"kind": "gaussian_gru", "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": [self.hidden_size], "init_log_std": self.init_log_std, "obs_clip": self.obs_rms.clip}


class CategoricalMLPPolicy(Policy):
    discrete = True

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...] = (100, 100),
                 obs_clip: float = 10.0):
        super().__init__(obs_dim, hidden, obs_clip)
        self.n_actions = n_actions
        self.logits_net = mlp([obs_dim, *hidden, n_actions], out_gain=0.01)

    def distribution(self, obs: torch.Tensor, segments: Segments | None = None) -> Distribution:
        return Categorical(logits=self.logits_net(self.normalize(obs)))  # softmax over actions

    def mode(self, dist: Distribution) -> torch.Tensor:
        return dist.probs.argmax(-1)

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return action.astype(np.int64)

    def _spec(self) -> dict[str, Any]:
        return {"kind": "categorical", "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "hidden": list(self.hidden), "obs_clip": self.obs_rms.clip}


class TanhGaussianMLPPolicy(Policy):
    """SAC's squashed Gaussian; its layers are named as SB3's actor's (``latent_pi``, ``mu``, ``log_std``),
    so that the actor's weights copy in unchanged. Raw observations by default (``obs_clip`` inf and the
    statistics at mean 0, variance 1, as SB3 trains without normalisation)."""

    discrete = False
    LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256),
                 obs_clip: float = float("inf"), action_low: np.ndarray | None = None,
                 action_high: np.ndarray | None = None):
        super().__init__(obs_dim, hidden, obs_clip)
        self.act_dim = act_dim
        layers: list[nn.Module] = []
        for n_in, n_out in zip((obs_dim, *hidden[:-1]), hidden):
            layers += [nn.Linear(n_in, n_out), nn.ReLU()]
        self.latent_pi = nn.Sequential(*layers)
        last = hidden[-1] if hidden else obs_dim
        self.mu = nn.Linear(last, act_dim)
        self.log_std = nn.Linear(last, act_dim)
        low = -np.ones(act_dim) if action_low is None else np.asarray(action_low, np.float64)
        high = np.ones(act_dim) if action_high is None else np.asarray(action_high, np.float64)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError("a tanh-squashed policy needs finite action bounds")
        self.register_buffer("action_low", torch.as_tensor(low, dtype=torch.float64))
        self.register_buffer("action_high", torch.as_tensor(high, dtype=torch.float64))

    def _squash(self) -> list:
        low, high = self.action_low.float(), self.action_high.float()
        return [TanhTransform(cache_size=1), AffineTransform((high + low) / 2, (high - low) / 2)]

    def distribution(self, obs: torch.Tensor, segments: Segments | None = None) -> Distribution:
        latent = self.latent_pi(self.normalize(obs))
        mu = self.mu(latent)
        std = self.log_std(latent).clamp(self.LOG_STD_MIN, self.LOG_STD_MAX).exp()
        return Independent(TransformedDistribution(Normal(mu, std), self._squash()), 1)

    def mode(self, dist: Distribution) -> torch.Tensor:
        """The mean action: tanh(μ) scaled to the bounds (a squashed Gaussian's mean has no closed form)."""
        action = dist.base_dist.base_dist.loc
        for transform in dist.base_dist.transforms:
            action = transform(action)
        return action

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = True, keys: list | None = None) -> np.ndarray:
        """As :meth:`Policy.act`; the mean action without building the distribution (10x faster)."""
        if not deterministic:
            return super().act(obs, deterministic, keys)
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        u = torch.tanh(self.mu(self.latent_pi(self.normalize(obs_t.reshape(-1, self.obs_dim)))))
        low, high = self.action_low.float(), self.action_high.float()
        action = self.to_env(((high + low) / 2 + (high - low) / 2 * u).numpy())
        return action[0] if obs_t.ndim == 1 else action

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self.action_low.numpy(), self.action_high.numpy()).astype(np.float32)

    def _spec(self) -> dict[str, Any]:
        return {"kind": "tanh_gaussian", "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "obs_clip": self.obs_rms.clip}


class Actor:
    """``obs -> action`` of ``policy`` over episodes (sampled, or the mean action when
    ``deterministic``): :meth:`reset` at each episode's start; ``keys`` name the rows (agents) whose
    recurrent state carries from one call to the next (see :meth:`Policy.act`)."""

    def __init__(self, policy: Policy, deterministic: bool = True):
        self.policy, self.deterministic = policy, bool(deterministic)

    def reset(self) -> None:
        self.policy.reset_state()

    def __call__(self, obs: np.ndarray, keys: list | None = None) -> np.ndarray:
        return self.policy.act(obs, deterministic=self.deterministic, keys=keys)


class ValueNet(nn.Module):
    """V_φ(s) on standardised observations (the policy's statistics)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (100, 100)):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, 1], out_gain=1.0)

    def forward(self, obs_normalized: torch.Tensor) -> torch.Tensor:
        return self.net(obs_normalized).squeeze(-1)


POLICY_KINDS = ("mlp", "gru")


def make_policy(observation_space: gym.Space, action_space: gym.Space, hidden: tuple[int, ...] = (100, 100),
                init_log_std: float = 0.0, obs_clip: float = 10.0, kind: str = "mlp",
                gru_hidden: int = 32, log_inputs: tuple[int, ...] = ()) -> Policy:
    """The thesis' policy for these spaces: Gaussian for a Box, softmax for Discrete (``kind`` mlp,
    hidden layers ``hidden``); ``kind`` gru: :class:`GaussianGRUPolicy` of ``gru_hidden`` units (Box only).
    ``log_inputs``: observation entries standardised as their log (:meth:`Policy.set_log_inputs`)."""
    return _make_policy(observation_space, action_space, hidden, init_log_std, obs_clip, kind,
                        gru_hidden).set_log_inputs(log_inputs)


def _make_policy(observation_space, action_space, hidden, init_log_std, obs_clip, kind, gru_hidden) -> Policy:
    if not isinstance(observation_space, gym.spaces.Box):
        raise TypeError(f"observations must be a Box space, got {observation_space}")
    if kind not in POLICY_KINDS:
        raise ValueError(f"policy must be one of {', '.join(POLICY_KINDS)}, got {kind!r}")
    obs_dim = flat_size(observation_space)
    if kind == "gru":
        if not isinstance(action_space, gym.spaces.Box):
            raise TypeError(f"the GRU policy is Gaussian: it needs a Box action space, got {action_space}")
        return GaussianGRUPolicy(obs_dim, flat_size(action_space), gru_hidden, init_log_std, obs_clip,
                                 action_space.low.reshape(-1), action_space.high.reshape(-1))
    if isinstance(action_space, gym.spaces.Box):
        return GaussianMLPPolicy(obs_dim, flat_size(action_space), hidden, init_log_std, obs_clip,
                                 action_space.low.reshape(-1), action_space.high.reshape(-1))
    if isinstance(action_space, gym.spaces.Discrete):
        return CategoricalMLPPolicy(obs_dim, int(action_space.n), hidden, obs_clip)
    raise TypeError(f"unsupported action space {action_space}: expected Box or Discrete")


def policy_from_spec(spec: dict[str, Any]) -> Policy:
    return _policy_from_spec(spec).set_log_inputs(spec.get("log_inputs", ()))


def _policy_from_spec(spec: dict[str, Any]) -> Policy:
    if spec["kind"] == "gaussian":
        return GaussianMLPPolicy(spec["obs_dim"], spec["act_dim"], tuple(spec["hidden"]),
                                 spec["init_log_std"], spec["obs_clip"])
    if spec["kind"] == "gaussian_gru":
        return GaussianGRUPolicy(spec["obs_dim"], spec["act_dim"], spec["hidden"][0], spec["init_log_std"],
                                 spec["obs_clip"])
    if spec["kind"] == "categorical":
        return CategoricalMLPPolicy(spec["obs_dim"], spec["n_actions"], tuple(spec["hidden"]),
                                    spec["obs_clip"])
    if spec["kind"] == "tanh_gaussian":  # the bounds come with the state dict
        return TanhGaussianMLPPolicy(spec["obs_dim"], spec["act_dim"], tuple(spec["hidden"]), spec["obs_clip"])
    raise CheckpointError(f"unknown policy kind {spec['kind']!r}")


def load_policy(path: str | Path) -> Policy:
    """The policy (with its observation standardisation) from a training checkpoint, in eval mode.

    ``policy.act(obs, deterministic=True)`` then maps numpy observations to env actions.
    """
    return policy_of(load_checkpoint(path), path)


def policy_of(ckpt: dict, path: str | Path) -> Policy:
    """The policy of a checkpoint already read (:func:`load_checkpoint` of ``path``, which the errors
    name), in eval mode."""
    policy = policy_from_spec(ckpt["policy_spec"])
    try:
        policy.load_state_dict(ckpt["policy"])
    except (RuntimeError, KeyError) as exc:
        raise CheckpointError(f"{path}: policy weights do not match their spec: {exc}") from exc
    bad = [name for name, t in policy.state_dict().items() if t.is_floating_point() and not torch.isfinite(t).all()]
    if bad:
        raise CheckpointError(f"{path}: policy weights hold NaN or inf values (in {', '.join(bad)})")
    return policy.eval()
