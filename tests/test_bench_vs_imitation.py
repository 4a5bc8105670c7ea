"""``benchmarks/bench_vs_imitation.py``'s closing table, printed again from a committed ``results.json``
(``--summary``); the training itself is a benchmark, not a test."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from bench_scripts import load_script, run_main

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    return load_script("bench_vs_imitation")


def _results(ours_hit: bool, theirs_hit: bool) -> dict:
    ours = [{"env_steps": 250_000, "train_wall_s": 50.0, "eval_return": 900.0 + 2000.0 * ours_hit}]
    theirs = [{"env_steps": 253_952, "train_wall_s": 120.0, "eval_return": 100.0},
              {"env_steps": 503_808, "train_wall_s": 240.0, "eval_return": 100.0 + 2000.0 * theirs_hit}]
    return {"ours": {"evaluations": ours, "reached": ours[0] if ours_hit else None},
            "imitation": {"evaluations": theirs, "reached": theirs[1] if theirs_hit else None}}


def test_ratio_when_both_reach(script):
    lines = script.summary(_results(True, True))
    assert lines[-1].startswith("wall-time ratio ours / imitation: 0.208 (1/4.80); env steps ratio 0.496")


def test_bound_when_only_ours_reaches(script):
    lines = script.summary(_results(True, False))
    assert "not reached" in lines[2]
    assert lines[-1].startswith("wall-time ratio ours / imitation < 0.208 (1/4.80)")
    assert "after 503808 env steps, 240.0 s" in lines[-1]


def test_no_ratio_when_ours_misses(script):
    lines = script.summary(_results(False, True))
    assert not any("ratio" in line for line in lines)


def test_summary_flag_reads_a_committed_run(script, monkeypatch, capsys):
    committed = REPO / "benchmarks" / "data" / "Hopper-v5" / "vs_imitation" / "results.json"
    assert run_main(script, monkeypatch, "--summary", str(committed)) == 0
    out = capsys.readouterr().out
    assert "wall-time ratio ours / imitation: 0.310 (1/3.23)" in out


def test_summary_flag_refuses_bad_files(script, monkeypatch, capsys, tmp_path):
    assert run_main(script, monkeypatch, "--summary", str(tmp_path / "missing.json")) == 2
    assert "cannot read" in capsys.readouterr().err
    bad = tmp_path / "results.json"
    bad.write_text(json.dumps({"ours": {"evaluations": []}}))
    assert run_main(script, monkeypatch, "--summary", str(bad)) == 2
    assert "not a results.json" in capsys.readouterr().err
