"""The GRU policy: its unrolled GRU against PyTorch's, sequences over batch cuts, and TRPO's KL,
Fisher-vector product and conjugate gradient exact (against the MLP they reduce to, and against
autograd's Hessian); training, exact resume and bad input on real Pendulum."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from core_fixtures import small_config
from torch import nn
from torch.distributions import kl_divergence

from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.config import ConfigError
from ngsim_gail.core.multiagent import AgentSampler, make_agent_workers
from ngsim_gail.core.policies import GaussianGRUPolicy, GaussianMLPPolicy, load_policy
from ngsim_gail.core.rollout import Sampler, make_vector_env
from ngsim_gail.core.sequences import episode_segments, segments_of
from ngsim_gail.core.trainer import METRICS_COLUMNS, Trainer
from ngsim_gail.core.trpo import conjugate_gradient, fisher_vector_product, flat_grad, trpo_step


def quiet(_msg: str) -> None:
    pass


def _gru(obs_dim=3, act_dim=2, hidden=5, seed=0) -> GaussianGRUPolicy:
    torch.manual_seed(seed)
    policy = GaussianGRUPolicy(obs_dim, act_dim, hidden)
    with torch.no_grad():  # a mean head large enough for the FVP to see every weight
        policy.mean_head[0].weight.normal_(0, 1.0)
        policy.log_std.copy_(torch.linspace(-0.5, 0.3, act_dim))
    return policy


def test_unrolled_gru_equals_pytorchs_gru_and_resets_at_segment_starts():
    policy = _gru()
    ref = nn.GRU(3, 5)
    ref.load_state_dict({"weight_ih_l0": policy.gru.weight_ih, "weight_hh_l0": policy.gru.weight_hh,
                         "bias_ih_l0": policy.gru.bias_ih, "bias_hh_l0": policy.gru.bias_hh})
    x = torch.randn(7, 4, 3)
    h0 = torch.randn(4, 5)
    torch.testing.assert_close(policy._unroll(x, h0), ref(x, h0[None])[0], rtol=1e-5, atol=1e-6)

    # (T=6, N=2) rows, episodes starting at t=2 (column 0) and t=4 (column 1); column 1 carries h.
    obs = torch.randn(12, 3)
    starts = np.zeros((6, 2), bool)
    starts[2, 0] = starts[4, 1] = True
    carried = torch.randn(5)
    h0 = torch.zeros(4, 5)
    h0[2] = carried  # segments: col 0 [0:2], col 0 [2:6], col 1 [0:4], col 1 [4:6]
    mean = policy.distribution(obs, segments_of(starts, h0)).mean
    expected = torch.empty(12, 2)
    for n, pieces in ((0, [(0, 2, None), (2, 6, None)]), (1, [(0, 4, carried), (4, 6, None)])):
        for a, b, h in pieces:
            state = None if h is None else h[None]
            for t in range(a, b):
                dist, state = policy.step(obs[t * 2 + n][None], state)
                expected[t * 2 + n] = dist.mean[0]
    torch.testing.assert_close(mean, expected, rtol=1e-5, atol=1e-6)


def _mlp_twin(gru: GaussianGRUPolicy) -> GaussianMLPPolicy:
    """Make ``gru`` memoryless (zero recurrent weights, update gate shut: h' = tanh(W_in ŝ + b_in)) and
    return the one-hidden-layer MLP with the same weights; the recurrent weights are frozen."""
    H = gru.hidden_size
    with torch.no_grad():
        gru.gru.weight_hh.zero_()
        gru.gru.bias_hh.zero_()
        gru.gru.weight_ih[H:2 * H].zero_()
        gru.gru.bias_ih[H:2 * H].fill_(-1e4)  # z = σ(−1e4) = 0 exactly, and so is its derivative
    gru.gru.weight_hh.requires_grad_(False)
    gru.gru.bias_hh.requires_grad_(False)
    mlp = GaussianMLPPolicy(gru.obs_dim, gru.act_dim, (H,))
    with torch.no_grad():
        mlp.mean_net[0].weight.copy_(gru.gru.weight_ih[2 * H:])
        mlp.mean_net[0].bias.copy_(gru.gru.bias_ih[2 * H:])
        mlp.mean_net[2].load_state_dict(gru.mean_head[0].state_dict())
        mlp.log_std.copy_(gru.log_std)
    return mlp


def _parts(gru: GaussianGRUPolicy, flat: torch.Tensor) -> dict[str, torch.Tensor]:
    """A flat vector over the GRU's trainable parameters, as views named like the parameters."""
    out, i = {}, 0
    for name, p in gru.named_parameters():
        if p.requires_grad:
            out[name] = flat[i:i + p.numel()].view_as(p)
            i += p.numel()
    return out


def _shared(gru: GaussianGRUPolicy, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The coordinates of ``flat`` that the MLP twin has, in the MLP's order (log σ, W_in, b_in, head),
    and the rest (the r and z rows of W_ih and b_ih)."""
    p, H = _parts(gru, flat), gru.hidden_size
    shared = torch.cat([p["log_std"], p["gru.weight_ih"][2 * H:].reshape(-1), p["gru.bias_ih"][2 * H:],
                        p["mean_head.0.weight"].reshape(-1), p["mean_head.0.bias"]])
    return shared, torch.cat([p["gru.weight_ih"][:2 * H].reshape(-1), p["gru.bias_ih"][:2 * H]])


def _embed(gru: GaussianGRUPolicy, v: torch.Tensor, size: int) -> torch.Tensor:
    """The inverse of :func:`_shared`: the MLP-ordered ``v`` on the shared coordinates, 0 elsewhere."""
    flat = torch.zeros(size)
    p, H, D, A = _parts(gru, flat), gru.hidden_size, gru.obs_dim, gru.act_dim
    sizes = [A, H * D, H, A * H, A]
    log_std, w, b, hw, hb = torch.split(v, sizes)
    p["log_std"].copy_(log_std)
    p["gru.weight_ih"][2 * H:].copy_(w.view(H, D))
    p["gru.bias_ih"][2 * H:].copy_(b)
    p["mean_head.0.weight"].copy_(hw.view(A, H))
    p["mean_head.0.bias"].copy_(hb)
    return flat


def test_trpo_on_a_memoryless_gru_is_exactly_trpo_on_its_mlp():
    gru = _gru(obs_dim=4, act_dim=2, hidden=6)
    mlp = _mlp_twin(gru)
    rng = np.random.default_rng(0)
    starts = rng.random((40, 3)) < 0.1
    starts[0] = True
    segments = segments_of(starts, torch.randn(int(starts.sum()), 6))  # memoryless: h0 must not matter
    obs = torch.randn(120, 4) * 2
    actions = torch.randn(120, 2)
    adv = torch.randn(120)
    torch.testing.assert_close(gru.distribution(obs, segments).log_prob(actions),
                               mlp.distribution(obs).log_prob(actions), rtol=1e-5, atol=1e-5)

    gru_params = [p for p in gru.parameters() if p.requires_grad]
    mlp_params = list(mlp.parameters())
    g_gru = flat_grad(gru.distribution(obs, segments).log_prob(actions).mul(adv).mean(), gru_params)
    g_mlp = flat_grad(mlp.distribution(obs).log_prob(actions).mul(adv).mean(), mlp_params)
    g_shared, g_rest = _shared(gru, g_gru)
    torch.testing.assert_close(g_shared, g_mlp, rtol=1e-5, atol=1e-6)
    assert g_rest.abs().max() == 0

    v = torch.randn_like(g_mlp)
    v_gru = _embed(gru, v, g_gru.numel())
    torch.testing.assert_close(_shared(gru, v_gru)[0], v)
    fv_gru = fisher_vector_product(gru, obs, v_gru, 0.1, segments)
    fv_shared, fv_rest = _shared(gru, fv_gru)
    torch.testing.assert_close(fv_shared, fisher_vector_product(mlp, obs, v, 0.1), rtol=1e-4, atol=1e-6)
    assert fv_rest.abs().max() == 0

    x_gru = conjugate_gradient(lambda u: fisher_vector_product(gru, obs, u, 0.1, segments), g_gru, 10)
    x_mlp = conjugate_gradient(lambda u: fisher_vector_product(mlp, obs, u, 0.1), g_mlp, 10)
    torch.testing.assert_close(_shared(gru, x_gru)[0], x_mlp, rtol=1e-3, atol=1e-5)

    a = trpo_step(gru, obs, actions, adv, 0.01, 10, 0.1, segments=segments)
    b = trpo_step(mlp, obs, actions, adv, 0.01, 10, 0.1)
    assert a.accepted and b.accepted and a.line_search_steps == b.line_search_steps
    assert a.kl == pytest.approx(b.kl, rel=1e-3) and a.surrogate_gain == pytest.approx(b.surrogate_gain, rel=1e-3)
    torch.testing.assert_close(gru.distribution(obs, segments).mean, mlp.distribution(obs).mean,
                               rtol=1e-4, atol=1e-5)


def test_fisher_vector_product_and_conjugate_gradient_match_autograds_hessian_on_a_tiny_gru():
    policy = _gru(obs_dim=2, act_dim=1, hidden=2, seed=1)
    starts = np.zeros((6, 2), bool)
    starts[3, 0] = True
    segments = segments_of(starts, torch.randn(3, 2))
    obs = torch.randn(12, 2)
    names = [n for n, p in policy.named_parameters()]
    theta0 = torch.cat([p.detach().reshape(-1) for p in policy.parameters()])
    with torch.no_grad():
        old = policy.distribution(obs, segments)

    def mean_kl(flat: torch.Tensor) -> torch.Tensor:
        params, i = {}, 0
        for name, p in policy.named_parameters():
            params[name] = flat[i:i + p.numel()].view_as(p)
            i += p.numel()
        return kl_divergence(old, _call(policy, params, obs, segments)).mean()

    hessian = torch.autograd.functional.hessian(mean_kl, theta0)
    assert len(names) == 7 and hessian.shape == (theta0.numel(), theta0.numel())
    damping = 0.1
    for seed in range(3):
        v = torch.randn(theta0.numel(), generator=torch.Generator().manual_seed(seed))
        torch.testing.assert_close(fisher_vector_product(policy, obs, v, damping, segments),
                                   hessian @ v + damping * v, rtol=1e-4, atol=1e-6)
    b = torch.randn(theta0.numel(), generator=torch.Generator().manual_seed(9))
    x = conjugate_gradient(lambda u: fisher_vector_product(policy, obs, u, damping, segments), b,
                           iters=4 * theta0.numel(), residual_tol=1e-14)
    expected = torch.linalg.solve(hessian.double() + damping * torch.eye(len(b), dtype=torch.float64), b.double())
    torch.testing.assert_close(x.double(), expected, rtol=2e-3, atol=2e-4)


def _call(policy, params, obs, segments):
    """π of ``policy`` with its parameters replaced by ``params`` (functional, differentiable in them)."""
    class Forward(nn.Module):
        def __init__(self, inner):
            super().__init__()
            self.inner = inner

        def forward(self, o, s):
            return self.inner.distribution(o, s)
    return torch.func.functional_call(Forward(policy), {f"inner.{k}": v for k, v in params.items()}, (obs, segments))


def test_sampler_carries_the_state_over_batch_cuts_and_resets_it_at_episode_starts():
    envs = make_vector_env("Pendulum-v1", 2, env_kwargs={"max_episode_steps": 30})
    policy = GaussianGRUPolicy(3, 1, 4, action_low=np.array([-2.0]), action_high=np.array([2.0]))
    sampler = Sampler(envs)
    sampler.reset(0)
    first = sampler.collect(policy, 25)
    second = sampler.collect(policy, 25)   # episodes of 30 steps: cut at 25, they go on for 5 steps
    envs.close()
    assert first.segment_h0 is not None and np.all(first.segment_h0[[0, 1]] == 0)  # fresh envs
    assert np.array_equal(np.flatnonzero(second.segment_starts[:, 0]), [0, 5])
    # the carried state is where the first batch's unrolled GRU ended, each column's last row
    with torch.no_grad():
        seg = first.segments()
        hidden = policy._unroll(seg.pad(policy.normalize(torch.from_numpy(first.obs.reshape(50, 3)))), seg.h0)
        last = hidden[seg.mask.sum(0) - 1, torch.arange(hidden.shape[1])]
    torch.testing.assert_close(torch.from_numpy(second.segment_h0[0]), last[0])   # column 0, one segment
    torch.testing.assert_close(torch.from_numpy(second.segment_h0[2]), last[1])   # column 1, after col 0's two
    assert np.all(second.segment_h0[[1, 3]] == 0)   # the episodes starting at t = 5
    assert not policy._act_states


def test_act_keeps_a_state_per_key_until_reset():
    policy = _gru(obs_dim=3, act_dim=2, hidden=4)
    obs = np.random.default_rng(0).normal(size=(3, 3)).astype(np.float32)
    a0 = policy.act(obs, keys=["a", "b", "c"])
    a1 = policy.act(obs[:2], keys=["a", "b"])            # a second step: the state moved on
    assert not np.allclose(a0[:2], a1)
    a2 = policy.act(obs[2:], keys=["x"])                 # a new key starts from zero
    np.testing.assert_allclose(a2, a0[2:], rtol=1e-6)
    policy.reset_state()
    np.testing.assert_allclose(policy.act(obs, keys=["a", "b", "c"]), a0, rtol=1e-6)
    with pytest.raises(ValueError, match="sequence layout"):
        policy.distribution(torch.from_numpy(obs))


def test_episode_segments_cover_stored_episodes_from_the_zero_state():
    seg = episode_segments(np.array([2, 3, 1]), 4)
    assert seg.index.tolist() == [[0, 2, 5], [1, 3, 0], [0, 4, 0]]
    assert seg.h0.abs().sum() == 0
    sub, rows = seg.subset(np.array([1, 2]))
    assert rows.tolist() == [2, 5, 3, 4] and sub.mask.sum() == 4


def test_gru_trains_on_pendulum_and_resumes_exactly(tmp_path):
    cfg = small_config(env_id="Pendulum-v1", policy="gru", gru_hidden=8, steps_per_iteration=400,
                       total_env_steps=400 * 4)
    Trainer(cfg, tmp_path / "full", log=quiet).train()
    Trainer(cfg.replace(total_env_steps=800), tmp_path / "part", log=quiet).train()
    Trainer.resume(tmp_path / "part", cfg, log=quiet).train()
    a, b = load_checkpoint(tmp_path / "full" / "checkpoint.pt"), load_checkpoint(tmp_path / "part" / "checkpoint.pt")
    assert a["policy_spec"]["kind"] == "gaussian_gru" and a["iteration"] == b["iteration"] == 4
    for name in a["policy"]:
        torch.testing.assert_close(a["policy"][name], b["policy"][name], rtol=0, atol=0, msg=name)
    cols = [c for c in METRICS_COLUMNS if c not in ("wall_time_s", "sampling_s", "learning_s")]
    full = pd.read_csv(tmp_path / "full" / "metrics.csv")
    pd.testing.assert_frame_equal(full[cols], pd.read_csv(tmp_path / "part" / "metrics.csv")[cols])
    assert (full["line_search_steps"] > 0).all() and (full["kl"] > 0).all()
    policy = load_policy(tmp_path / "full" / "checkpoint.pt")
    assert policy.recurrent and policy.act(np.zeros(3, np.float32)).shape == (1,)


def test_gru_and_mlp_checkpoints_do_not_start_each_others_runs(tmp_path):
    Trainer(small_config(env_id="Pendulum-v1", policy="gru", total_env_steps=512), tmp_path / "gru", log=quiet).train()
    cfg = small_config(env_id="Pendulum-v1", init_policy=str(tmp_path / "gru" / "checkpoint.pt"))
    with pytest.raises(ConfigError, match="recurrent .GRU. policy checkpoint cannot start a run whose policy is "
                                          "a feed-forward"):
        Trainer(cfg, tmp_path / "mlp", log=quiet)
    assert not (tmp_path / "mlp").exists()
    with pytest.raises(ConfigError, match="GRU policy is Gaussian"):
        Trainer(small_config(policy="gru"), tmp_path / "cartpole", log=quiet)
    with pytest.raises(ConfigError, match="policy must be 'mlp' or 'gru'"):
        small_config(policy="lstm")


def test_agent_sampler_keeps_a_state_per_agent_episode_across_batches():
    policy = _gru(obs_dim=3, act_dim=1, hidden=4)
    sampler = AgentSampler(make_agent_workers("core_fixtures:Corridor-v0", 1, "sync", {"n_agents": 6}))
    sampler.reset(0)
    first, second = sampler.collect(policy, 7), sampler.collect(policy, 7)
    sampler.close()
    with torch.no_grad():
        seg = first.segments()
        hidden = policy._unroll(seg.pad(policy.normalize(torch.from_numpy(first.obs[:, 0]))), seg.h0)
        last = hidden[seg.mask.sum(0) - 1, torch.arange(hidden.shape[1])]
    streams_1 = first.stream_ids[first.segment_starts[:, 0]]
    streams_2 = second.stream_ids[second.segment_starts[:, 0]]
    carried = [s for s in streams_2 if s in streams_1 and not first.ended[first.stream_ids == s].any()]
    assert carried and len(streams_2) > len(carried)  # some agents go on, others start in the batch
    for j, sid in enumerate(streams_2):
        if sid in carried:
            torch.testing.assert_close(torch.from_numpy(second.segment_h0[j]), last[list(streams_1).index(sid)])
        else:
            assert np.all(second.segment_h0[j] == 0)
