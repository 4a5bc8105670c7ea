"""Many drivers in one SUMO from the command line: ``ngsim train --agents`` (in worker processes and
on a real local Ray head), ``rollout --agents`` with the agents marked in the FCD file, and the bad
input of both."""

from __future__ import annotations

import json
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from ngsim_fixtures import study_parquet  # noqa: F401  (fixture)

from ngsim_gail.cli import main
from ngsim_gail.envs import AGENT_TYPE, read_fcd
from ngsim_gail.ngsim.data import eligible_vehicles, load_trajectories, log_range_inputs
from ngsim_gail.ngsim.extract import extract_experts
from ngsim_gail.ngsim.train import RAIL_PENALTIES

TRAIN = ["--algo", "gail", "--horizon", "40", "--set", "steps_per_iteration=600", "--set", "disc_steps=2",
         "--set", "policy_hidden=[32, 32]", "--set", "value_hidden=[32, 32]", "--set", "discriminator_hidden=[32, 32]"]


@pytest.fixture(scope="module")
def expert(study_parquet, tmp_path_factory):  # noqa: F811
    traj = load_trajectories(study_parquet)
    path = tmp_path_factory.mktemp("ma") / "experts.npz"
    extract_experts(traj, eligible_vehicles(traj, 40)[:6].tolist(), path, horizon=40, progress=False)
    return path


def _train(parquet, expert, out, *extra):
    return main(["ngsim", "train", "--trajectories", str(parquet), "--expert", str(expert), "--out", str(out),
                 *TRAIN, *extra])


def test_train_with_agents_samples_many_vehicles_per_sumo(study_parquet, expert, tmp_path, capsys):  # noqa: F811
    run = tmp_path / "run"
    assert _train(study_parquet, expert, run, "--agents", "12", "--steps", "1200", "--num-envs", "2",
                  "--rail", "smooth") == 0
    out = capsys.readouterr().out
    assert "agents 12 per window" in out and "agent steps/s over 2 envs" in out
    config = json.loads((run / "config.json").read_text())
    assert config["env_id"] == "ngsim_gail.envs:NgsimI80Parallel-v0" and config["env_kwargs"]["agents"] == 12
    assert config["reward_penalties"] == RAIL_PENALTIES["smooth"]  # RAIL's penalties, read from the agents' infos
    pool = set(config["env_kwargs"]["agent_pool"])
    assert pool and pool <= set(load_trajectories(study_parquet).first_frame.index)
    metrics = pd.read_csv(run / "metrics.csv")
    assert len(metrics) == 2 and metrics["env_steps"].iloc[-1] >= 1200 and metrics["episodes"].sum() > 12
    timing = pd.read_csv(run / "timing.csv")
    assert (timing["env_steps_per_s"] > 0).all() and timing["env_share"].between(0, 1).all()
    # resumable with a larger budget, as any run
    assert _train(study_parquet, expert, run, "--agents", "12", "--steps", "1800", "--num-envs", "2",
                  "--rail", "smooth", "--resume") == 0
    assert len(pd.read_csv(run / "metrics.csv")) == 3


def test_drive_through_and_log_ranges_are_recorded_in_the_runs_config(study_parquet, expert, tmp_path):  # noqa: F811
    run = tmp_path / "through"
    assert _train(study_parquet, expert, run, "--agents", "12", "--steps", "600", "--num-envs", "1",
                  "--rail", "strong", "--drive-through", "--log-ranges") == 0
    config = json.loads((run / "config.json").read_text())
    assert config["env_kwargs"]["terminate_on_flags"] is False  # the env's keyword, recorded with the run
    assert config["log_inputs"] == list(log_range_inputs())
    metrics = pd.read_csv(run / "metrics.csv")
    assert len(metrics) == 1 and metrics["env_steps"].iloc[-1] >= 600
    from ngsim_gail.ngsim.train import ngsim_config

    assert "terminate_on_flags" not in ngsim_config("gail", study_parquet, [1], agents=1).env_kwargs


def test_a_curriculum_of_agent_counts_runs_stage_by_stage_and_is_kept(study_parquet, expert, tmp_path,  # noqa: F811
                                                                        capsys):
    run = tmp_path / "cur"
    assert _train(study_parquet, expert, run, "--agents", "4,12", "--steps", "2400", "--num-envs", "1") == 0
    out = capsys.readouterr().out
    assert "curriculum: agents 4 per window from 0 agent steps on" in out
    assert "curriculum: agents 12 per window from" in out
    assert json.loads((run / "curriculum.json").read_text()) == {"agents": [4, 12]}
    assert _train(study_parquet, expert, run, "--agents", "4,all", "--steps", "3000", "--num-envs", "1",
                  "--resume") == 2
    assert "the run's curriculum is [4, 12]" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_head():
    """A real Ray head on 127.0.0.1 with two CPUs (two worker processes), stopped afterwards (its
    sockets live under a short temporary folder: a Unix socket path holds at most 107 bytes)."""
    pytest.importorskip("ray")
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")
    env = {"RAY_USAGE_STATS_ENABLED": "0", "PATH": str(Path(sys.executable).parent)}
    subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2", "--node-ip-address=127.0.0.1",
                    "--include-dashboard=false", f"--temp-dir={temp}"], check=True,
                   capture_output=True, env=env, timeout=120)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, env=env, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)


def test_train_samples_on_ray_actors_and_matches_local_workers(study_parquet, expert, tmp_path, ray_head):  # noqa: F811
    args = ("--agents", "8", "--steps", "1200", "--workers", "2")
    assert _train(study_parquet, expert, tmp_path / "ray", *args, "--ray-address", ray_head) == 0
    assert _train(study_parquet, expert, tmp_path / "local", *args) == 0
    ray_rows, local_rows = (pd.read_csv(tmp_path / d / "metrics.csv") for d in ("ray", "local"))
    cols = ["env_steps", "disc_loss", "kl", "entropy", "value_loss", "episodes"]
    # each worker is seeded alike wherever it runs: the same batches, the same run
    pd.testing.assert_frame_equal(ray_rows[cols], local_rows[cols])


def test_rollout_with_agents_writes_one_fcd_with_the_agents_marked(study_parquet, tmp_path, capsys):  # noqa: F811
    fcd = tmp_path / "fcd.xml"
    assert main(["rollout", "--trajectories", str(study_parquet), "--agents", "10", "--driver", "expert",
                 "--fcd-output", str(fcd), "--seed", "1", "--horizon", "30"]) == 0
    assert "10 agents" in capsys.readouterr().out
    frame = read_fcd(fcd)
    agents = frame.loc[frame["vehicle_type"] == AGENT_TYPE, "vehicle_id"].unique()
    assert len(agents) == 10 and (frame["vehicle_type"] != AGENT_TYPE).any()
    record = json.loads(Path(str(fcd) + ".rollout.json").read_text())
    assert record["summary"]["agents"] == 10 and record["summary"]["final_position_error_m"] == 0.0


@pytest.mark.parametrize("args, message", [
    (["--agents", "0"], "expected a positive number or 'all'"),
    (["--agents", "4,100000"], "larger than the"),
    (["--agents", "many"], "expected a positive number or 'all'"),
    (["--agents", "100000"], "larger than the"),
    (["--agents", "4", "--ray-address", "127.0.0.1:1"], "no Ray head answers"),
])
def test_train_refuses_bad_agents_and_ray_addresses(study_parquet, expert, tmp_path, capsys, args, message):  # noqa: F811
    t0 = time.monotonic()
    assert _train(study_parquet, expert, tmp_path / "run", "--steps", "600", *args) == 2
    assert message in capsys.readouterr().err
    assert time.monotonic() - t0 < 30 and not (tmp_path / "run").exists()


@pytest.mark.parametrize("args, message", [
    (["--agents", "100000"], "larger than the"),
    ([], "give --ego ID, --random or --agents"),
])
def test_rollout_refuses_bad_agents(study_parquet, tmp_path, capsys, args, message):  # noqa: F811
    driver = [] if "--driver" in args else ["--driver", "expert"]
    fcd = tmp_path / "fcd.xml"
    assert main(["rollout", "--trajectories", str(study_parquet), *driver, "--fcd-output", str(fcd), "--seed", "0",
                 *args]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_every_rail_form_is_a_train_choice_and_safe_adds_the_ttc_penalty_to_strong(capsys):
    assert main(["ngsim", "train", "--rail", "no-such-form"]) == 2  # the refusal lists the choices
    listed = capsys.readouterr().err.split("choose from", 1)[1]
    assert set(re.findall(r"'([^']+)'", listed)) == set(RAIL_PENALTIES)
    assert RAIL_PENALTIES["safe"] == {**RAIL_PENALTIES["strong"], "ttc_risk": 2.0}
