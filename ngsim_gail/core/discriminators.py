"""Discriminators / critics over state-action pairs x = (s, a) (thesis §3.5.2-3.5.4).

All three share a 100-100 tanh net f_w(x) on inputs standardised with the *expert data's* mean and std
(Ho & Ermon), and differ in loss, optimiser and Lipschitz control:

* ``gail``:     D(x) = σ(f(x)) is the probability that x is the expert's (expert labelled 1).
                Loss  −E_E[log D] − E_π[log(1 − D)], Adam.
* ``wgail``:    Wasserstein critic, loss E_π[f] − E_E[f] (eq. 3.35), RMSProp, weights clipped to ±c
                after every step (algorithm 6), n_critic steps per iteration.
* ``wgail-gp``: the same loss plus λ·E_x̂[(‖∇_x̂ f(x̂)‖₂ − 1)²] on x̂ = εx_E + (1−ε)x_π, ε ~ U[0, 1]
                (eq. 3.36, Gulrajani et al.), gradients taken in the standardised input space.
                GAIL takes the same penalty on its logit f when ``gp_lambda`` > 0 (Kostrikov et al.
                2019's discriminator; ``Config.gail_gp_lambda``, off by default).

Critic-to-reward transforms (``Config.reward``):

* ``neg_log_one_minus_d`` (GAIL's): r = −log(1 − D(x)) = softplus(f(x)) > 0. Always positive, so every
  extra step alive earns reward: a *survival bonus* (termination bias). It is Ho & Ermon's choice and
  harmless on envs that terminate only on failure, but it is biased where episodes end on success.
* ``standardised`` (default for the Wasserstein critics): r = (s(x) − mean_π s) / std_π s over the current
  batch's policy samples, with s = f for critics and s = −log(1 − D) for gail. A critic's raw output
  has an arbitrary offset (the loss is invariant to f + b), which would act as a bonus (b > 0) or a
  penalty (b < 0) for every step survived; centring on the policy's own samples removes it, and the
  unit std keeps the reward scale fixed while the critic's scale drifts.
* ``logit`` (gail only): s = f = log D − log(1 − D), standardised the same way. Where D separates the
  policy's samples from the expert's, −log(1 − D) ≈ D is near 0 on all of them and the reward loses its
  slope; the logit keeps it (r = f is the reverse-KL reward of Fu et al.'s AIRL).

Termination (absorbing states, Kostrikov et al. 2019, "DAC"). Centring alone does not make termination
neutral: a policy's last steps before a fall look least expert-like, so their rewards are negative and
ending the episode early *avoids* them (docs/core.md shows it on CartPole). So the
end of a terminated episode is an explicit input: every x carries an indicator column, 0 for real pairs
and B for the *absorbing state* that follows a termination, x_abs = (s_final, a_t, B): the state the
episode ended in (a fall, a crash), the action that led there, and the flag. B is the input clip (10 in
standardised units), so x_abs lies as far from every real pair as the inputs allow: a Lipschitz critic
(clipped or penalised) can only score x_abs very differently from real pairs if it is far from them
(docs/core.md has what B = 1 did on Hopper). The discriminator is trained on one x_abs per terminated
episode on each side (the expert's terminated episodes, with their last recorded pair; the policy's
terminations in the batch), and its reward r_abs goes through the same transform. The trainer then
bootstraps each terminated step with the value of staying absorbed there forever,
V_abs = r_abs / (1 − γ), instead of 0. Termination is thus worth exactly what the discriminator
thinks of ending there: if the expert never ends that way (a fall, a collision), r_abs is low and
termination is penalised; if the expert's episodes end so too, it is not. No constant
bonus or penalty is added anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ngsim_gail.core.divergence import TrainingDiverged
from ngsim_gail.core.policies import log_inputs, mlp


@dataclass
class DiscStats:
    loss: float
    """GAIL: the logistic loss. Critics: the critic loss (incl. penalty)."""
    wasserstein: float
    """E_E[f] − E_π[f] on the last step's samples (critics); for gail the mean logit gap."""
    expert_accuracy: float
    policy_accuracy: float
    grad_penalty: float = 0.0


