"""Baseline drivers run through the same env as the learned policies, and policy checkpoints
checked against the env.

* constant velocity: the ego keeps its initial speed and heading (action ``(0, 0)``);
* SUMO: SUMO's own car-following and lane-change models drive the ego (env ``driver="sumo"``);
* behavioural cloning: the core's Gaussian MLP policy fitted by maximum likelihood to the
  expert (observation, action) pairs, ``max_θ Σ log π_θ(a|s)``, saved as a core checkpoint
  (:func:`ngsim_gail.core.policies.load_policy` reads it; GAIL training can start from it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from tqdm.auto import tqdm

from ngsim_gail.base.outputs import refuse_existing
from ngsim_gail.core.checkpoint import load_checkpoint, save_checkpoint
from ngsim_gail.core.policies import Actor, Policy, make_policy, policy_of
from ngsim_gail.core.sequences import episode_segments
from ngsim_gail.envs.env import feature_names
from ngsim_gail.envs.features import missing_features_hint
from ngsim_gail.envs.kinematics import action_space

from .data import ENV_ID, NgsimInputError, is_ngsim_env, log_range_inputs
from .extract import load_experts_for_env


def constant_velocity(obs: np.ndarray) -> np.ndarray:
    """Zero acceleration and turn rate: the ego holds its speed and heading."""
    return np.zeros(2, dtype=np.float32)


class PolicyActor(Actor):
    """``obs -> action`` of the policy checkpoint ``path`` (sampled, or its mean action when
    ``deterministic``), as a driver model's ``act`` (:class:`~ngsim_gail.core.policies.Actor`:
    ``reset()`` at each episode's start). It pickles as its path and flag, and a copy unpickled in a
    worker process loads the checkpoint (:func:`load_env_policy`) then, before the worker seeds torch
    (building the network draws from torch's generator); ``policy`` is the one already loaded here."""

    def __init__(self, path: str | Path, deterministic: bool = False, policy: Policy | None = None):
        self.path = str(path)
        super().__init__(load_env_policy(self.path) if policy is None else policy, deterministic)

    def __getstate__(self) -> dict:
        return {"path": self.path, "deterministic": self.deterministic}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["path"], state["deterministic"])

    def __repr__(self) -> str:
        return f"PolicyActor({self.path!r}, deterministic={self.deterministic})"


@dataclass(frozen=True)
class BCConfig:
    """Maximum-likelihood fit of the policy to expert pairs."""

    hidden: tuple[int, ...] = (100, 100)
    policy: str = "mlp"
    """``mlp`` (hidden layers ``hidden``) or ``gru`` (``gru_hidden`` units, fitted on whole episodes)."""
    gru_hidden: int = 32
    epochs: int = 200
    minibatch: int = 256
    """Pairs per gradient step; a GRU takes whole episodes, as many as make about this many pairs."""
    lr: float = 1e-3
    validation_fraction: float = 0.1
    """Share of the expert *episodes* held out for the validation log-likelihood (early stopping)."""
    patience: int = 20
    """Stop after this many epochs without a better validation log-likelihood."""
    log_ranges: bool = False
    """The policy standardises the log of the beam ranges (:func:`~ngsim_gail.ngsim.data.log_range_inputs`);
    a WGAIL-GP run started from it needs ``--log-ranges`` too."""
    seed: int = 0


