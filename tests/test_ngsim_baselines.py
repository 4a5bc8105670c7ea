"""Baselines through the real env: constant velocity, SUMO driving the ego, behavioural cloning
saved as a core-loadable checkpoint; checkpoints of another env are refused."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from ngsim_gail.core.checkpoint import save_checkpoint
from ngsim_gail.core.expert_data import load_expert_data
from ngsim_gail.core.policies import load_policy, make_policy
from ngsim_gail.envs.kinematics import action_space
from ngsim_gail.ngsim.baselines import BCConfig, constant_velocity, load_env_policy, train_bc
from ngsim_gail.ngsim.data import ENV_ID, NgsimInputError, eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.rollouts import Model, run_model


@pytest.fixture(scope="module")
def expert_file(study_parquet, tmp_path_factory):
    traj = load_trajectories(study_parquet)
    out = tmp_path_factory.mktemp("bc") / "experts.npz"
    extract_experts(traj, eligible_vehicles(traj, 50)[:8], out, horizon=50, progress=False)
    return traj, out


def test_behavioural_cloning_fits_the_expert_actions_and_loads_with_the_core(expert_file, tmp_path):
    _, expert = expert_file
    summary = train_bc(expert, tmp_path / "bc.pt", BCConfig(epochs=150, seed=1, validation_fraction=0.0),
                       progress=False)
    policy = load_policy(tmp_path / "bc.pt")  # the core's own reader (weights_only)
    data = load_expert_data(expert)
    mean = policy.act(data.observations, deterministic=True)
    err_bc = np.mean((mean - data.actions) ** 2, axis=0)
    err_const = data.actions.var(axis=0)  # the best constant prediction
    assert err_bc[0] < 0.85 * err_const[0], (err_bc, err_const)  # SUMO dawdling is noise; the rest is learned
    assert summary["train_log_likelihood"] > 0 and summary["pairs"] == len(data.observations)
    held_out = train_bc(expert, tmp_path / "bc-val.pt", BCConfig(epochs=5, validation_fraction=0.25),
                        progress=False)
    assert 1 <= held_out["best_epoch"] <= 5 and np.isfinite(held_out["validation_log_likelihood"])
    assert load_env_policy(tmp_path / "bc.pt").obs_dim == 52
    with pytest.raises(FileExistsError):
        train_bc(expert, tmp_path / "bc.pt", BCConfig(epochs=1), progress=False)


def test_policy_checkpoint_of_another_env_is_refused(tmp_path):
    hopper = make_policy(spaces.Box(-np.inf, np.inf, (11,)), spaces.Box(-1, 1, (3,)))
    save_checkpoint(tmp_path / "hopper.pt", {"config": {"env_id": "Hopper-v5"}, "policy_spec": hopper.spec(),
                                            "policy": hopper.state_dict()})
    with pytest.raises(NgsimInputError, match="policy checkpoint of env 'Hopper-v5'"):
        load_env_policy(tmp_path / "hopper.pt")
    narrow = make_policy(spaces.Box(-np.inf, np.inf, (31,)), action_space())
    save_checkpoint(tmp_path / "narrow.pt", {"config": {"env_id": ENV_ID}, "policy_spec": narrow.spec(),
                                            "policy": narrow.state_dict()})
    with pytest.raises(NgsimInputError, match="policy observes 31 values"):
        load_env_policy(tmp_path / "narrow.pt")
    # a checkpoint from before the lane's end joined the observation: Table 4.1's 51 features
    table41 = make_policy(spaces.Box(-np.inf, np.inf, (51,)), action_space())
    save_checkpoint(tmp_path / "table41.pt", {"config": {"env_id": ENV_ID}, "policy_spec": table41.spec(),
                                             "policy": table41.state_dict()})
    with pytest.raises(NgsimInputError, match=r"gives 52 features .*51 is Table 4.1's features alone.*lane_end_m"):
        load_env_policy(tmp_path / "table41.pt")


def test_constant_velocity_and_sumo_drivers_in_the_same_env(expert_file):
    traj, _ = expert_file
    ids = eligible_vehicles(traj, 50)[:2].tolist()
    cv = run_model(traj, Model("cv", "policy", constant_velocity, deterministic=True), ids, 3, horizon=50,
                   progress=False)
    assert cv.steps.shape == (2, 1)  # deterministic with replayed traffic: one rollout stands for all
    ok = cv.end == "horizon"
    speed, heading = cv.series["speed_mps"], cv.series["heading_rad"]
    for i in np.flatnonzero(ok[:, 0]):
        np.testing.assert_allclose(speed[i, 0], speed[i, 0, 0], atol=1e-9)
        np.testing.assert_allclose(heading[i, 0], heading[i, 0, 0], atol=1e-9)
    torch.manual_seed(0)
    sumo = run_model(traj, Model("sumo", "sumo"), ids, 2, horizon=50, progress=False)
    assert sumo.steps.shape == (2, 2)
    moved = sumo.series["x_m"][:, :, -1] - sumo.series["x_m"][:, :, 0]
    assert np.all(moved[sumo.end == "horizon"] > 5.0)  # SUMO drove the ego forward
    assert np.nanmax(np.abs(sumo.series["lane_offset_m"])) < 2.5


def test_reactive_background_rollouts(expert_file):
    traj, _ = expert_file
    ids = eligible_vehicles(traj, 50)[:1].tolist()
    rs = run_model(traj, Model("cv", "policy", constant_velocity, deterministic=True), ids, 2, horizon=50,
                   background="reactive", progress=False)
    assert rs.steps.shape == (1, 2)  # SUMO drives the others: even a deterministic ego gets 2 rollouts
    assert np.isfinite(rs.series["x_m"][0, :, 0]).all()
