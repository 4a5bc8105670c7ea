"""``benchmarks/plot_committed.py`` redraws a thesis figure from the committed files alone."""

from __future__ import annotations

from pathlib import Path

import pytest
from bench_scripts import load_script, run_main

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    return load_script("plot_committed")


def test_the_hopper_figure_is_drawn_from_the_committed_metrics_configs_and_results(script, monkeypatch, capsys,
                                                                                    tmp_path):
    out = tmp_path / "hopper.png"
    assert run_main(script, monkeypatch, "Hopper-v5", "--stems", "gail", "wgail-gp", "--out", str(out)) == 0
    assert out.stat().st_size > 10_000
    assert "gail s0, gail s1, gail s2, wgail-gp s0, wgail-gp s1, wgail-gp s2" in capsys.readouterr().out
    assert run_main(script, monkeypatch, "Hopper-v5", "--stems", "gail", "--out", str(out)) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err
    assert run_main(script, monkeypatch, "Hopper-v5", "--stems", "no-such-algo", "--out", str(tmp_path / "x.png")) == 2
    assert "no committed <stem>_s<N>_metrics.csv for ['no-such-algo']" in capsys.readouterr().err
    assert run_main(script, monkeypatch, "NoSuchEnv-v0") == 2
    assert "results.csv: missing" in capsys.readouterr().err
