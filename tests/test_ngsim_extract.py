"""Expert extraction: recorded actions fed back through the env's kinematic model reproduce the
recorded trajectories; bad egos and files give clear errors."""

import json

import numpy as np
import pytest

from ngsim_gail.core.expert_data import ExpertDataError, write_expert_data
from ngsim_gail.envs.env import FEATURE_NAMES, NgsimI80Env
from ngsim_gail.ngsim.data import ENV_ID, NgsimInputError, eligible_vehicles, load_trajectories, split_vehicles
from ngsim_gail.ngsim.extract import expert_ego_ids, extract_experts, load_experts_for_env, sidecar


@pytest.fixture(scope="module")
def experts(study_parquet, tmp_path_factory):
    traj = load_trajectories(study_parquet)
    ids = eligible_vehicles(traj, 100)[:4]
    out = tmp_path_factory.mktemp("experts") / "experts.npz"
    data = extract_experts(traj, ids, out, horizon=100, progress=False)
    return traj, ids, out, data


def test_extracted_actions_reproduce_each_trajectory_within_half_a_metre(experts):
    traj, ids, out, data = experts
    assert data.num_episodes == len(ids) and data.obs_shape == (len(FEATURE_NAMES),)
    assert data.env_id == ENV_ID and expert_ego_ids(out) == list(ids)
    ends = np.cumsum(data.episode_lengths)
    env = NgsimI80Env(traj, horizon=100, driver="policy")
    try:
        for k, ego in enumerate(ids):
            assert data.episode_lengths[k] == 100  # 10 s, no recorded collision in SUMO traffic
            actions = data.actions[ends[k] - 100:ends[k]]
            obs, info = env.reset(seed=0, options={"ego_id": int(ego)})
            np.testing.assert_allclose(obs, data.observations[ends[k] - 100], atol=1e-4)
            errors = []
            for a in actions:
                obs, _, term, trunc, info = env.step(a)
                errors.append(np.hypot(info["ego_x_m"] - info["recorded_x_m"],
                                       info["ego_y_m"] - info["recorded_y_m"]))
            assert trunc and not term
            assert max(errors) < 0.5, f"vehicle {ego}: max position error {max(errors):.3f} m"
    finally:
        env.close()


def test_sidecar_records_config_and_outputs_are_not_overwritten(experts):
    traj, ids, out, _ = experts
    record = json.loads(sidecar(out).read_text())
    assert record["config"]["ego_ids"] == [int(i) for i in ids] and record["config"]["horizon"] == 100
    with pytest.raises(FileExistsError, match="--force"):
        extract_experts(traj, ids[:1], out, progress=False)


def test_ego_absent_from_the_data_is_named(study_parquet, tmp_path):
    with pytest.raises(NgsimInputError, match=r"ego id\(s\) \[999999\] absent"):
        extract_experts(study_parquet, [999999], tmp_path / "e.npz", progress=False)
    assert not (tmp_path / "e.npz").exists()


def test_trajectory_too_short_for_the_horizon_is_named(study_parquet, tmp_path):
    traj = load_trajectories(study_parquet)
    short = int(traj.n_frames.index[(traj.n_frames < 101).to_numpy()][0])
    with pytest.raises(NgsimInputError, match=f"vehicle {short} is too short for the horizon"):
        extract_experts(traj, [short], tmp_path / "e.npz", progress=False)


def test_expert_file_of_other_features_is_rejected(experts, tmp_path):
    _, _, out, _ = experts
    assert load_experts_for_env(out, n_beams=20).obs_shape == (len(FEATURE_NAMES),)
    with pytest.raises(NgsimInputError, match=r"does not match the env's features.*10 beams observes \(32,\)"):
        load_experts_for_env(out, n_beams=10)
    old = tmp_path / "table41.npz"   # from before the lane's end joined the observation
    write_expert_data(old, np.zeros((3, 51)), np.zeros((3, 2)), [3], ENV_ID)
    with pytest.raises(NgsimInputError, match=r"observes \(52,\).*Table 4.1's features alone.*train again"):
        load_experts_for_env(old)
    bad = tmp_path / "hopper.npz"
    write_expert_data(bad, np.zeros((3, 11)), np.zeros((3, 3)), [3], "Hopper-v5")
    with pytest.raises(NgsimInputError, match="expert data is for env 'Hopper-v5'"):
        load_experts_for_env(bad)
    (tmp_path / "junk.npz").write_text("not an npz")
    with pytest.raises(ExpertDataError, match="junk.npz"):
        load_experts_for_env(tmp_path / "junk.npz")


def test_split_is_by_vehicle_seeded_and_disjoint(study_parquet):
    traj = load_trajectories(study_parquet)
    a, b = split_vehicles(traj, 50, seed=4), split_vehicles(traj, 50, seed=4)
    assert a == b and not set(a.train) & set(a.test)
    assert sorted(a.train + a.test) == eligible_vehicles(traj, 50).tolist()
    assert split_vehicles(traj, 50, seed=5).test != a.test
