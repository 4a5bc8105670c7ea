"""The failure battery: every class of bad input, several cases each, through the command lines.

Each case runs a command in this process (``main(argv)`` of ``ngsim-gail`` or
``ngsim-preprocess``; ``test_cli_bad_input.py`` covers the installed entry points in
subprocesses) and must end with exit 2, one error line on stderr naming what is wrong, no
traceback, and nothing written. The classes are those of issue 10: damaged archives, outputs
that cannot be written, nonsense options, wrong files in the wrong place, inputs that hold
nothing usable, and resumes that change a run's inputs. Then: multi-file outputs appear whole
or not at all, and a killed run's leftovers are removed by the next run into the same folder.
"""

from __future__ import annotations

import os
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ngsim_gail.base.outputs import INCOMPLETE_MARK, multi_stage_run, remove_leftovers, staged_dir
from ngsim_gail.cli import main as gail
from ngsim_gail.cli.preprocess import main as preprocess

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
TXT = DATA / "i80-0515-0530-vehicle3.txt"
PORTAL = DATA / "peachtree-portal-first1000.csv"
SCENE = DATA / "crash-scene-ego242.parquet"
HOPPER_CKPT = REPO / "benchmarks" / "data" / "Hopper-v5" / "expert.pt"
HOPPER_NPZ = REPO / "benchmarks" / "data" / "Hopper-v5" / "expert_18traj.npz"

_PROGRESS = re.compile(r"\d+%\||it/s|step/s|B/s|\?it")


