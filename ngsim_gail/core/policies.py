"""Policies, value network and running observation standardisation (thesis §4.1).

* :class:`GaussianMLPPolicy`: two tanh hidden layers of 100, a linear mean and a learned,
  state-independent log standard deviation: π(a|s) = N(μ_θ(s), diag(exp(2·log σ))).
* :class:`CategoricalMLPPolicy`: the same trunk with a softmax over discrete actions.
* :class:`TanhGaussianMLPPolicy`: SAC's actor (Stable-Baselines3's layout): a ReLU trunk, a linear mean μ
  and a linear, state-dependent log σ (clamped to [-20, 2]); a = centre + half-range · tanh(u),
  u ~ N(μ, σ²), so the mean action is tanh(μ) scaled to the action bounds (``ngsim_gail.core.sac``).
* :class:`ValueNet`: V_φ(s), the same trunk with a linear output.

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


class RunningMeanStd(nn.Module):
    """Running mean and variance of observations (Chan et al.'s parallel update), as torch buffers."""

    def __init__(self, shape: tuple[int, ...], clip: float = 10.0, eps: float = 1e-8):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(eps, dtype=torch.float64))
        self.clip = clip
        self.eps = eps

    @torch.no_grad()
    def update(self, x: np.ndarray | torch.Tensor) -> None:
        x = torch.as_tensor(x, dtype=torch.float64).reshape(-1, *self.mean.shape)
        batch_mean, batch_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta = batch_mean - self.mean
        total = self.count + n
        m2 = self.var * self.count + batch_var * n + delta.pow(2) * self.count * n / total
        self.mean.copy_(self.mean + delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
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

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], obs_clip: float):
        super().__init__()
        self.obs_dim = obs_dim
        self.hidden = tuple(hidden)
        self.obs_rms = RunningMeanStd((obs_dim,), clip=obs_clip)

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_rms(obs.reshape(-1, self.obs_dim)).float()

    def distribution(self, obs: torch.Tensor) -> Distribution:
        """π_θ(·|s) for raw (unstandardised) observations ``obs``; log_prob sums over action dims."""
        raise NotImplementedError

    def mode(self, dist: Distribution) -> torch.Tensor:
        raise NotImplementedError

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Actions for a numpy observation (one or a batch); continuous actions are clipped to bounds."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        single = obs_t.ndim == 1
        dist = self.distribution(obs_t.reshape(-1, self.obs_dim))
        action = self.mode(dist) if deterministic else dist.sample()
        action = self.to_env(action.numpy())
        return action[0] if single else action

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return action

    def spec(self) -> dict[str, Any]:
        raise NotImplementedError


