"""``ngsim-gail ngsim ...``: commands run on real scenes; bad input exits 2 with a clear message."""

import numpy as np
import pytest
from gymnasium import spaces

from ngsim_gail.cli import main
from ngsim_gail.core.checkpoint import save_checkpoint
from ngsim_gail.core.expert_data import write_expert_data
from ngsim_gail.core.policies import make_policy
from ngsim_gail.envs.scenes import straight_scene
from ngsim_gail.ngsim.data import eligible_vehicles, load_trajectories


@pytest.fixture(scope="module")
def extracted(study_parquet, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "experts.npz"
    rc = main(["ngsim", "extract", "--trajectories", str(study_parquet), "--vehicle-set", "train",
               "--max-vehicles", "3", "--horizon", "50", "--out", str(out)])
    assert rc == 0
    return study_parquet, out


def test_extract_then_bc_then_evaluate(extracted, tmp_path, capsys):
    path, experts = extracted
    assert main(["ngsim", "bc", "--expert", str(experts), "--out", str(tmp_path / "bc.pt"), "--hidden", "32",
                 "--epochs", "3"]) == 0
    ids = eligible_vehicles(load_trajectories(path), 50)[:2]
    rc = main(["ngsim", "evaluate", "--trajectories", str(path), "--egos", ",".join(map(str, ids)),
               "--horizon", "50", "--rollouts", "1", "--bc", str(tmp_path / "bc.pt"), "--no-fcd",
               "--out", str(tmp_path / "eval")])
    out = capsys.readouterr().out
    assert rc == 0 and "constant-velocity" in out and "bc" in out and "sumo" in out
    assert (tmp_path / "eval" / "metrics.csv").is_file() and not (tmp_path / "eval" / "fcd").exists()


def test_outputs_are_kept_without_force(extracted, capsys):
    path, experts = extracted
    rc = main(["ngsim", "extract", "--trajectories", str(path), "--egos", "1", "--horizon", "50",
               "--out", str(experts)])
    assert rc == 2 and "--force" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--egos", "999999"], "absent from the data"),
    (["--egos", "one,two"], "--egos expects comma-separated vehicle ids"),
    (["--horizon", "100000"], "cover 100000 steps"),
])
def test_extract_bad_egos_exit_2(study_parquet, tmp_path, capsys, args, message):
    rc = main(["ngsim", "extract", "--trajectories", str(study_parquet), "--out", str(tmp_path / "e.npz"), *args])
    assert rc == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "e.npz").exists()


def test_missing_trajectory_file_exits_2(tmp_path, capsys):
    rc = main(["ngsim", "extract", "--trajectories", str(tmp_path / "none.parquet"), "--out", str(tmp_path / "e.npz")])
    assert rc == 2 and "no such trajectory file" in capsys.readouterr().err


def test_policy_of_another_env_and_expert_of_other_features_exit_2(extracted, tmp_path, capsys):
    path, _ = extracted
    hopper = make_policy(spaces.Box(-np.inf, np.inf, (11,)), spaces.Box(-1, 1, (3,)))
    save_checkpoint(tmp_path / "hopper.pt", {"config": {"env_id": "Hopper-v5"}, "policy_spec": hopper.spec(),
                                            "policy": hopper.state_dict()})
    rc = main(["ngsim", "evaluate", "--trajectories", str(path), "--egos", "1", "--horizon", "50",
               "--policy", f"gail={tmp_path / 'hopper.pt'}", "--out", str(tmp_path / "eval")])
    assert rc == 2 and "policy checkpoint of env 'Hopper-v5'" in capsys.readouterr().err
    write_expert_data(tmp_path / "hopper.npz", np.zeros((3, 11)), np.zeros((3, 3)), [3], "Hopper-v5")
    rc = main(["ngsim", "train", "--trajectories", str(path), "--expert", str(tmp_path / "hopper.npz"),
               "--horizon", "50", "--out", str(tmp_path / "run")])
    assert rc == 2 and "expert data is for env 'Hopper-v5'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_thesis_without_overtake_and_study_with_missing_ngsim_file_exit_2(tmp_path, capsys):
    path = tmp_path / "straight.parquet"
    straight_scene([{"id": 1, "x_m": 100.0, "y_m": -9.15}], 120).to_parquet(path)
    assert main(["ngsim", "thesis", "--trajectories", str(path), "--out", str(tmp_path / "t")]) == 2
    assert "no overtaking manoeuvre" in capsys.readouterr().err
    assert main(["ngsim", "study", "--out", str(tmp_path / "s"), "--ngsim", str(tmp_path / "missing.txt")]) == 2
    assert "do not exist" in capsys.readouterr().err
    assert main(["ngsim", "study", "--out", str(tmp_path / "s"), "--rollouts", "0"]) == 2
    assert "argument --rollouts: expected an integer >= 1, got '0'" in capsys.readouterr().err
    assert main(["ngsim", "study", "--out", str(tmp_path / "s"), "--warm-up-s", "-2"]) == 2
    assert "argument --warm-up-s: expected seconds >= 0 in whole frames of 0.1 s, got '-2'" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