class Discriminator(nn.Module):
    def __init__(self, algo: str, obs_dim: int, input_dim: int, expert_inputs: np.ndarray, hidden: tuple[int, ...],
                 lr: float, optimizer: str, steps: int, minibatch: int, weight_clip: float,
                 gp_lambda: float, entropy_coef: float, reward_transform: str, input_clip: float = 10.0,
                 log_index: tuple[int, ...] = ()):
        super().__init__()
        if algo not in ("gail", "wgail", "wgail-gp"):
            raise ValueError(f"no discriminator for algo {algo!r}")
        if reward_transform in ("neg_log_one_minus_d", "logit") and algo != "gail":
            raise ValueError(f"reward {reward_transform!r} needs a probability: only algo 'gail' has one")
        self.algo = algo
        self.obs_dim = obs_dim
        self.input_clip = input_clip
        self.steps = steps
        self.minibatch = minibatch
        self.weight_clip = weight_clip
        self.gp_lambda = gp_lambda
        self.entropy_coef = entropy_coef
        self.reward_transform = reward_transform
        self.log_index = tuple(int(i) for i in log_index)  # observation columns seen as their log, as the policy
        expert_inputs = log_inputs(torch.as_tensor(expert_inputs), self.log_index).numpy()
        mean = expert_inputs.mean(0)
        std = expert_inputs.std(0)
        std = np.where(std < 1e-6, 1.0, std)  # constant features: leave unscaled rather than divide by 0
        self.register_buffer("input_mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("input_std", torch.as_tensor(std, dtype=torch.float32))
        self.net = mlp([input_dim, *hidden, 1], out_gain=1.0)
        if algo == "wgail":
            self.clip_weights()
        params = self.net.parameters()
        self.optimizer = (torch.optim.Adam(params, lr=lr) if optimizer == "adam"
                          else torch.optim.RMSprop(params, lr=lr))

    def absorbing_inputs(self, x_last: torch.Tensor, final_obs: torch.Tensor | None = None) -> torch.Tensor:
        """x_abs for terminated episodes from their last pairs ``x_last`` = (s_t, a_t, 0): the state
        becomes the final one (when known) and the indicator ``input_clip``, as far out as any input."""
        x = x_last.clone()
        if final_obs is not None:
            x[:, :self.obs_dim] = final_obs.reshape(len(x), self.obs_dim)
        x[:, -1] = self.input_clip * self.input_std[-1] + self.input_mean[-1]  # standardised: +input_clip
        return x

    def standardize(self, x: torch.Tensor) -> torch.Tensor:
        # Clipped like the policy's inputs: far-off policy states must not dominate the critic's loss.
        x = log_inputs(x, self.log_index)
        return ((x - self.input_mean) / self.input_std).clamp(-self.input_clip, self.input_clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """f(x): GAIL's logit of D, or the critic's value, for raw (unstandardised) inputs."""
        return self.net(self.standardize(x)).squeeze(-1)

    @torch.no_grad()
    def clip_weights(self) -> None:
        for p in self.net.parameters():
            p.clamp_(-self.weight_clip, self.weight_clip)

    def gradient_penalty(self, x_expert: torch.Tensor, x_policy: torch.Tensor,
                         generator: torch.Generator) -> torch.Tensor:
        """E_x̂[(‖∇_x̂ f(x̂)‖₂ − 1)²] on random interpolates of standardised expert and policy inputs."""
        z_e, z_p = self.standardize(x_expert), self.standardize(x_policy)
        eps = torch.rand(z_e.shape[0], 1, generator=generator)
        z_hat = (eps * z_e + (1 - eps) * z_p).requires_grad_(True)
        out = self.net(z_hat).sum()
        (grad,) = torch.autograd.grad(out, z_hat, create_graph=True)
        return (grad.norm(2, dim=1) - 1).pow(2).mean()

    def loss(self, x_expert: torch.Tensor, x_policy: torch.Tensor, generator: torch.Generator
             ) -> tuple[torch.Tensor, DiscStats]:
        f_e, f_p = self(x_expert), self(x_policy)
        gp = torch.zeros(())
        if self.algo == "gail":
            # −E_E[log σ(f)] − E_π[log(1 − σ(f))], written with logits for numerical stability.
            loss = (F.binary_cross_entropy_with_logits(f_e, torch.ones_like(f_e))
                    + F.binary_cross_entropy_with_logits(f_p, torch.zeros_like(f_p)))
            if self.entropy_coef:
                logits = torch.cat([f_e, f_p])
                bernoulli_entropy = (F.softplus(logits) - logits * torch.sigmoid(logits)).mean()
                loss = loss - self.entropy_coef * bernoulli_entropy
            acc_e, acc_p = (f_e > 0).float().mean().item(), (f_p < 0).float().mean().item()
        else:
            loss = f_p.mean() - f_e.mean()  # minimising drives f up on expert, down on policy samples
            threshold = 0.5 * (f_e.mean() + f_p.mean())
            acc_e = (f_e > threshold).float().mean().item()
            acc_p = (f_p < threshold).float().mean().item()
        if self.algo == "wgail-gp" or (self.algo == "gail" and self.gp_lambda):  # WGAIL's critic is clipped
            gp = self.gradient_penalty(x_expert, x_policy, generator)
            loss = loss + self.gp_lambda * gp
        stats = DiscStats(loss.item(), (f_e.mean() - f_p.mean()).item(), acc_e, acc_p, gp.item())
        return loss, stats

    def update(self, x_expert: torch.Tensor, x_policy: torch.Tensor, generator: torch.Generator) -> DiscStats:
        """``steps`` gradient steps on minibatches drawn from both sets (the same size from each)."""
        n = self.minibatch or min(len(x_expert), len(x_policy))
        n = min(n, len(x_expert), len(x_policy))
        for _ in range(self.steps):
            i_e = torch.randperm(len(x_expert), generator=generator)[:n]
            i_p = torch.randperm(len(x_policy), generator=generator)[:n]
            loss, stats = self.loss(x_expert[i_e], x_policy[i_p], generator)
            if not torch.isfinite(loss):
                raise TrainingDiverged(f"{self.algo} discriminator loss is {loss.item()}")
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            if self.algo == "wgail":
                self.clip_weights()
        return stats

    @torch.no_grad()
    def reward(self, x_policy: torch.Tensor, x_absorbing: torch.Tensor | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Per-step rewards for the policy batch ``x_policy``, and r_abs for each row of ``x_absorbing``."""
        x_absorbing = x_policy[:0] if x_absorbing is None else x_absorbing
        f = self(torch.cat([x_policy, x_absorbing])).double()
        gail_score = self.algo == "gail" and self.reward_transform != "logit"
        score = F.softplus(f) if gail_score else f  # gail: −log(1 − σ(f)) = softplus(f)
        n = len(x_policy)
        if self.reward_transform in ("standardised", "logit"):  # statistics of the real policy pairs only
            score = (score - score[:n].mean()) / (score[:n].std() + 1e-8)
        return score[:n].numpy(), score[n:].numpy()