class GaussianMLPPolicy(Policy):
    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (100, 100),
                 init_log_std: float = 0.0, obs_clip: float = 10.0,
                 action_low: np.ndarray | None = None, action_high: np.ndarray | None = None):
        super().__init__(obs_dim, hidden, obs_clip)
        self.act_dim = act_dim
        self.init_log_std = init_log_std
        self.mean_net = mlp([obs_dim, *hidden, act_dim], out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        low = np.full(act_dim, -np.inf) if action_low is None else np.asarray(action_low, np.float64)
        high = np.full(act_dim, np.inf) if action_high is None else np.asarray(action_high, np.float64)
        self.register_buffer("action_low", torch.as_tensor(low, dtype=torch.float64))
        self.register_buffer("action_high", torch.as_tensor(high, dtype=torch.float64))

    def distribution(self, obs: torch.Tensor) -> Distribution:
        mu = self.mean_net(self.normalize(obs))
        return Independent(Normal(mu, self.log_std.exp().expand_as(mu)), 1)

    def mode(self, dist: Distribution) -> torch.Tensor:
        return dist.mean

    def to_env(self, action: np.ndarray) -> np.ndarray:
        # The Gaussian is unbounded; the env gets the sample clipped to its Box (log-probs use the sample).
        return np.clip(action, self.action_low.numpy(), self.action_high.numpy()).astype(np.float32)

    def spec(self) -> dict[str, Any]:
        return {"kind": "gaussian", "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "init_log_std": self.init_log_std,
                "obs_clip": self.obs_rms.clip}


class CategoricalMLPPolicy(Policy):
    discrete = True

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...] = (100, 100),
                 obs_clip: float = 10.0):
        super().__init__(obs_dim, hidden, obs_clip)
        self.n_actions = n_actions
        self.logits_net = mlp([obs_dim, *hidden, n_actions], out_gain=0.01)

    def distribution(self, obs: torch.Tensor) -> Distribution:
        return Categorical(logits=self.logits_net(self.normalize(obs)))  # softmax over actions

    def mode(self, dist: Distribution) -> torch.Tensor:
        return dist.probs.argmax(-1)

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return action.astype(np.int64)

    def spec(self) -> dict[str, Any]:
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

    def distribution(self, obs: torch.Tensor) -> Distribution:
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
    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """As :meth:`Policy.act`; the mean action without building the distribution (10x faster)."""
        if not deterministic:
            return super().act(obs, deterministic)
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        u = torch.tanh(self.mu(self.latent_pi(self.normalize(obs_t.reshape(-1, self.obs_dim)))))
        low, high = self.action_low.float(), self.action_high.float()
        action = self.to_env(((high + low) / 2 + (high - low) / 2 * u).numpy())
        return action[0] if obs_t.ndim == 1 else action

    def to_env(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self.action_low.numpy(), self.action_high.numpy()).astype(np.float32)

    def spec(self) -> dict[str, Any]:
        return {"kind": "tanh_gaussian", "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "obs_clip": self.obs_rms.clip}


class ValueNet(nn.Module):
    """V_φ(s) on standardised observations (the policy's statistics)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (100, 100)):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, 1], out_gain=1.0)

    def forward(self, obs_normalized: torch.Tensor) -> torch.Tensor:
        return self.net(obs_normalized).squeeze(-1)


def make_policy(observation_space: gym.Space, action_space: gym.Space, hidden: tuple[int, ...] = (100, 100),
                init_log_std: float = 0.0, obs_clip: float = 10.0) -> Policy:
    """The thesis' policy for these spaces: Gaussian for a Box, softmax for Discrete."""
    if not isinstance(observation_space, gym.spaces.Box):
        raise TypeError(f"observations must be a Box space, got {observation_space}")
    obs_dim = flat_size(observation_space)
    if isinstance(action_space, gym.spaces.Box):
        return GaussianMLPPolicy(obs_dim, flat_size(action_space), hidden, init_log_std, obs_clip,
                                 action_space.low.reshape(-1), action_space.high.reshape(-1))
    if isinstance(action_space, gym.spaces.Discrete):
        return CategoricalMLPPolicy(obs_dim, int(action_space.n), hidden, obs_clip)
    raise TypeError(f"unsupported action space {action_space}: expected Box or Discrete")


def policy_from_spec(spec: dict[str, Any]) -> Policy:
    if spec["kind"] == "gaussian":
        return GaussianMLPPolicy(spec["obs_dim"], spec["act_dim"], tuple(spec["hidden"]),
                                 spec["init_log_std"], spec["obs_clip"])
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
    ckpt = load_checkpoint(path)
    policy = policy_from_spec(ckpt["policy_spec"])
    try:
        policy.load_state_dict(ckpt["policy"])
    except (RuntimeError, KeyError) as exc:
        raise CheckpointError(f"{path}: policy weights do not match their spec: {exc}") from exc
    bad = [name for name, t in policy.state_dict().items() if t.is_floating_point() and not torch.isfinite(t).all()]
    if bad:
        raise CheckpointError(f"{path}: policy weights hold NaN or inf values (in {', '.join(bad)})")
    return policy.eval()
