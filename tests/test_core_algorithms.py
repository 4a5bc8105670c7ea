"""Correctness of the core's maths: GAE, conjugate gradient, Fisher-vector products, TRPO's KL bound,
weight clipping, the gradient penalty and the reward transforms."""

from __future__ import annotations

import core_fixtures  # noqa: F401  (one torch thread per test worker)
import numpy as np
import pytest
import torch
from torch.distributions import kl_divergence

from ngsim_gail.core.config import Config, ConfigError
from ngsim_gail.core.discriminators import Discriminator
from ngsim_gail.core.gae import compute_gae
from ngsim_gail.core.plot import curve_label
from ngsim_gail.core.policies import CategoricalMLPPolicy, GaussianMLPPolicy, RunningMeanStd
from ngsim_gail.core.trpo import (
    conjugate_gradient,
    fisher_vector_product,
    flat_grad,
    flat_params,
    set_flat_params,
    trpo_step,
)


@pytest.fixture(autouse=True)
def _seeded():
    torch.manual_seed(0)  # results must not depend on which tests ran before in this worker


def test_gae_matches_hand_computation_with_termination_and_truncation():
    g, lam = 0.9, 0.8
    # One env, 5 steps: episode A = steps 0-1 ends by termination at step 1; episode B = steps 2-3 is
    # truncated (time limit) at step 3, whose final observation is worth 10; step 4 is cut by the batch end.
    r = np.array([[1.0], [2.0], [3.0], [4.0], [5.0]])
    v = np.array([[0.5], [1.5], [2.5], [3.5], [4.5]])
    nv = np.array([[1.5], [99.0], [3.5], [10.0], [7.0]])  # 99: V of a terminal state must be ignored
    term = np.array([[False], [True], [False], [False], [False]])
    trunc = np.array([[False], [False], [False], [True], [True]])
    adv, ret = compute_gae(r, v, nv, term, trunc, g, lam)
    d0 = 1 + g * 1.5 - 0.5
    d1 = 2 - 1.5                      # terminated: no bootstrap
    d2 = 3 + g * 3.5 - 2.5
    d3 = 4 + g * 10.0 - 3.5           # truncated: bootstrap with V(final obs)
    d4 = 5 + g * 7.0 - 4.5            # batch cut: bootstrap
    expected = np.array([d0 + g * lam * d1, d1, d2 + g * lam * d3, d3, d4])
    np.testing.assert_allclose(adv[:, 0], expected)
    np.testing.assert_allclose(ret, adv + v)


def test_gae_runs_per_env_column_independently():
    rng = np.random.default_rng(0)
    r, v, nv = rng.normal(size=(3, 6, 2))
    term = np.zeros((6, 2), bool)
    trunc = np.zeros((6, 2), bool)
    trunc[-1] = True
    adv, _ = compute_gae(r, v, nv, term, trunc, 0.99, 0.95)
    adv0, _ = compute_gae(r[:, :1], v[:, :1], nv[:, :1], term[:, :1], trunc[:, :1], 0.99, 0.95)
    np.testing.assert_allclose(adv[:, :1], adv0)


def test_conjugate_gradient_solves_random_spd_system():
    gen = torch.Generator().manual_seed(0)
    M = torch.randn(20, 20, generator=gen, dtype=torch.float64)
    A = M @ M.T + 0.5 * torch.eye(20, dtype=torch.float64)
    b = torch.randn(20, generator=gen, dtype=torch.float64)
    x = conjugate_gradient(lambda p: A @ p, b, iters=60, residual_tol=1e-20)
    torch.testing.assert_close(x, torch.linalg.solve(A, b), rtol=1e-6, atol=1e-8)


def _tiny_obs(n=7, d=3, seed=0):
    return torch.randn(n, d, generator=torch.Generator().manual_seed(seed))


def test_fisher_vector_product_equals_explicit_fisher_for_softmax_policy():
    torch.manual_seed(1)
    policy = CategoricalMLPPolicy(3, 3, hidden=(4,))
    obs = _tiny_obs()
    params = list(policy.parameters())
    n = sum(p.numel() for p in params)
    # Explicit Fisher F = E_s Σ_a π(a|s) ∇log π(a|s) ∇log π(a|s)ᵀ, by enumerating the actions.
    F = torch.zeros(n, n)
    for s in obs:
        dist = policy.distribution(s[None])
        for a in range(3):
            glog = flat_grad(dist.log_prob(torch.tensor([a])).sum(), params, retain_graph=True)
            F += dist.probs[0, a].detach() * torch.outer(glog, glog)
    F /= len(obs)
    v = torch.randn(n, generator=torch.Generator().manual_seed(2))
    fvp = fisher_vector_product(policy, obs, v, damping=0.1)
    torch.testing.assert_close(fvp, F @ v + 0.1 * v, rtol=1e-4, atol=1e-6)