def _unwritable(tmp: Path) -> Path:
    """A folder this process cannot create files in: a read-only one, or (as root, who writes
    anywhere) a place the kernel refuses, such as /sys."""
    ro = tmp / "ro"
    ro.mkdir(exist_ok=True)
    os.chmod(ro, 0o555)
    try:
        (ro / "probe").touch()
    except OSError:
        return ro
    (ro / "probe").unlink()
    os.chmod(ro, 0o755)
    ro.rmdir()
    return Path("/sys")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """Bad and odd inputs, made once: a truncated zip and gzip, a 3-row NGSIM file, a file where
    a folder is expected, an unwritable folder, an empty file and an expert file of 3 rows."""
    d = tmp_path_factory.mktemp("inputs")
    full = d / "full.zip"
    with zipfile.ZipFile(full, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("trajectories-0515-0530.txt", TXT.read_bytes() * 20)
    data = full.read_bytes()
    (d / "cut-half.zip").write_bytes(data[: len(data) // 2])
    (d / "cut-end.zip").write_bytes(data[:-30])
    full.unlink()
    import gzip
    gz = gzip.compress(TXT.read_bytes())
    (d / "cut.txt.gz").write_bytes(gz[: len(gz) // 2])
    lines = TXT.read_text().splitlines()
    (d / "three.txt").write_text("\n".join(lines[:3]) + "\n")
    (d / "afile").write_text("a file where a folder is expected\n")
    (d / "empty.txt").write_bytes(b"")
    with np.load(HOPPER_NPZ, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    (d / "npz-named.pt").write_bytes(HOPPER_NPZ.read_bytes())
    return {"dir": d, "unwritable": _unwritable(d), "arrays": arrays}


def _run(argv: str, capsys, **fmt) -> tuple[int, list[str]]:
    which, _, rest = argv.partition(" ")
    main = gail if which == "gail" else preprocess
    rc = main(rest.format(**fmt).split())
    err = capsys.readouterr().err
    segments = [s for s in re.split(r"[\r\n]", err) if s.strip()]
    # progress bars are redrawn with carriage returns; an unclosed one may precede the error line
    lines = [s[s.index("ngsim-"):] if "error:" in s and "ngsim-" in s else s for s in segments
             if "error:" in s or not _PROGRESS.search(s)]
    return rc, lines


def _snapshot(*roots: Path) -> list[Path]:
    return sorted(p for r in roots for p in r.rglob("*"))


# (command with {d} = inputs folder, {t} = the test's own folder, {ro} = unwritable folder;
#  a fragment the error line must hold)
CLASSES = {
    "damaged archive": [
        ("preprocess clean {d}/cut-half.zip --out {t}/o", "damaged"),
        ("preprocess clean {d}/cut-end.zip --out {t}/o", "damaged"),
        ("preprocess clean {d}/cut.txt.gz --out {t}/o", "cut.txt.gz"),
        ("preprocess report {d}/cut-half.zip --cleaned {t} --out {t}/o", "damaged"),
        ("gail ngsim study --ngsim {d}/cut-half.zip --out {t}/o", "damaged"),
    ],
    "output that cannot be written": [
        ("preprocess clean {txt} --out {ro}/o", "{ro}/o"),
        ("preprocess clean {txt} --out {d}/afile/o", "afile"),
        ("preprocess synth --duration-s 5 --out {ro}/o", "{ro}/o"),
        ("gail rollout --trajectories {scene} --ego 242 --driver expert --seed 0 --fcd-output {ro}/o/fcd.xml",
         "{ro}/o"),
        ("gail expert train --env CartPole-v1 --steps 100 --out {d}/afile/run", "afile"),
        ("gail demo --out {ro}/o --quiet", "{ro}/o"),
        ("gail ngsim study --out {d}/afile --quiet", "afile"),
    ],
    "nonsense option": [
        ("preprocess clean {txt} --out {t}/o --lq-width-s 0", "--lq-width-s"),
        ("preprocess clean {txt} --out {t}/o --sema-width-s -1", "--sema-width-s"),
        ("preprocess clean {txt} --out {t}/o --smoother savgol --savgol-window 4", "savgol_window"),
        ("preprocess clean {txt} --out {t}/o --min-frames -1", "--min-frames"),
        ("preprocess clean {txt} --out {t}/o --period 9999-0000", "--period"),
        ("preprocess synth --out {t}/o --duration-s 0", "--duration-s"),
        ("preprocess synth --out {t}/o --duration-s nan", "--duration-s"),
        ("preprocess synth --out {t}/o --period 0400-0430", "--period"),
        ("gail expert train --env CartPole-v1 --out {t}/o --steps 0", "--steps"),
        ("gail expert train --env CartPole-v1 --out {t}/o --set gamma=2", "gamma"),
        ("gail expert train --env CartPole-v1 --out {t}/o --set no_such_field=1", "no_such_field"),
        ("gail ngsim bc --expert {hnpz} --out {t}/bc.pt --hidden 0,x", "--hidden"),
        ("gail ngsim evaluate --trajectories {scene} --rollouts 0 --out {t}/o", "--rollouts"),
        ("gail ngsim extract --trajectories {scene} --test-fraction 1.5 --out {t}/x.npz", "--test-fraction"),
        ("gail ngsim extract --trajectories {scene} --egos a,b --out {t}/x.npz", "--egos"),
        ("gail rollout --trajectories {scene} --ego 242 --driver expert --seed 0 --horizon 0 "
         "--fcd-output {t}/o/fcd.xml", "--horizon"),
        ("gail sweep --algos gail --envs Hopper-v5 --expert {hnpz} --out {t}/o --ray-address 127.0.0.1:1",
         "127.0.0.1:1"),
        ("gail plot {t} --out {t}/plot.txt", ".txt"),
    ],
    "wrong file in the wrong place": [
        ("gail rollout --trajectories {scene} --ego 242 --driver {hckpt} --seed 0 --fcd-output {t}/o/fcd.xml",
         "11 observations"),
        ("gail rollout --trajectories {txt} --ego 3 --driver expert --seed 0 --fcd-output {t}/o/fcd.xml", "Parquet"),
        ("preprocess clean {hckpt} --out {t}/o", "NGSIM"),
        ("preprocess clean {scene} --out {t}/o", "NGSIM"),
        ("gail train --algo gail --env Hopper-v5 --expert {hckpt} --out {t}/o", "expert"),
        ("gail train --algo gail --env HalfCheetah-v5 --expert {hnpz} --out {t}/o", "Hopper-v5"),
        ("gail expert sample --checkpoint {hnpz} --out {t}/x.npz", "expert_18traj.npz"),
        ("gail expert sample --checkpoint {hckpt} --out {t}/x.txt", ".npz"),
        ("gail ngsim evaluate --trajectories {scene} --policy x={hckpt} --out {t}/o", "Hopper-v5"),
        ("gail ngsim evaluate --trajectories {scene} --bc {d}/npz-named.pt --out {t}/o", "npz-named.pt"),
        ("gail ngsim bc --expert {hckpt} --out {t}/bc.pt", "not an expert file"),
        ("gail ngsim train --trajectories {scene} --expert {hnpz} --out {t}/o", "Hopper-v5"),
        ("gail ngsim extract --trajectories {scene} --out {t}/x.txt", ".npz"),
        ("gail sweep --algos gail --envs HalfCheetah-v5 --expert {hnpz} --out {t}/o", "Hopper-v5"),
    ],
    "valid but nothing usable": [
        ("preprocess clean {d}/empty.txt --out {t}/o", "empty"),
        ("preprocess clean {portal} --out {t}/o", "1,000 peachtree"),
        ("preprocess clean {d}/three.txt --out {t}/o --min-frames 10", "no rows left"),
        ("gail ngsim study --ngsim {d}/three.txt --out {t}/o --quiet", "train/test split"),
        ("gail ngsim study --ngsim {txt} --out {t}/o --quiet", "train/test split"),
        ("gail ngsim extract --trajectories {scene} --egos 99999 --out {t}/x.npz", "99999"),
        ("gail rollout --trajectories {scene} --ego 99999 --driver expert --seed 0 --fcd-output {t}/o/fcd.xml",
         "99999"),
    ],
}
CASES = [(cls, argv, frag) for cls, cases in CLASSES.items() for argv, frag in cases]


@pytest.mark.parametrize("cls, argv, fragment", CASES, ids=[f"{c}: {a.split(' --')[0]}" for c, a, _ in CASES])
def test_bad_input_exits_2_with_one_line_and_leaves_nothing(cls, argv, fragment, inputs, tmp_path, capsys):
    fmt = dict(d=inputs["dir"], t=tmp_path, ro=inputs["unwritable"], txt=TXT, portal=PORTAL, scene=SCENE,
               hckpt=HOPPER_CKPT, hnpz=HOPPER_NPZ)
    before = _snapshot(inputs["dir"], tmp_path)
    rc, lines = _run(argv, capsys, **fmt)
    assert rc == 2, lines
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in lines[0], lines
    assert fragment.format(**fmt) in lines[0], lines[0]
    assert _snapshot(inputs["dir"], tmp_path) == before  # nothing written, nothing left


# ---------------------------------------------------------------------------------------------
# resumes that change the run's inputs


def test_resume_with_another_expert_file_is_refused(inputs, tmp_path, capsys):
    """The run's expert bytes are in its checkpoint (SHA-256): a resume with a file of other
    content is refused, one with a byte-identical copy elsewhere is accepted."""
    run = tmp_path / "run"
    argv = "gail train --algo gail --env Hopper-v5 --expert {e} --out {run} --steps 600 " \
           "--set steps_per_iteration=200 --set num_envs=1 --set checkpoint_every=1"
    rc, lines = _run(argv, capsys, e=HOPPER_NPZ, run=run)
    assert rc == 0, lines
    a = inputs["arrays"]
    other = tmp_path / "other.npz"
    np.savez(other, **{**a, "observations": a["observations"] + 1.0})
    ckpt = (run / "checkpoint.pt").read_bytes()
    rc, lines = _run(argv + " --resume", capsys, e=other, run=run)
    assert rc == 2 and len(lines) == 1 and "content differs" in lines[0] and "other.npz" in lines[0], lines
    assert (run / "checkpoint.pt").read_bytes() == ckpt  # the run is untouched
    copy = tmp_path / "copy.npz"
    shutil.copy(HOPPER_NPZ, copy)
    rc, lines = _run(argv + " --resume", capsys, e=copy, run=run)  # the same bytes elsewhere: accepted
    assert rc == 0, lines


def test_resume_with_a_changed_config_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    argv = "gail expert train --env CartPole-v1 --out {run} --steps 400 --set steps_per_iteration=200 " \
           "--set num_envs=1 --set checkpoint_every=1"
    assert _run(argv, capsys, run=run)[0] == 0
    rc, lines = _run(argv.replace("--steps 400", "--steps 400 --set gamma=0.9") + " --resume", capsys, run=run)
    assert rc == 2 and len(lines) == 1 and "gamma" in lines[0], lines


# ---------------------------------------------------------------------------------------------
# whole or nothing, and a killed run's leftovers


def test_a_staged_output_set_appears_whole_or_not_at_all(tmp_path):
    out = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError), staged_dir(out) as stage:
        (stage / "a.txt").write_text("a")
        raise RuntimeError("the second file failed")
    assert not (tmp_path / "new").exists()  # the folders it created are gone too
    with staged_dir(out) as stage:
        (stage / "a.txt").write_text("a")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b")
    assert sorted(p.name for p in out.rglob("*")) == ["a.txt", "b.txt", "sub"]


def test_a_killed_writers_leftovers_are_removed_by_the_next_run(tmp_path):
    dead = _dead_pid()
    out = tmp_path / "out"
    out.mkdir()
    (out / f".staging-{dead}-abc").mkdir()
    (out / f".staging-{dead}-abc" / "half.parquet").write_text("half")
    (out / f".report.json.tmp-{dead}-xyz.json").write_text("{")
    (out / f".staging-{os.getpid()}-live").mkdir()  # a run of a live process is left alone
    (out / "results.csv").write_text("a user's file")
    gone = remove_leftovers(out)
    assert sorted(p.name for p in gone) == [f".report.json.tmp-{dead}-xyz.json", f".staging-{dead}-abc"]
    assert sorted(p.name for p in out.iterdir()) == [f".staging-{os.getpid()}-live", "results.csv"]


def test_a_killed_multi_stage_run_is_cleared_and_a_failed_one_leaves_nothing(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / INCOMPLETE_MARK).write_text(f"pid {_dead_pid()}\n")  # a study killed in its training stage
    (out / "data").mkdir()
    (out / "data" / "clean.parquet").write_text("x")
    (out / "split.json").write_text("{}")
    (out / "notes.txt").write_text("not the study's")
    with multi_stage_run(out, ("data", "split.json", "train")):
        assert not (out / "data").exists() and not (out / "split.json").exists()
        (out / "train").mkdir()
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "train"]  # finished: the mark is gone
    fresh = tmp_path / "fresh"
    with pytest.raises(ValueError), multi_stage_run(fresh, ("data",)):
        (fresh / "data").mkdir()
        raise ValueError("stage 3 failed")
    assert not fresh.exists()


def test_the_study_removes_what_a_killed_study_left(tmp_path, capsys):
    """A study that finds a killed study's mark removes its stages' outputs before it refuses or
    runs: here it then stops on its bad input, leaving the folder as the user had it."""
    out = tmp_path / "study"
    out.mkdir()
    (out / INCOMPLETE_MARK).write_text(f"pid {_dead_pid()}\n")
    (out / "experts.npz").write_text("half")
    (out / "REPORT.md").write_text("half")
    (out / "mine.txt").write_text("the user's")
    rc, lines = _run("gail ngsim study --ngsim {txt} --out {out} --quiet", capsys, txt=TXT, out=out)
    assert rc == 2 and len(lines) == 1, lines
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]


def _two_periods(path: Path) -> Path:
    """The real vehicle in 5:15-5:30 and a copy (id 4) a quarter hour later, in 5:30-5:45."""
    rows = [line.split() for line in TXT.read_text().splitlines()]
    later = [[("4" if i == 0 else str(int(v) + 900_000) if i == 3 else v) for i, v in enumerate(r)] for r in rows]
    path.write_text("\n".join(" ".join(r) for r in rows + later) + "\n")
    return path


def test_a_report_of_several_periods_is_written_whole_or_not_at_all(tmp_path, capsys):
    """Two periods cleaned; with one period's Parquet gone, no report of either is written."""
    raw = _two_periods(tmp_path / "two.txt")
    clean = tmp_path / "clean"
    rc, lines = _run("preprocess clean {raw} --out {clean} --no-report --quiet", capsys, raw=raw, clean=clean)
    assert rc == 0, lines
    assert sorted(p.name for p in clean.glob("*.parquet")) == ["trajectories-0515-0530.parquet",
                                                               "trajectories-0530-0545.parquet"]
    (clean / "trajectories-0530-0545.parquet").rename(tmp_path / "away.parquet")
    rc, lines = _run("preprocess report {raw} --cleaned {clean} --out {tmp}/rep", capsys, raw=raw, clean=clean,
                     tmp=tmp_path)
    assert rc == 2 and len(lines) == 1 and "0530-0545" in lines[0], lines
    assert not (tmp_path / "rep").exists()
    (tmp_path / "away.parquet").rename(clean / "trajectories-0530-0545.parquet")
    rc, lines = _run("preprocess report {raw} --cleaned {clean} --out {tmp}/rep", capsys, raw=raw, clean=clean,
                     tmp=tmp_path)
    assert rc == 0, lines
    assert sorted(p.name for p in (tmp_path / "rep").iterdir()) == ["report-0515-0530", "report-0530-0545"]


def _dead_pid() -> int:
    """The id of a process that has exited."""
    import subprocess
    import sys
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid
