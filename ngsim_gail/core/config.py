"""Every hyperparameter of the learning core in one typed, documented config.

A run is fully described by a :class:`Config` (saved as ``config.json`` next to its results and inside
every checkpoint). Named presets hold the settings of the thesis (Greveling §4.1, which uses Ho & Ermon's
GAIL settings) and of a TRPO expert; ``Config.from_preset(name, **overrides)`` builds one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from ngsim_gail.base.errors import BadInputError

Algo = Literal["trpo", "gail", "wgail", "wgail-gp"]
ALGOS: tuple[str, ...] = ("trpo", "gail", "wgail", "wgail-gp")
IMITATION_ALGOS: tuple[str, ...] = ("gail", "wgail", "wgail-gp")


class ConfigError(BadInputError):
    """A config value is out of range or unknown."""


def _finite_non_negative(value: Any) -> bool:
    """Whether ``value`` is a real number (not a bool), finite and >= 0."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value) and value >= 0


@dataclass
class Config:
    """Hyperparameters of one run. Defaults are the thesis' GAIL settings (Ho & Ermon 2016)."""

    # --- what to learn -----------------------------------------------------------------------------
    algo: str = "gail"
    """``trpo`` (true env reward, for experts), ``gail``, ``wgail`` or ``wgail-gp``."""
    env_id: str = "Hopper-v5"
    """Any registered Gymnasium id; ``module:Id`` imports ``module`` first (Gymnasium's syntax)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    total_env_steps: int = 2_000_000
    """Training stops after the first iteration that reaches this many environment steps."""

    # --- sampling ------------------------------------------------------------------------------------
    num_envs: int = 8
    vector_env: Literal["sync", "async"] = "sync"
    """``async`` runs each env in its own process (needed for one-SUMO-per-process envs)."""
    steps_per_iteration: int = 5_000
    """Environment steps (summed over the vector envs) collected per TRPO iteration."""

    # --- networks -------------------------------------------------------------------------------------
    policy: Literal["mlp", "gru"] = "mlp"
    """``mlp``: the thesis' feed-forward policy (``policy_hidden``); ``gru``: a recurrent Gaussian
    policy, a GRU of ``gru_hidden`` units (Kuefler et al. 2017), trained over whole sequences."""
    gru_hidden: int = 32
    policy_hidden: tuple[int, ...] = (100, 100)
    value_hidden: tuple[int, ...] = (100, 100)
    discriminator_hidden: tuple[int, ...] = (100, 100)
    init_log_std: float = 0.0
    obs_clip: float = 10.0
    """Standardised observations are clipped to ±obs_clip (guards against rare huge values)."""
    log_inputs: tuple[int, ...] = ()
    """Observation entries (indices) that the policy, V_φ and the discriminator standardise as their
    log, log(max(x, 0.1)) (:func:`~ngsim_gail.core.policies.log_inputs`): for non-negative,
    range-like inputs whose small values matter most, such as NGSIM's beam ranges
    (``ngsim train --log-ranges``). The policy checkpoint keeps them; a run started from
    ``init_policy`` needs the same."""
    init_policy: str | None = None
    """Policy checkpoint (e.g. behavioural cloning) the run starts from, weights and observation
    statistics; its kind, sizes and hidden layers must match this run's policy. None = random init."""
    init_std_floor: tuple[float, ...] | None = None
    """Per action dimension, in the action's units: the least standard deviation the policy starts
    with when it comes from ``init_policy`` (0 = keep). BC fits each σ to its residual; a σ far below
    the scale of the corrections the policy has to learn leaves TRPO nothing to explore with."""
    final_std: tuple[float, ...] | None = None
    """Per action dimension, in the action's units: the σ the policy ends the run with (0 = that
    dimension's σ is left to TRPO). From ``final_std_from`` on, each iteration after the TRPO step
    lowers a σ above its final value by 1/(iterations left) of the way there, in log σ, so that the
    last iteration ends on it. The σ TRPO explores with need not be the noise of the finished driver
    whose sampled actions are evaluated (``docs/core.md``, "Exploration noise and the driver's noise")."""
    final_std_from: float = 0.5
    """Share of ``total_env_steps`` after which ``final_std`` starts to pull σ down."""
    update_obs_stats: bool = True
    """Update the running observation statistics with every batch. False keeps them as they start
    (those of ``init_policy``): a policy started from BC then keeps the input scaling it was fitted
    with instead of drifting towards its own, off-expert states."""

    # --- TRPO + GAE -------------------------------------------------------------------------------------
    gamma: float = 0.995
    gae_lambda: float = 0.97
    max_kl: float = 0.01
    cg_iters: int = 10
    cg_damping: float = 0.1
    line_search_steps: int = 10
    line_search_backtrack: float = 0.5
    entropy_coef: float = 0.0
    """Entropy bonus λ·H(π) added to the surrogate (thesis eq. 3.34's policy regulariser)."""
    normalize_advantages: bool = True
    normalize_reward: bool = False
    """Divide rewards by a running std of the discounted return (as SB3's VecNormalize); experts only."""
    policy_warmup_iterations: int = 0
    """Iterations at the start in which only the discriminator and V_φ learn while the policy is held.
    For a policy started from BC (``init_policy``): its first TRPO steps then follow the advantages of
    a fitted V_φ and a trained critic, not those of random networks, which would only degrade it."""
    value_lr: float = 1e-3
    value_epochs: int = 5
    value_minibatch: int = 256

    # --- discriminator / critic ----------------------------------------------------------------------
    disc_lr: float = 0.01
    disc_optimizer: Literal["adam", "rmsprop"] = "adam"
    disc_steps: int = 1
    """Discriminator (critic) gradient steps per iteration (WGAN's n_critic)."""
    disc_minibatch: int = 0
    """Samples per discriminator step from each of expert and policy data; 0 = the whole batch."""
    disc_entropy_coef: float = 0.0
    """GAIL only: bonus on the Bernoulli entropy of D (baselines' 1e-3), 0 = off."""
    weight_clip: float = 0.01
    """WGAIL: critic weights are clipped to ±weight_clip after every step."""
    gp_lambda: float = 10.0
    """WGAIL-GP: weight of the gradient penalty (‖∇D(x̂)‖₂ − 1)² on random interpolates."""
    gail_gp_lambda: float = 0.0
    """GAIL only: weight of the same gradient penalty on D's logit (Kostrikov et al. 2019 train their
    GAIL discriminator so, at 10), which keeps D a smooth function of its inputs. 0 = off (Ho & Ermon).
    It pays off with many small D steps per iteration (preset ``gail-gp``), not alone (docs/core.md)."""
    reward: Literal["auto", "neg_log_one_minus_d", "standardised", "logit"] = "auto"
    """Critic-to-reward transform (see ``discriminators.py``): ``auto`` = −log(1−D) for gail,
    ``standardised`` (zero mean, unit std over the policy's samples) for wgail and wgail-gp;
    ``logit`` (gail only): D's logit log D − log(1 − D), standardised the same way."""
    absorbing: Literal["auto", "on", "off"] = "auto"
    """``on``: learn a reward for the absorbing state after termination and bootstrap terminated steps
    with V_abs = r_abs / (1 − γ) (see ``discriminators.py``); ``off``: a terminated step's future is 0
    (Ho & Ermon). ``auto`` = on for the ``standardised`` and ``logit`` rewards, off for GAIL's
    −log(1 − D), which is ≥ 0 everywhere and so could only make termination a bonus."""
    expert_trajectories: int = 18
    """How many trajectories of the expert file are used (the first ones)."""
    reward_penalties: dict[str, float] = field(default_factory=dict)
    """Reward augmentation (RAIL, Bhattacharyya et al. 2019): ``{info key: weight}``; each step's
    reward (learned or the env's) loses ``weight * info[key]`` of that step's own info (a flag, or a
    value in [0, 1] for a smoothed penalty). Weights finite and >= 0; empty (default): none."""

    # --- bookkeeping -----------------------------------------------------------------------------------
    checkpoint_every: int = 10
    """Iterations between checkpoints (the last iteration is always checkpointed)."""
    torch_threads: int = 1
    """Threads for torch; 1 is fastest for these 100-unit nets on a small shared machine."""

    def __post_init__(self) -> None:
        self.policy_hidden = tuple(int(h) for h in self.policy_hidden)
        self.value_hidden = tuple(int(h) for h in self.value_hidden)
        self.discriminator_hidden = tuple(int(h) for h in self.discriminator_hidden)
        if self.init_std_floor is not None:
            self.init_std_floor = tuple(float(v) for v in self.init_std_floor)
        if isinstance(self.final_std, (list, tuple)):
            self.final_std = tuple(self.final_std)
        if isinstance(self.log_inputs, (list, tuple)):
            self.log_inputs = tuple(self.log_inputs)
        self.validate()

    def validate(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"unknown algo {self.algo!r}: expected one of {', '.join(ALGOS)}")
        if self.vector_env not in ("sync", "async"):
            raise ConfigError(f"vector_env must be 'sync' or 'async', got {self.vector_env!r}")
        if self.policy not in ("mlp", "gru"):
            raise ConfigError(f"policy must be 'mlp' or 'gru', got {self.policy!r}")
        if self.disc_optimizer not in ("adam", "rmsprop"):
            raise ConfigError(f"disc_optimizer must be 'adam' or 'rmsprop', got {self.disc_optimizer!r}")
        if self.absorbing not in ("auto", "on", "off"):
            raise ConfigError(f"absorbing must be 'auto', 'on' or 'off', got {self.absorbing!r}")
        if self.reward not in ("auto", "neg_log_one_minus_d", "standardised", "logit"):
            raise ConfigError(f"unknown reward transform {self.reward!r}")
        if self.reward in ("neg_log_one_minus_d", "logit") and self.algo in ("wgail", "wgail-gp"):
            raise ConfigError(f"reward {self.reward!r} needs GAIL's probability D; {self.algo} has a critic")
        for name in ("num_envs", "steps_per_iteration", "total_env_steps", "cg_iters", "value_epochs",
                     "value_minibatch", "disc_steps", "checkpoint_every", "torch_threads",
                     "expert_trajectories", "gru_hidden"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.steps_per_iteration < self.num_envs:
            raise ConfigError("steps_per_iteration must be >= num_envs")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if self.init_std_floor is not None and (self.init_policy is None or min(self.init_std_floor) < 0):
            raise ConfigError("init_std_floor needs an init_policy and values >= 0, got "
                              f"{self.init_std_floor!r} with init_policy {self.init_policy!r}")
        if self.final_std is not None and (
                not isinstance(self.final_std, tuple) or not self.final_std
                or not all(_finite_non_negative(v) for v in self.final_std)):
            raise ConfigError(f"final_std must be one finite σ >= 0 per action dimension (0 = leave it), "
                              f"got {self.final_std!r}")
        if not _finite_non_negative(self.final_std_from) or self.final_std_from >= 1.0:
            raise ConfigError(f"final_std_from must be a share of the run in [0, 1), got {self.final_std_from!r}")
        if int(self.policy_warmup_iterations) < 0:
            raise ConfigError(f"policy_warmup_iterations must be >= 0, got {self.policy_warmup_iterations!r}")
        for name in ("gp_lambda", "gail_gp_lambda", "disc_entropy_coef"):
            value = getattr(self, name)
            if not _finite_non_negative(value):
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
        if not isinstance(self.log_inputs, tuple) or \
                any(isinstance(i, bool) or not isinstance(i, int) or i < 0 for i in self.log_inputs):
            raise ConfigError(f"log_inputs must be observation indices (integers >= 0), got {list(self.log_inputs)!r}")
        if self.max_kl <= 0:
            raise ConfigError(f"max_kl must be > 0, got {self.max_kl!r}")
        if not isinstance(self.reward_penalties, dict):
            raise ConfigError(f"reward_penalties must be a mapping {{info key: weight}}, got {self.reward_penalties!r}")
        for key, weight in self.reward_penalties.items():
            if not isinstance(key, str) or not _finite_non_negative(weight):
                raise ConfigError(f"reward_penalties: the weight of {key!r} must be a finite number >= 0, "
                                  f"got {weight!r}")

    @property
    def reward_transform(self) -> str:
        """The effective critic-to-reward transform once ``auto`` is resolved."""
        if self.reward != "auto":
            return self.reward
        return "neg_log_one_minus_d" if self.algo == "gail" else "standardised"

    @property
    def disc_gp_lambda(self) -> float:
        """The gradient penalty's weight for this run's discriminator (0 for WGAIL's clipped critic)."""
        return {"gail": self.gail_gp_lambda, "wgail-gp": self.gp_lambda}.get(self.algo, 0.0)

    @property
    def use_absorbing(self) -> bool:
        """Whether terminations lead to a learned absorbing state (``absorbing`` resolved)."""
        if self.absorbing != "auto":
            return self.absorbing == "on"
        return self.reward_transform != "neg_log_one_minus_d"

    @property
    def rollout_length(self) -> int:
        """Steps per vector env per iteration."""
        return -(-self.steps_per_iteration // self.num_envs)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown config field(s): {', '.join(unknown)}")
        return cls(**data)

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> Config:
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}: expected one of {', '.join(sorted(PRESETS))}")
        values = {**PRESETS[name], **{k: v for k, v in overrides.items() if v is not None}}
        return cls.from_dict(values)

    @classmethod
    def for_algo(cls, algo: str, preset: str | None = None, **values: Any) -> Config:
        """``algo``'s config: ``preset`` (default :data:`DEFAULT_PRESET`'s for the algo) with ``values``
        (None values keep the preset's)."""
        if algo not in ALGOS:
            raise ConfigError(f"unknown algo {algo!r}: expected one of {', '.join(ALGOS)}")
        return cls.from_preset(preset or DEFAULT_PRESET[algo], **{"algo": algo, **values})

    def replace(self, **changes: Any) -> Config:
        """A copy with ``changes`` (typed values), validated like a new config."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ConfigError(f"unknown config field(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)


# Named presets: only the values that differ from the dataclass defaults above.
PRESETS: dict[str, dict[str, Any]] = {
    # Ho & Ermon 2016 / thesis §4.1: GAIL, Adam lr 0.01, 100-100 tanh nets, TRPO δ 0.01, γ 0.995, λ 0.97.
    # 5,000 pairs per iteration (instead of 50,000) so that 2M steps give 400 iterations.
    "thesis-gail": {"algo": "gail", "disc_optimizer": "adam", "disc_lr": 0.01},
    # GAIL's default: the thesis' settings with a slower discriminator (Adam lr 1e-3, for 5,000-pair
    # batches) and OpenAI baselines' entropy bonus of 1e-3 on D (docs/core.md, "Presets", says why).
    "gail-small-batch": {"algo": "gail", "disc_optimizer": "adam", "disc_lr": 1e-3, "disc_entropy_coef": 1e-3},
    # GAIL's loss and reward with the discriminator trained as WGAIL-GP's critic is (25 steps of 512 + 512
    # pairs) under a gradient penalty of 10 on its logit (Kostrikov et al. 2019's GAIL discriminator). For
    # envs where gail-small-batch's D saturates and the policy stalls (HalfCheetah; docs/core.md).
    "gail-gp": {"algo": "gail", "disc_optimizer": "adam", "disc_lr": 1e-3, "disc_entropy_coef": 1e-3,
                "disc_steps": 25, "disc_minibatch": 512, "gail_gp_lambda": 10.0},
    # Thesis §3.5.3 / §4.1.3: clipped critic (c = 0.01), RMSProp lr 0.01 (its HalfCheetah value; Hopper
    # used 0.095); 25 critic steps of 512 + 512 pairs per iteration.
    "thesis-wgail": {"algo": "wgail", "disc_optimizer": "rmsprop", "disc_lr": 0.01, "disc_steps": 25,
                     "disc_minibatch": 512, "weight_clip": 0.01},
    # Thesis §3.5.4: gradient penalty λ = 10, Adam lr 1e-3, 25 critic steps of 512 + 512 pairs per iteration.
    "thesis-wgail-gp": {"algo": "wgail-gp", "disc_optimizer": "adam", "disc_lr": 1e-3, "disc_steps": 25,
                        "disc_minibatch": 512, "gp_lambda": 10.0},
    # A TRPO expert on the true reward, close to rl-zoo's TRPO for MuJoCo (batch 2048, γ 0.99, λ 0.95,
    # 20 critic epochs of minibatch 128, reward scaling).
    "expert-trpo": {"algo": "trpo", "gamma": 0.99, "gae_lambda": 0.95, "max_kl": 0.01,
                    "steps_per_iteration": 2048, "normalize_reward": True, "value_epochs": 20,
                    "value_minibatch": 128, "cg_iters": 15, "checkpoint_every": 20}
}

DEFAULT_PRESET: dict[str, str] = {"trpo": "expert-trpo", "gail": "gail-small-batch", "wgail": "thesis-wgail",
                                  "wgail-gp": "thesis-wgail-gp"}
"""The preset each algo starts from when none is named."""


def parse_overrides(pairs: list[str] | None) -> dict[str, Any]:
    """``key=value`` pairs (``--set``); values are read as JSON where they parse (numbers, lists,
    true/false), otherwise kept as strings."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects key=value, got {pair!r}")
        try:
            out[key.replace("-", "_")] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.replace("-", "_")] = raw
    return out


def build_config(algo: str, env: str, seed: int, preset: str | None = None, steps: int | None = None,
                 num_envs: int | None = None, vector_env: str | None = None,
                 overrides: list[str] | None = None) -> Config:
    """The config of a command-line run: ``preset`` (default :data:`DEFAULT_PRESET` of ``algo``),
    then the flags that were given, then the ``--set KEY=VALUE`` overrides."""
    values = {"env_id": env, "seed": seed, "total_env_steps": steps, "num_envs": num_envs,
              "vector_env": vector_env}
    values.update(parse_overrides(overrides))  # --set KEY=VALUE wins over the flags above
    return Config.for_algo(algo, preset, **values)


def check_resume_config(saved, config, where: str, error: type[Exception]) -> bool:
    """A resume's ``config`` against the run's ``saved`` one (both config dataclasses): any field
    but the step budget ``total_env_steps`` that differs raises ``error`` naming ``where`` and
    the fields; returns whether the budget changed."""
    if dataclasses.replace(saved, total_env_steps=config.total_env_steps) != config:
        raise error(f"{where}: --resume needs the run's own config; it differs in {config_diff(saved, config)}")
    return saved.total_env_steps != config.total_env_steps


def config_diff(saved: Any, given: Any) -> str:
    """The fields in which two configs (dataclasses) differ, as ``name (saved vs given)`` pairs."""
    a, b = dataclasses.asdict(saved), dataclasses.asdict(given)
    return ", ".join(f"{k} ({a[k]!r} vs {b.get(k)!r})" for k in a if a[k] != b.get(k))
