"""``ngsim-gail rollout`` end to end, with expert, SUMO and policy-checkpoint drivers."""

import json

import pytest

from ngsim_gail.cli import main
from ngsim_gail.envs import read_fcd
from ngsim_gail.envs.env import NgsimI80Env


def run(*argv):
    return main(["rollout", *map(str, argv)])


def test_expert_rollout_writes_fcd_and_its_record(traffic_parquet, tmp_path):
    out = tmp_path / "expert.xml"
    assert run("--trajectories", traffic_parquet, "--random", "--driver", "expert", "--fcd-output", out,
               "--seed", 3, "--horizon", 30) == 0
    fcd = read_fcd(out)
    record = json.loads((tmp_path / "expert.xml.rollout.json").read_text())
    assert record["config"]["seed"] == 3 and record["config"]["driver"] == "expert"
    assert record["summary"]["final_position_error_m"] == 0.0
    ego = fcd[fcd["vehicle_id"] == "ego"]
    assert len(ego) == record["summary"]["steps"] + 1 and fcd["vehicle_id"].nunique() > 50
    # the same seed draws the same ego; an existing output is kept without --force
    assert run("--trajectories", traffic_parquet, "--random", "--driver", "expert", "--fcd-output", out,
               "--seed", 3, "--horizon", 30) == 2
    assert run("--trajectories", traffic_parquet, "--random", "--driver", "expert", "--fcd-output", out,
               "--seed", 3, "--horizon", 30, "--force") == 0
    assert json.loads((tmp_path / "expert.xml.rollout.json").read_text())["summary"] == record["summary"]


def test_sumo_driver_rollout_to_csv(traffic_parquet, tmp_path):
    out = tmp_path / "sumo.csv"
    assert run("--trajectories", traffic_parquet, "--random", "--driver", "sumo", "--fcd-output", out,
               "--seed", 1, "--horizon", 20) == 0
    ego = read_fcd(out).query("vehicle_id == 'ego'")
    assert len(ego) >= 2 and ego["x_m"].is_monotonic_increasing


def test_policy_checkpoint_rollout(traffic, traffic_parquet, tmp_path):
    from ngsim_gail.core.checkpoint import save_checkpoint
    from ngsim_gail.core.policies import make_policy

    with NgsimI80Env(traffic) as env:
        policy = make_policy(env.observation_space, env.action_space, hidden=(16, 16))
    ckpt = save_checkpoint(tmp_path / "policy.pt", {"policy_spec": policy.spec(), "policy": policy.state_dict()})
    out = tmp_path / "policy.parquet"
    assert run("--trajectories", traffic_parquet, "--random", "--driver", ckpt, "--fcd-output", out,
               "--seed", 2, "--horizon", 20) == 0
    record = json.loads((tmp_path / "policy.parquet.rollout.json").read_text())
    ego = read_fcd(out).query("vehicle_id == 'ego'")
    assert len(ego) == record["summary"]["steps"] + 1 and record["config"]["safety"] is None
    # a checkpoint trained with the safety bound drives with it, unless --safety none
    bounded = save_checkpoint(tmp_path / "bounded.pt", {"config": {"env_kwargs": {"safety": "gipps"}},
                                                        "policy_spec": policy.spec(), "policy": policy.state_dict()})
    for option, expected in (((), "gipps"), (("--safety", "none"), None)):
        out = tmp_path / f"bounded-{expected}.xml"
        assert run("--trajectories", traffic_parquet, "--random", "--driver", bounded, "--fcd-output", out,
                   "--seed", 2, "--horizon", 20, *option) == 0
        assert json.loads(out.with_name(out.name + ".rollout.json").read_text())["config"]["safety"] == expected


def test_a_checkpoint_of_table_4_1_features_alone_is_refused_with_the_reason(traffic_parquet, tmp_path, capsys):
    from gymnasium import spaces

    from ngsim_gail.core.checkpoint import save_checkpoint
    from ngsim_gail.core.policies import make_policy
    from ngsim_gail.envs.kinematics import action_space

    old = make_policy(spaces.Box(-float("inf"), float("inf"), (51,)), action_space(), hidden=(8,))
    ckpt = save_checkpoint(tmp_path / "old.pt", {"policy_spec": old.spec(), "policy": old.state_dict()})
    out = tmp_path / "old.parquet"
    assert run("--trajectories", traffic_parquet, "--random", "--driver", ckpt, "--fcd-output", out,
               "--seed", 2, "--horizon", 20) == 2
    err = capsys.readouterr().err
    assert "maps 51 observations" in err and "this env has 52" in err and "Table 4.1's features alone" in err
    assert not out.exists()


@pytest.mark.parametrize("extra, message", [
    (["--ego", "99999"], "ego vehicle 99999 is not in the data"),
    (["--random", "--t-start", "900"], "holds no frames"),
])
def test_bad_input_exits_2_with_a_message(traffic_parquet, tmp_path, capsys, extra, message):
    code = run("--trajectories", traffic_parquet, *extra, "--driver", "expert", "--fcd-output",
               tmp_path / "x.xml", "--seed", 0)
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "x.xml").exists()


def test_bad_checkpoint_and_trajectory_files_exit_2(traffic_parquet, tmp_path, capsys):
    bad = tmp_path / "junk.pt"
    bad.write_bytes(b"not a checkpoint")
    assert run("--trajectories", traffic_parquet, "--random", "--driver", bad, "--fcd-output",
               tmp_path / "x.xml", "--seed", 0) == 2
    assert "junk.pt" in capsys.readouterr().err
    assert run("--trajectories", tmp_path / "none.parquet", "--random", "--driver", "expert",
               "--fcd-output", tmp_path / "x.xml", "--seed", 0) == 2
    assert "no such trajectory file" in capsys.readouterr().err


def test_policy_emitting_nan_fails_cleanly_without_output(traffic, traffic_parquet, tmp_path, capsys):
    import torch

    from ngsim_gail.core.checkpoint import save_checkpoint
    from ngsim_gail.core.policies import make_policy

    with NgsimI80Env(traffic) as env:
        policy = make_policy(env.observation_space, env.action_space, hidden=(8,))
    with torch.no_grad():
        next(policy.mean_net.parameters()).fill_(float("nan"))
    ckpt = save_checkpoint(tmp_path / "nan.pt", {"policy_spec": policy.spec(), "policy": policy.state_dict()})
    out = tmp_path / "nan.xml"
    assert run("--trajectories", traffic_parquet, "--random", "--driver", ckpt, "--fcd-output", out,
               "--seed", 0, "--horizon", 10) == 2
    assert "nan" in capsys.readouterr().err.lower()  # refused when the checkpoint is loaded
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nan.pt"]  # no output, no leftovers
