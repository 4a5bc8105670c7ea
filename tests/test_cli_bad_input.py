"""Every command-line entry point, given one bad input, exits 2 with one line on stderr, no
traceback, and writes nothing (the real console entry points, in subprocesses)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HOPPER_CHECKPOINT = REPO / "benchmarks" / "data" / "Hopper-v5" / "expert.pt"

GAIL = ["-m", "ngsim_gail.cli"]
PREPROCESS = ["-m", "ngsim_gail.cli.preprocess"]
CORE = ["-m", "ngsim_gail.cli.core"]

# (entry point, argv with {tmp} for the test's folder, a fragment the error line must hold)
CASES = {
    "preprocess synth: zero duration": (PREPROCESS, "synth --out {tmp}/out --duration-s 0", "--duration-s"),
    "preprocess clean: missing file": (PREPROCESS, "clean {tmp}/none.txt --out {tmp}/out", "none.txt"),
    "preprocess report: missing file": (PREPROCESS, "report {tmp}/none.txt --cleaned {tmp} --out {tmp}/out",
                                        "none.txt"),
    "demo: output folder is a file": (GAIL, "demo --out {tmp}/afile --quiet", "afile"),
    "demo: negative seed": (GAIL, "demo --out {tmp}/out --seed -1", "--seed"),
    "rollout: a Hopper checkpoint as driver": (
        GAIL, f"rollout --trajectories {{tmp}}/scene.parquet --random --driver {HOPPER_CHECKPOINT} "
              "--fcd-output {tmp}/out/fcd.xml --seed 0", "11 observations"),
    "expert train: unknown env": (GAIL, "expert train --env NoSuchEnv-v0 --out {tmp}/out", "NoSuchEnv-v0"),
    "core expert train: unknown env": (CORE, "expert train --env NoSuchEnv-v0 --out {tmp}/out", "NoSuchEnv-v0"),
    "expert sample: missing checkpoint": (GAIL, "expert sample --checkpoint {tmp}/none.pt --out {tmp}/out.npz",
                                          "none.pt"),
    "train: missing expert": (GAIL, "train --algo gail --env CartPole-v1 --expert {tmp}/none.npz --out {tmp}/out",
                              "none.npz"),
    "plot: not a run directory": (GAIL, "plot {tmp} --out {tmp}/out.png", "config.json"),
    "sweep: no expert file": (GAIL, "sweep --algos gail --envs CartPole-v1 --out {tmp}/out", "expert"),
    "ngsim extract: missing trajectories": (
        GAIL, "ngsim extract --trajectories {tmp}/none.parquet --out {tmp}/out.npz", "none.parquet"),
    "ngsim bc: missing expert": (GAIL, "ngsim bc --expert {tmp}/none.npz --out {tmp}/out.pt", "none.npz"),
    "ngsim train: missing trajectories": (
        GAIL, "ngsim train --trajectories {tmp}/none.parquet --expert {tmp}/none.npz --out {tmp}/out",
        "none.parquet"),
    "ngsim evaluate: missing trajectories": (
        GAIL, "ngsim evaluate --trajectories {tmp}/none.parquet --out {tmp}/out", "none.parquet"),
    "ngsim thesis: missing trajectories": (
        GAIL, "ngsim thesis --trajectories {tmp}/none.parquet --out {tmp}/out", "none.parquet"),
    "ngsim study: missing NGSIM file": (GAIL, "ngsim study --ngsim {tmp}/none.txt --out {tmp}/out", "none.txt"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(name, tmp_path, request):
    entry, argv, fragment = CASES[name]
    (tmp_path / "afile").write_text("a file where a folder is expected\n")
    if "scene.parquet" in argv:
        traffic = request.getfixturevalue("traffic")
        traffic.to_parquet(tmp_path / "scene.parquet")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    res = subprocess.run([sys.executable, *entry, *argv.format(tmp=tmp_path).split()], capture_output=True,
                         text=True, env=env, cwd=tmp_path, timeout=120)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr and "error:" in lines[0] and fragment in lines[0], lines[0]
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written


def test_an_internal_bug_is_not_reported_as_bad_input():
    from ngsim_gail.base.guard import run_guarded

    def buggy():
        raise ValueError("an internal bug")  # a plain ValueError is not one of the project's errors

    with pytest.raises(ValueError, match="an internal bug"):
        run_guarded(buggy, "prog")


def test_error_families_give_their_exit_codes(capsys):
    from ngsim_gail.base.errors import BadInputError, RunFailedError
    from ngsim_gail.base.guard import run_guarded
    from ngsim_gail.core.trainer import TrainingDiverged
    from ngsim_gail.envs import SceneError, SimulationError

    for exc, code in ((SceneError("bad\nscene"), 2), (BadInputError("x"), 2), (SimulationError("sumo"), 1),
                      (TrainingDiverged("nan"), 1), (RunFailedError("y"), 1)):
        def body(e=exc):
            raise e
        assert run_guarded(body, "prog") == code
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("prog: error: ")