def test_fisher_vector_product_equals_kl_hessian_for_gaussian_policy():
    torch.manual_seed(3)
    policy = GaussianMLPPolicy(3, 2, hidden=(4,), init_log_std=-0.3)
    obs = _tiny_obs(seed=4)
    params = list(policy.parameters())
    theta0 = flat_params(params).clone()
    with torch.no_grad():
        old = policy.distribution(obs)
        old_loc, old_scale = old.base_dist.loc.clone(), old.base_dist.scale.clone()

    def mean_kl(theta):
        from torch.func import functional_call
        shapes, i, named = [p.shape for p in params], 0, {}
        for (name, _), shape in zip(policy.named_parameters(), shapes):
            k = int(np.prod(shape))
            named[name] = theta[i:i + k].view(shape)
            i += k
        mu = functional_call(policy.mean_net, {k[len("mean_net."):]: w for k, w in named.items()
                                               if k.startswith("mean_net.")}, (policy.normalize(obs),))
        std = named["log_std"].exp().expand_as(mu)
        new = torch.distributions.Independent(torch.distributions.Normal(mu, std), 1)
        oldd = torch.distributions.Independent(torch.distributions.Normal(old_loc, old_scale), 1)
        return kl_divergence(oldd, new).mean()

    H = torch.autograd.functional.hessian(mean_kl, theta0)
    v = torch.randn(theta0.numel(), generator=torch.Generator().manual_seed(5))
    fvp = fisher_vector_product(policy, obs, v, damping=0.0)
    torch.testing.assert_close(fvp, H @ v, rtol=1e-4, atol=1e-6)


def test_trpo_step_improves_surrogate_within_kl_bound():
    torch.manual_seed(0)
    policy = GaussianMLPPolicy(4, 2, hidden=(16, 16))
    obs = torch.randn(512, 4)
    with torch.no_grad():
        old = policy.distribution(obs)
        actions = old.sample()
    adv = actions[:, 0] - actions[:, 1]  # reward actions pushing a0 up and a1 down
    adv = (adv - adv.mean()) / adv.std()
    before = flat_params(list(policy.parameters())).clone()
    stats = trpo_step(policy, obs, actions, adv, max_kl=0.01, cg_iters=10, cg_damping=0.1)
    with torch.no_grad():
        kl = kl_divergence(old, policy.distribution(obs)).mean().item()
        shift = (policy.distribution(obs).mean - old.mean).mean(0)
    assert stats.accepted and stats.surrogate_gain > 0
    assert 0 < kl <= 0.01 and kl == pytest.approx(stats.kl, rel=1e-5)
    assert kl > 0.002  # the step is scaled up to the bound, not a timid one
    assert shift[0] > 0 > shift[1]
    assert not torch.equal(before, flat_params(list(policy.parameters())))


def test_trpo_step_rejects_every_step_when_none_improves():
    torch.manual_seed(0)
    policy = CategoricalMLPPolicy(4, 3, hidden=(8,))
    obs = torch.randn(256, 4)
    actions = policy.distribution(obs).sample()
    before = flat_params(list(policy.parameters())).clone()
    # A KL bound so small that floating point cannot meet it with a positive gain: nothing is accepted.
    stats = trpo_step(policy, obs, actions, torch.randn(256), max_kl=1e-30, cg_iters=10, cg_damping=0.1,
                      line_search_steps=3)
    assert not stats.accepted
    assert torch.equal(before, flat_params(list(policy.parameters())))


def test_entropy_bonus_raises_entropy_when_advantages_are_zero():
    torch.manual_seed(0)
    policy = GaussianMLPPolicy(3, 2, hidden=(8,))
    obs = torch.randn(256, 3)
    actions = policy.distribution(obs).sample()
    h0 = policy.distribution(obs).entropy().mean().item()
    stats = trpo_step(policy, obs, actions, torch.zeros(256), max_kl=0.01, cg_iters=10, cg_damping=0.1,
                      entropy_coef=0.1)
    assert stats.accepted and stats.entropy > h0


def _disc(algo, expert_x, obs_dim=None, **kw):
    args = dict(hidden=(16, 16), lr=0.05, optimizer="rmsprop", steps=20, minibatch=0, weight_clip=0.01,
                gp_lambda=10.0, entropy_coef=0.0, reward_transform="standardised")
    args.update(kw)
    obs_dim = expert_x.shape[1] - 1 if obs_dim is None else obs_dim
    return Discriminator(algo, obs_dim, expert_x.shape[1], expert_x.numpy(), **args)