def train_bc(expert: str | Path, out: str | Path, cfg: BCConfig = BCConfig(), n_beams: int = 20,
             force: bool = False, progress: bool = True) -> dict:
    """Fit a Gaussian policy (MLP or GRU, ``cfg.policy``) to ``expert`` by maximum likelihood and save
    it to ``out``. A GRU sees each expert episode from its start, from the zero state, as in the env.

    Returns the fit's summary (train / validation mean log-likelihood per pair).
    """
    out = Path(out)
    refuse_existing([out], force)
    data = load_experts_for_env(expert, n_beams)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(1)  # small nets: threads only contend on a shared machine
    rng = np.random.default_rng(cfg.seed)
    n_obs = len(feature_names(n_beams))
    obs_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
    policy = make_policy(obs_space, action_space(), cfg.hidden, kind=cfg.policy, gru_hidden=cfg.gru_hidden,
                         log_inputs=log_range_inputs(n_beams) if cfg.log_ranges else ())
    episode = np.repeat(np.arange(data.num_episodes), data.episode_lengths)
    n_val = int(round(cfg.validation_fraction * data.num_episodes)) if data.num_episodes > 1 else 0
    val_eps = rng.permutation(data.num_episodes)[:n_val]
    is_val = np.isin(episode, val_eps)
    obs = torch.as_tensor(data.observations, dtype=torch.float32)
    act = torch.as_tensor(data.actions, dtype=torch.float32)
    policy.obs_rms.update(obs[~is_val])
    with torch.no_grad():  # start from the actions' own spread: the two dims differ by ~100x
        policy.log_std.copy_(act[~is_val].std(0).clamp_min(1e-3).log())
    if policy.recurrent:  # minibatches of whole episodes
        segments = episode_segments(data.episode_lengths, policy.hidden_size)
        units, per_step = np.setdiff1d(np.arange(data.num_episodes), val_eps), \
            max(1, round(cfg.minibatch / float(np.mean(data.episode_lengths))))

        def log_likelihood(eps: np.ndarray) -> torch.Tensor:
            sub, rows = segments.subset(eps)
            return policy.distribution(obs[rows], sub).log_prob(act[rows])
    else:
        units, per_step = np.flatnonzero(~is_val), cfg.minibatch

        def log_likelihood(idx: np.ndarray) -> torch.Tensor:
            return policy.distribution(obs[idx]).log_prob(act[idx])
    optimiser = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    best, best_state, best_epoch = -np.inf, None, 0
    val_units = np.sort(val_eps) if policy.recurrent else np.flatnonzero(is_val)
    bar = tqdm(range(cfg.epochs), desc="behavioural cloning", unit="epoch", disable=not progress)
    for epoch in bar:
        perm = rng.permutation(units)
        for start in range(0, len(perm), per_step):
            nll = -log_likelihood(perm[start:start + per_step]).mean()
            optimiser.zero_grad()
            nll.backward()
            optimiser.step()
        if is_val.any():  # early stopping: keep the epoch that best predicts unseen drivers
            with torch.no_grad():
                val = float(log_likelihood(val_units).mean())
            if val > best:
                best, best_epoch = val, epoch + 1
                best_state = {k: v.clone() for k, v in policy.state_dict().items()}
            elif epoch + 1 - best_epoch >= cfg.patience:
                break
        bar.set_postfix(nll=f"{float(nll.detach()):.3f}", val_ll=f"{best:.3f}")
    if best_state is not None:
        policy.load_state_dict(best_state)
    with torch.no_grad():
        train_ll = float(log_likelihood(np.sort(units)).mean())
        val_ll = best if is_val.any() else float("nan")
    summary = {"train_log_likelihood": train_ll, "validation_log_likelihood": val_ll,
               "pairs": int(len(obs)), "episodes": data.num_episodes, "best_epoch": best_epoch,
               "action_std": policy.log_std.exp().tolist()}
    config = {"algo": "bc", "env_id": ENV_ID, "env_kwargs": {"n_beams": n_beams},
              "expert": str(expert), **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()}}
    save_checkpoint(out, {"config": config, "policy_spec": policy.spec(), "policy": policy.state_dict(),
                          "iteration": cfg.epochs, "bc": summary})
    return summary


def trained_safety(path: str | Path) -> str | None:
    """The env's safety bound (:mod:`~ngsim_gail.envs.safety`) a policy checkpoint was trained with
    (``None``: none, as for every BC)."""
    return load_checkpoint(path).get("config", {}).get("env_kwargs", {}).get("safety")


def model_safety(path: str | Path, option: str | None) -> str | None:
    """The safety bound a policy checkpoint's model drives with: the one it was trained with
    (:func:`trained_safety`) when ``option`` is None, else the one ``option`` names (``"none"``: without)."""
    if option is None:
        return trained_safety(path)
    return None if option == "none" else option


def load_env_policy(path: str | Path, n_beams: int = 20) -> Policy:
    """A policy checkpoint (GAIL / WGAIL / WGAIL-GP / BC) checked against this env family, its
    features and its actions; :class:`NgsimInputError` names what differs."""
    ckpt = load_checkpoint(path)
    env_id = str(ckpt.get("config", {}).get("env_id", "?"))
    if not is_ngsim_env(env_id):
        raise NgsimInputError(f"{path}: policy checkpoint of env {env_id!r}, not of {ENV_ID!r}")
    policy = policy_of(ckpt, path)
    n_obs = len(feature_names(n_beams))
    act_dim = getattr(policy, "act_dim", None)
    if policy.obs_dim != n_obs or act_dim != 2:
        raise NgsimInputError(f"{path}: policy observes {policy.obs_dim} values and acts with {act_dim}; "
                              f"the env with {n_beams} beams gives {n_obs} features and takes 2 actions"
                              + missing_features_hint(policy.obs_dim, n_beams))
    return policy
