"""A crash of SUMO costs at most one rollout, never the process: evaluation and expert extraction
run SUMO in a worker process; a rollout whose worker dies runs again in a fresh one, and is
reported by scene when it dies again; the run goes on and leaves no temporary files.

SUMO really crashes here (a segmentation fault, :class:`sumo_crash.SegfaultingDriver`). Each run
is a subprocess, so that a regression (SUMO back in the calling process) shows as a failed test
and not as a crashed test run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ngsim_gail.base.outputs import STAGING_PREFIX
from ngsim_gail.ngsim.data import eligible_vehicles, load_trajectories
from ngsim_gail.ngsim.worker import Worker, WorkerDied, run_retried

REPO = Path(__file__).resolve().parents[1]


def _run(script: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "tests")])}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          timeout=600, env=env, cwd=REPO)


def _leftovers(out: Path) -> list[str]:
    return [str(p) for p in out.rglob("*") if ".part-" in p.name or p.name.startswith(STAGING_PREFIX)
            or ".tmp-" in p.name]


@pytest.fixture(scope="module")
def egos(study_parquet):
    return [int(i) for i in eligible_vehicles(load_trajectories(study_parquet), 50)[:3]]


def test_an_evaluation_goes_on_when_sumo_crashes_in_one_scene(study_parquet, egos, tmp_path):
    out = tmp_path / "eval"
    res = _run(f"""
        from sumo_crash import SegfaultingDriver
        from ngsim_gail.ngsim.baselines import constant_velocity
        from ngsim_gail.ngsim.evaluate import EvalConfig, evaluate
        from ngsim_gail.ngsim.rollouts import Model
        models = [Model("constant-velocity", "policy", constant_velocity, deterministic=True),
                  Model("crashing", SegfaultingDriver({egos[1]}), constant_velocity)]
        cfg = EvalConfig({str(study_parquet)!r}, {tuple(egos)!r}, rollouts=2, horizon=50, seed=0)
        evaluate({str(study_parquet)!r}, models, cfg, {str(out)!r}, progress=False)
        print("evaluated")
    """)
    assert res.returncode == 0 and "evaluated" in res.stdout, res.stderr[-3000:]
    # each of the two rollouts of the crashing scene ran twice, in a fresh worker the second time
    assert res.stderr.count("running it again in a fresh worker") == 2, res.stderr[-3000:]
    assert res.stderr.count("given up after 2 crashes") == 2 and "SIGSEGV" in res.stderr
    failed = pd.read_csv(out / "failed_rollouts.csv")
    assert failed[["model", "ego_id", "rollout"]].values.tolist() == [["crashing", egos[1], 0],
                                                                      ["crashing", egos[1], 1]]
    assert (failed["exit_codes"] == "-11;-11").all()
    t0 = load_trajectories(study_parquet)
    assert np.allclose(failed["t_start_s"], t0.time_of(int(t0.first_frame.loc[egos[1]])))
    table = pd.read_csv(out / "metrics.csv").set_index("model")
    assert table.loc["crashing", ["rollouts", "failed_rollouts"]].tolist() == [4, 2]
    assert table.loc["constant-velocity", ["rollouts", "failed_rollouts"]].tolist() == [3, 0]
    assert np.isfinite(table.loc["crashing", "rwse_position_5s"])  # over the rollouts that ran
    report = (out / "report.md").read_text()
    assert "## Failed rollouts" in report and f"model `crashing`, ego {egos[1]}, window from t=" in report
    index = pd.read_csv(out / "fcd" / "crashing" / "rollouts.csv")
    assert sorted(set(index["ego_id"])) == sorted({egos[0], egos[2]}) and len(index) == 4
    assert all((out / "fcd" / "crashing" / f).is_file() for f in index["fcd_file"])
    assert _leftovers(out) == []


def test_the_evaluate_command_exits_0_when_sumo_crashes(study_parquet, egos, tmp_path):
    out = tmp_path / "eval"
    ids = ",".join(map(str, egos[:2]))
    res = _run(f"""
        import sys
        from dataclasses import replace
        from sumo_crash import SegfaultingDriver
        from ngsim_gail.cli import main
        from ngsim_gail.ngsim import evaluate as ev

        real = ev.evaluate

        def evaluate(traj, models, *args, **kwargs):  # the command's constant velocity crashes SUMO on one ego
            return real(traj, [replace(m, driver=SegfaultingDriver({egos[0]})) if m.name == "constant-velocity"
                               else m for m in models], *args, **kwargs)

        ev.evaluate = evaluate
        sys.exit(main(["ngsim", "evaluate", "--trajectories", {str(study_parquet)!r}, "--egos", {ids!r},
                       "--horizon", "50", "--rollouts", "1", "--out", {str(out)!r}]))
    """)
    assert res.returncode == 0, res.stderr[-3000:]
    failed = pd.read_csv(out / "failed_rollouts.csv")
    assert failed[["model", "ego_id"]].values.tolist() == [["constant-velocity", egos[0]]]
    table = pd.read_csv(out / "metrics.csv").set_index("model")
    assert table.loc["constant-velocity", "failed_rollouts"] == 1 and table.loc["sumo", "failed_rollouts"] == 0
    assert "constant-velocity" in res.stdout and _leftovers(out) == []


def test_extraction_leaves_out_a_vehicle_whose_replay_crashes_twice(study_parquet, egos, tmp_path):
    out = tmp_path / "out" / "experts.npz"
    res = _run(f"""
        from sumo_crash import SegfaultingDriver
        from ngsim_gail.ngsim import extract

        class Worker(extract.Worker):  # the replay of one vehicle crashes SUMO (FCD output on)
            def __init__(self, factory, traj, env_kwargs):
                super().__init__(factory, traj, {{**env_kwargs, "driver": SegfaultingDriver({egos[1]}, "expert"),
                                                  "fcd_output": {str(tmp_path / "fcd" / "replay.xml")!r}}})

        extract.Worker = Worker
        data = extract.extract_experts({str(study_parquet)!r}, {egos!r}, {str(out)!r}, horizon=50,
                                       progress=False)
        print("episodes", data.num_episodes)
    """)
    assert res.returncode == 0 and "episodes 2" in res.stdout, res.stderr[-3000:]
    assert f"1 vehicle(s) left out, SUMO crashed twice in each: [{egos[1]}]" in res.stderr
    record = json.loads((tmp_path / "out" / "experts.npz.json").read_text())
    assert record["config"]["ego_ids"] == [egos[0], egos[2]] and record["episodes"] == 2
    assert [(f["ego_id"], f["exit_codes"]) for f in record["failed_vehicles"]] == [(egos[1], [-11, -11])]
    assert _leftovers(tmp_path / "out") == []


class _DieOn:
    """A runner that ends its process on one input: a stand-in for a crash of SUMO."""

    def __init__(self, x: int):
        self.x = x

    def __call__(self, v: int):
        if v == self.x:
            os._exit(3)
        if v < 0:
            raise ValueError(f"negative input {v}")
        return v * 2


def test_a_worker_survives_errors_and_is_replaced_after_a_death():
    lines = []
    with Worker(_DieOn, 5) as worker:
        assert worker.run(1) == 2
        with pytest.raises(ValueError, match="negative input -1"):  # an error comes back; the worker goes on
            worker.run(-1)
        first = worker.pid
        with pytest.raises(WorkerDied, match="exit code 3"):
            worker.run(5)
        assert worker.run(2) == 4 and worker.pid != first and worker.started == 2
        result, deaths = run_retried(worker, 5, what="input 5", log=lines.append)
        assert result is None and [d.exitcode for d in deaths] == [3, 3] and worker.started == 3 and not worker.running
    assert lines[0].endswith("in input 5; running it again in a fresh worker")
    assert lines[1].endswith("given up after 2 crashes")


def test_the_rollout_command_survives_a_sumo_crash_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    """``ngsim-gail rollout`` drives SUMO in a worker: a scene whose SUMO crashes in both attempts
    ends with exit 1 and one line, not a dead command, and no FCD file or record is left."""
    from sumo_crash import CrashingRolloutRunner

    import ngsim_gail.cli.rollout as rollout_cli
    from ngsim_gail.cli import main

    scene = Path(__file__).parent / "data" / "crash-scene-ego242.parquet"
    monkeypatch.setattr(rollout_cli, "RolloutRunner", CrashingRolloutRunner)
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["rollout", "--trajectories", str(scene), "--ego", "242", "--driver", "expert", "--seed", "0",
               "--fcd-output", str(out / "fcd.xml")])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 1, err
    errors = [line for line in err if "error:" in line]
    assert len(errors) == 1 and "SUMO crashed in both attempts" in errors[0] and "SIGSEGV" in errors[0], err
    assert sum("SUMO crashed:" in line for line in err) == 2  # one line per crash, as in evaluation
    assert list(out.iterdir()) == []