def test_weight_clipping_keeps_every_critic_weight_within_c():
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(256, 5) + 2.0, torch.randn(256, 5)
    clipped = _disc("wgail", expert)
    clipped.update(expert, policy, gen)
    weights = torch.cat([p.detach().reshape(-1) for p in clipped.net.parameters()])
    assert weights.abs().max() <= 0.01 + 1e-9
    assert (weights.abs() > 0.0099).float().mean() > 0.1  # clipping is active, not vacuous
    unclipped = _disc("wgail-gp", expert)
    unclipped.update(expert, policy, gen)
    assert max(p.detach().abs().max() for p in unclipped.net.parameters()) > 0.01


def test_gradient_penalty_is_squared_distance_of_gradient_norm_from_one():
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(64, 3) * 3 + 1, torch.randn(64, 3)
    critic = _disc("wgail-gp", expert, hidden=())  # f(x) = w·standardise(x) + b: ∇ is w everywhere
    w = critic.net[0].weight.detach()[0]
    gp = critic.gradient_penalty(expert, policy, gen)
    assert gp.item() == pytest.approx((w.norm().item() - 1.0) ** 2, rel=1e-5)
    # Minimising the penalty alone (identical data: no Wasserstein signal) drives ‖∇f‖ to 1.
    critic = _disc("wgail-gp", expert, hidden=(16,), optimizer="adam", lr=0.01, steps=300)
    critic.update(expert, expert, gen)
    assert critic.gradient_penalty(expert, policy, gen).item() < 0.01


def test_gail_discriminator_learns_to_separate_and_rewards_are_positive():
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(512, 4) + 1.5, torch.randn(512, 4)
    d = _disc("gail", expert, optimizer="adam", lr=0.01, steps=100, gp_lambda=0.0,
              reward_transform="neg_log_one_minus_d")
    stats = d.update(expert, policy, gen)
    assert stats.expert_accuracy > 0.8 and stats.policy_accuracy > 0.8
    (r_policy, _), (r_expert, _) = d.reward(policy), d.reward(expert)
    assert (r_policy > 0).all()  # −log(1 − D) > 0: GAIL's known survival bonus
    with torch.no_grad():
        np.testing.assert_allclose(r_policy, -np.log(1 - torch.sigmoid(d(policy)).double().numpy()),
                                   rtol=1e-4)
    assert r_expert.mean() > r_policy.mean()


def test_gail_gradient_penalty_keeps_the_logit_from_saturating_on_separable_data():
    # Far-apart data: plain GAIL drives its logits to large magnitudes (−log(1 − D) flattens to 0 on
    # the policy's side); with the penalty the logit's slope stays near 1 and the scores stay graded.
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(512, 4) + 4.0, torch.randn(512, 4)
    kw = dict(optimizer="adam", lr=0.01, steps=300, reward_transform="neg_log_one_minus_d")
    plain, penalised = _disc("gail", expert, gp_lambda=0.0, **kw), _disc("gail", expert, gp_lambda=10.0, **kw)
    assert plain.update(expert, policy, gen).grad_penalty == 0.0
    stats = penalised.update(expert, policy, gen)
    assert stats.grad_penalty > 0 and stats.expert_accuracy > 0.9 and stats.policy_accuracy > 0.9
    assert penalised.gradient_penalty(expert, policy, gen).item() < 0.1
    with torch.no_grad():
        gap_plain = (plain(expert).mean() - plain(policy).mean()).item()
        gap_penalised = (penalised(expert).mean() - penalised(policy).mean()).item()
    assert gap_penalised < 0.5 * gap_plain


def test_logit_reward_keeps_its_slope_where_minus_log_one_minus_d_flattens():
    # A saturated D: the policy's samples all score −log(1 − D) ≈ 0, but their logits still differ.
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(512, 4) + 4.0, torch.randn(512, 4)
    d = _disc("gail", expert, optimizer="adam", lr=0.01, steps=300, gp_lambda=0.0, reward_transform="logit")
    d.update(expert, policy, gen)
    r, _ = d.reward(policy)
    with torch.no_grad():
        f = d(policy).double().numpy()
    np.testing.assert_allclose(r, (f - f.mean()) / (f.std(ddof=1) + 1e-8), rtol=1e-4, atol=1e-6)
    closer = policy + 1.0  # a step towards the expert earns more
    r_both, _ = d.reward(torch.cat([policy, closer]))
    assert r_both[512:].mean() > r_both[:512].mean()
    assert Config(algo="gail", reward="logit").use_absorbing
    with pytest.raises(ConfigError, match="needs GAIL's probability"):
        Config(algo="wgail-gp", reward="logit")


def test_gradient_penalty_weights_follow_the_algo():
    assert Config(algo="gail").disc_gp_lambda == 0.0
    assert Config(algo="gail", gail_gp_lambda=10.0).disc_gp_lambda == 10.0
    assert Config(algo="wgail-gp", gp_lambda=5.0, gail_gp_lambda=1.0).disc_gp_lambda == 5.0
    assert Config(algo="wgail", gail_gp_lambda=1.0).disc_gp_lambda == 0.0
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="gail_gp_lambda must be a finite number >= 0"):
            Config(algo="gail", gail_gp_lambda=bad)


def test_preset_gail_gp_trains_gails_discriminator_like_the_wgail_gp_critic():
    cfg = Config.for_algo("gail", "gail-gp")
    critic = Config.for_algo("wgail-gp")
    assert cfg.algo == "gail" and cfg.reward_transform == "neg_log_one_minus_d" and not cfg.use_absorbing
    assert (cfg.disc_steps, cfg.disc_minibatch, cfg.disc_gp_lambda) == (critic.disc_steps, critic.disc_minibatch,
                                                                        critic.disc_gp_lambda) == (25, 512, 10.0)
    assert curve_label(cfg.to_dict()) == "gail, gp on D" and curve_label(Config.for_algo("gail").to_dict()) == "gail"
    assert curve_label({**critic.to_dict(), "policy": "gru"}) == "wgail-gp, GRU"


def test_standardised_critic_reward_has_zero_mean_over_policy_samples_whatever_the_offset():
    gen = torch.Generator().manual_seed(0)
    expert, policy = torch.randn(256, 4) + 1.0, torch.randn(256, 4)
    d = _disc("wgail-gp", expert, optimizer="adam", lr=1e-3, steps=300)
    d.update(expert, policy, gen)
    r, _ = d.reward(policy)
    with torch.no_grad():
        d.net[-1].bias += 123.0  # a critic's offset is arbitrary; the reward must not see it
    r_shifted, _ = d.reward(policy)
    assert abs(r.mean()) < 1e-9 and r.std() == pytest.approx(1.0, rel=1e-2)
    np.testing.assert_allclose(r, r_shifted, atol=1e-4)  # float32 critic
    _, r_expert = d.reward(policy, expert)  # expert pairs scored with the policy batch's statistics
    assert r_expert.mean() > 0  # the order is kept: expert-like pairs earn more


def test_absorbing_state_of_a_termination_the_expert_never_makes_is_rewarded_below_average():
    gen = torch.Generator().manual_seed(0)
    # Columns: 2 state features, 1 action, the absorbing indicator. Expert pairs never end; the policy's
    # episodes end in states far from the expert's (s = 3) and their absorbing samples carry indicator 1.
    expert = torch.cat([torch.randn(512, 3) * 0.5, torch.zeros(512, 1)], 1)
    policy = torch.cat([torch.randn(512, 3) + 1.0, torch.zeros(512, 1)], 1)
    d = _disc("wgail-gp", expert, obs_dim=2, optimizer="adam", lr=1e-3, steps=400, minibatch=256)
    x_abs = d.absorbing_inputs(policy[:32], final_obs=torch.full((32, 2), 3.0))
    assert (x_abs[:, :2] == 3).all() and torch.equal(x_abs[:, 2], policy[:32, 2])
    assert (d.standardize(x_abs)[:, -1] == d.input_clip).all()  # as far out as inputs go
    d.update(expert, torch.cat([policy, x_abs]), gen)
    r, r_abs = d.reward(policy, x_abs)
    assert r_abs.shape == (32,) and (r_abs < r.mean()).all()


def test_running_mean_std_matches_batch_statistics():
    x = np.random.default_rng(0).normal(3.0, 2.0, size=(1000, 2))
    rms = RunningMeanStd((2,))
    for chunk in np.array_split(x, 7):
        rms.update(chunk)
    np.testing.assert_allclose(rms.mean.numpy(), x.mean(0), rtol=1e-6)
    np.testing.assert_allclose(rms.var.numpy(), x.var(0), rtol=1e-5)


def test_set_flat_params_round_trip():
    policy = GaussianMLPPolicy(3, 1, hidden=(4,))
    params = list(policy.parameters())
    theta = flat_params(params) + 1.0
    set_flat_params(params, theta)
    torch.testing.assert_close(flat_params(params), theta)
