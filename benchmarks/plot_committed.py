"""The thesis' learning-curve figures (Figures 4.2-4.4) from the committed files alone.

    .venv/bin/python benchmarks/plot_committed.py Walker2d-v5 [--stems gail wgail-gp] [--out FILE] [--force]

``ngsim-gail plot`` reads run directories, which do not outlive a machine. Each committed run
keeps what the figure needs under ``benchmarks/data/<env id>/``: ``<stem>_s<N>_metrics.csv`` (its
curve), ``<stem>_s0_config.json`` (the setting, the same for every seed) and its row of
``results.csv`` (the random and solved returns of the scaled axis). This script puts them back
together as run directories in a temporary folder and draws them with ``ngsim-gail plot``'s code,
by default into ``benchmarks/data/<env id>/imitation.png``. Stems: ``gail``, ``gail-gp``,
``gail-gru``, ``wgail``, ``wgail-gp`` (see ``bench_core_returns.committed_stem``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_core_returns import DATA, committed_stem

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.core.plot import plot_runs

METRICS_FILE = re.compile(r"^(?P<stem>[a-z-]+)_s(?P<seed>\d+)_metrics\.csv$")


class MissingData(BadInputError):
    """A committed env folder lacks a file the figure needs."""


def committed_runs(env_dir: Path, stems: list[str] | None) -> list[tuple[str, int, Path]]:
    """(stem, seed, metrics file) of every committed imitation run in ``env_dir``, or of ``stems``."""
    runs = []
    for path in sorted(env_dir.glob("*_s*_metrics.csv")):
        m = METRICS_FILE.match(path.name)
        if m and (stems is None or m["stem"] in stems):
            runs.append((m["stem"], int(m["seed"]), path))
    return runs


def rebuild_run(root: Path, env_dir: Path, results: pd.DataFrame, stem: str, seed: int, metrics: Path) -> Path:
    """A run directory (config.json, reference.json, metrics.csv) for one committed run."""
    config_file = env_dir / f"{stem}_s0_config.json"
    if not config_file.is_file():
        raise MissingData(f"{config_file}: missing; every committed setting needs its seed-0 config")
    config = {**json.loads(config_file.read_text()), "seed": seed}
    row = results[(results["stem"] == stem) & (results["seed"] == seed)]
    if row.empty:
        raise MissingData(f"{env_dir / 'results.csv'}: no row for {stem} seed {seed} (record it with "
                         "bench_core_returns.py --record)")
    ref = row.iloc[0]
    run = root / f"{stem}-s{seed}"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(config))
    (run / "reference.json").write_text(json.dumps({
        "env_id": config["env_id"], "random_return": float(ref["random_return"]),
        "expert_return": float(ref["expert_return"]), "solved_return": float(ref["solved_return"])}))
    (run / "metrics.csv").write_bytes(metrics.read_bytes())
    return run


def main() -> None:
    try:
        draw()
    except BadInputError as exc:  # a missing file, or an image that exists without --force
        print(f"plot_committed: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def draw() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("env_id", help="a folder of benchmarks/data, e.g. Walker2d-v5")
    ap.add_argument("--stems", nargs="+", help="only these settings (default: every committed one)")
    ap.add_argument("--out", type=Path, help="image file (default benchmarks/data/ENV/imitation.png)")
    ap.add_argument("--force", action="store_true", help="replace an existing image")
    args = ap.parse_args()
    env_dir = DATA / args.env_id
    if not (env_dir / "results.csv").is_file():
        raise MissingData(f"{env_dir}/results.csv: missing; expected a committed env folder")
    results = pd.read_csv(env_dir / "results.csv")
    results["stem"] = [committed_stem(a, s) for a, s in zip(results["algo"], results["settings"].fillna(""))]
    runs = committed_runs(env_dir, args.stems)
    if not runs:
        raise MissingData(f"{env_dir}: no committed <stem>_s<N>_metrics.csv"
                          + (f" for {args.stems}" if args.stems else ""))
    with tempfile.TemporaryDirectory() as tmp:
        dirs = [rebuild_run(Path(tmp), env_dir, results, stem, seed, path) for stem, seed, path in runs]
        out = plot_runs(dirs, args.out or env_dir / "imitation.png", force=args.force)
    print(f"{out}: " + ", ".join(f"{stem} s{seed}" for stem, seed, _ in runs))


if __name__ == "__main__":
    main()
