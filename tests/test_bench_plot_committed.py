"""``benchmarks/plot_committed.py`` redraws a thesis figure from the committed files alone."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "benchmarks" / "plot_committed.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=REPO,
                          timeout=120)


def test_the_hopper_figure_is_drawn_from_the_committed_metrics_configs_and_results(tmp_path):
    out = tmp_path / "hopper.png"
    done = _run("Hopper-v5", "--stems", "gail", "wgail-gp", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 10_000
    assert "gail s0, gail s1, gail s2, wgail-gp s0, wgail-gp s1, wgail-gp s2" in done.stdout
    again = _run("Hopper-v5", "--stems", "gail", "--out", str(out))
    assert again.returncode == 2 and "exists" in again.stderr  # no silent overwrite
    missing = _run("Hopper-v5", "--stems", "no-such-algo", "--out", str(tmp_path / "x.png"))
    assert missing.returncode == 2 and "no committed <stem>_s<N>_metrics.csv for ['no-such-algo']" in missing.stderr
    assert _run("NoSuchEnv-v0").returncode == 2
