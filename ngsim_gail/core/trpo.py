"""Trust Region Policy Optimisation (Schulman et al. 2015; thesis §3.2, eq. 3.24, algorithm 2).

One update solves   max_θ  L(θ) = E[ π_θ(a|s) / π_old(a|s) · Â ] + c_H · E[H(π_θ(·|s))]
                    s.t.   D̄_KL(π_old ‖ π_θ) ≤ δ
by a quadratic approximation of the constraint around θ_old:

1. g = ∇_θ L at θ_old;
2. x ≈ F⁻¹ g by conjugate gradient, where F v = ∇_θ (∇_θ D̄_KL · v) + damping · v is the
   Fisher-vector product (the Hessian of the mean KL, never formed as a matrix; ∇_θ D̄_KL is built
   once per update and each product differentiates it again);
3. the full step β·x with β = sqrt(2δ / xᵀF x) puts the quadratic KL exactly on the bound;
4. a backtracking line search on β·x·0.5^k accepts the first step whose *measured* KL is within δ
   and whose surrogate improved; if none qualifies the policy is left unchanged.

A recurrent policy gets the batch's sequence layout (``segments``) wherever π_θ is evaluated: the
surrogate, the KL and its Hessian are then those of the whole unrolled sequences, exactly.

The value function V_φ is fitted separately by Adam regression on the GAE returns (:func:`fit_value`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Distribution, Independent, Normal, kl_divergence

from ngsim_gail.core.divergence import TrainingDiverged
from ngsim_gail.core.policies import Policy, ValueNet
from ngsim_gail.core.sequences import Segments


def flat_params(params: list[nn.Parameter]) -> torch.Tensor:
    return torch.cat([p.data.reshape(-1) for p in params])


def set_flat_params(params: list[nn.Parameter], flat: torch.Tensor) -> None:
    i = 0
    for p in params:
        n = p.numel()
        p.data.copy_(flat[i:i + n].view_as(p))
        i += n


def flat_grad(output: torch.Tensor, params: list[nn.Parameter], **kwargs) -> torch.Tensor:
    grads = torch.autograd.grad(output, params, **kwargs)
    return torch.cat([g.reshape(-1) for g in grads])


def conjugate_gradient(Avp: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor, iters: int = 10,
                       residual_tol: float = 1e-10) -> torch.Tensor:
    """Solve A x = b for symmetric positive-definite A, given only the product v ↦ A v."""
    x = torch.zeros_like(b)
    r = b.clone()  # residual b − A x with x = 0
    p = b.clone()
    rr = r.dot(r)
    for _ in range(iters):
        Ap = Avp(p)
        alpha = rr / p.dot(Ap)
        x += alpha * p
        r -= alpha * Ap
        rr_new = r.dot(r)
        if rr_new < residual_tol:
            break
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def fisher_product(policy: Policy, obs: torch.Tensor, damping: float,
                   segments: Segments | None = None) -> Callable[[torch.Tensor], torch.Tensor]:
    """v ↦ (F + damping·I) v, with F the Hessian of D̄_KL(π_old ‖ π_θ) at θ = θ_old (= the Fisher matrix).

    π_θ, the KL and its gradient ∇_θ D̄_KL are built once, with their graph kept; each product is then
    one backward pass of ∇_θ D̄_KL · v through that graph. Conjugate gradient needs ten or so products
    per update, and for a recurrent policy re-running the unrolled sequences for each would cost more
    than the products themselves."""
    params = [p for p in policy.parameters() if p.requires_grad]
    dist = policy.distribution(obs, segments)
    kl = kl_divergence(_detached(dist), dist).mean()  # π_old = π_θ in value, but held fixed
    grad_kl = flat_grad(kl, params, create_graph=True)

    def product(v: torch.Tensor) -> torch.Tensor:
        return flat_grad(grad_kl.dot(v), params, retain_graph=True) + damping * v

    return product


def fisher_vector_product(policy: Policy, obs: torch.Tensor, v: torch.Tensor, damping: float,
                          segments: Segments | None = None) -> torch.Tensor:
    """(F + damping·I) v for one vector ``v`` (:func:`fisher_product`)."""
    return fisher_product(policy, obs, damping, segments)(v)


def _detached(dist: Distribution) -> Distribution:
    if isinstance(dist, Independent):
        base = dist.base_dist
        return Independent(Normal(base.loc.detach(), base.scale.detach()), dist.reinterpreted_batch_ndims)
    if isinstance(dist, Categorical):
        return Categorical(logits=dist.logits.detach())
    raise TypeError(f"unsupported distribution {type(dist).__name__}")


@dataclass
class TRPOStats:
    kl: float
    entropy: float
    surrogate_gain: float
    expected_gain: float
    line_search_steps: int
    accepted: bool


def trpo_step(policy: Policy, obs: torch.Tensor, actions: torch.Tensor, advantages: torch.Tensor,
              max_kl: float, cg_iters: int, cg_damping: float, entropy_coef: float = 0.0,
              line_search_steps: int = 10, backtrack: float = 0.5, segments: Segments | None = None
              ) -> TRPOStats:
    params = [p for p in policy.parameters() if p.requires_grad]

    def pi() -> Distribution:
        return policy.distribution(obs, segments)

    with torch.no_grad():
        old_dist = pi()
        old_logp = old_dist.log_prob(actions)
    old_dist = _detached(old_dist)

    def surrogate(dist: Distribution | None = None) -> torch.Tensor:
        dist = pi() if dist is None else dist
        ratio = torch.exp(dist.log_prob(actions) - old_logp)
        return (ratio * advantages).mean() + entropy_coef * dist.entropy().mean()

    loss_old = surrogate()
    g = flat_grad(loss_old, params)
    loss_old = loss_old.item()
    if not torch.isfinite(g).all():
        raise TrainingDiverged("TRPO: policy gradient is not finite (NaN/inf in advantages or log-probs)")
    if g.abs().max() == 0:  # nothing to improve (e.g. all advantages 0)
        return TRPOStats(0.0, old_dist.entropy().mean().item(), 0.0, 0.0, 0, False)

    fisher = fisher_product(policy, obs, cg_damping, segments)
    x = conjugate_gradient(fisher, g, cg_iters)
    xFx = x.dot(fisher(x))
    del fisher  # its graph is not needed in the line search
    beta = torch.sqrt(2.0 * max_kl / xFx.clamp_min(1e-12))  # ½ (βx)ᵀF(βx) = δ
    full_step = beta * x
    expected = g.dot(full_step).item()

    theta_old = flat_params(params)
    with torch.no_grad():
        for k in range(line_search_steps):
            frac = backtrack ** k
            set_flat_params(params, theta_old + frac * full_step)
            dist = pi()  # one pass of the (unrolled) policy serves the surrogate, the KL and the entropy
            gain = surrogate(dist).item() - loss_old
            kl = kl_divergence(old_dist, dist).mean().item()
            if np.isfinite(gain) and np.isfinite(kl) and kl <= max_kl and gain > 0:
                return TRPOStats(kl, dist.entropy().mean().item(), gain, expected * frac, k + 1, True)
        set_flat_params(params, theta_old)  # no acceptable step: keep π_old
    return TRPOStats(0.0, old_dist.entropy().mean().item(), 0.0, expected, line_search_steps, False)


def fit_value(value: ValueNet, optimizer: torch.optim.Optimizer, obs_normalized: torch.Tensor,
              returns: torch.Tensor, epochs: int, minibatch: int, generator: torch.Generator) -> float:
    """Regress V_φ(s) on the GAE returns: minimise E[(V_φ(s) − R̂)²] with minibatch Adam."""
    n = obs_normalized.shape[0]
    losses = []
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        for start in range(0, n, minibatch):
            idx = order[start:start + minibatch]
            loss = (value(obs_normalized[idx]) - returns[idx]).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
    return float(np.mean(losses))
