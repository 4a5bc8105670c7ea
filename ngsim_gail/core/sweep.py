"""A grid of runs, algorithms × envs × seeds: local parallel processes, or tasks on a Ray cluster.

Every run is an ordinary ``ngsim-gail train`` (or ``expert train`` for ``trpo``; launched as
``python -m ngsim_gail.core.cli``) into
``OUT/ALGO-ENV-sSEED``, so a sweep's runs can be resumed, plotted and inspected one by one. Locally each
run is a child process (``--workers`` at a time; its output goes to ``OUT/ALGO-ENV-sSEED.log``). With
``--ray-address`` each run is a Ray task (one CPU each) calling the same command line in a Ray worker:
``local`` starts a private single-node Ray instance on this machine (Ray >= 2.x has no in-process
``local_mode`` any more; this is how the tests run it); any other value is passed to
``ray.init(address=...)``, e.g. ``auto`` or ``ray://head:10001``. A cluster needs this package and the
expert files at the same paths on every node (e.g. a shared file system); run directories are written
by the workers.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from pathlib import Path

from ngsim_gail.core.config import ALGOS


class SweepError(ValueError):
    """The grid or its expert files are ill-specified."""


def parse_experts(specs: list[str], envs: list[str]) -> dict[str, str]:
    """``ENV=FILE`` pairs, or a single ``FILE`` used for every env."""
    experts: dict[str, str] = {}
    for spec in specs:
        env, sep, path = spec.partition("=")
        if not sep:
            if len(specs) != 1:
                raise SweepError(f"--expert {spec!r}: use ENV=FILE when giving several expert files")
            return {e: spec for e in envs}
        experts[env] = path
    return experts


def grid(algos: list[str], envs: list[str], seeds: list[int], experts: dict[str, str], out: Path,
         steps: int | None, overrides: list[str] | None, force: bool, resume: bool
         ) -> list[tuple[Path, list[str]]]:
    """(run directory, ngsim-gail argv) for every run of the grid."""
    for algo in algos:
        if algo not in ALGOS:
            raise SweepError(f"unknown algo {algo!r}: expected one of {', '.join(ALGOS)}")
    runs = []
    for algo, env, seed in itertools.product(algos, envs, seeds):
        run_dir = out / f"{algo}-{env.rpartition(':')[2]}-s{seed}"
        argv = ["expert", "train"] if algo == "trpo" else ["train", "--algo", algo]
        if algo != "trpo":
            if env not in experts:
                raise SweepError(f"no expert file for env {env!r} (give --expert {env}=FILE)")
            if not Path(experts[env]).is_file():
                raise SweepError(f"expert file {experts[env]} for {env} does not exist")
            argv += ["--expert", str(Path(experts[env]).resolve())]
        argv += ["--env", env, "--seed", str(seed), "--out", str(run_dir)]
        if steps:
            argv += ["--steps", str(steps)]
        for pair in overrides or []:
            argv += ["--set", pair]
        if force:
            argv.append("--force")
        if resume:
            argv.append("--resume")
        runs.append((run_dir, argv))
    return runs


def _run_local(runs: list[tuple[Path, list[str]]], workers: int) -> list[int]:
    pending = list(enumerate(runs))
    running: dict[int, tuple[subprocess.Popen, object]] = {}
    codes: list[int] = [0] * len(runs)
    while pending or running:
        while pending and len(running) < max(1, workers):
            i, (run_dir, argv) = pending.pop(0)
            run_dir.parent.mkdir(parents=True, exist_ok=True)
            log = open(run_dir.parent / f"{run_dir.name}.log", "w")
            proc = subprocess.Popen([sys.executable, "-m", "ngsim_gail.core.cli", *argv], stdout=log,
                                    stderr=subprocess.STDOUT)
            print(f"started {run_dir} (pid {proc.pid})", flush=True)
            running[i] = (proc, log)
        for i, (proc, log) in list(running.items()):
            if proc.poll() is not None:
                log.close()
                codes[i] = proc.returncode
                print(f"finished {runs[i][0]}: exit {proc.returncode}", flush=True)
                del running[i]
        time.sleep(0.2)
    return codes


def _cli_in_worker(argv: list[str]) -> int:
    from ngsim_gail.core.cli import main

    return main(argv)


def _run_ray(runs: list[tuple[Path, list[str]]], address: str, workers: int) -> list[int]:
    import ray

    if address == "local":
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address)
    try:
        task = ray.remote(num_cpus=1)(_cli_in_worker)
        return list(ray.get([task.remote(argv) for _, argv in runs]))
    finally:
        ray.shutdown()


def run_sweep(algos: list[str], envs: list[str], seeds: list[int], experts: list[str], out: Path,
              workers: int = 2, ray_address: str | None = None, steps: int | None = None,
              overrides: list[str] | None = None, force: bool = False, resume: bool = False) -> list[dict]:
    runs = grid(algos, envs, seeds, parse_experts(experts, envs), Path(out), steps, overrides, force, resume)
    codes = _run_ray(runs, ray_address, workers) if ray_address else _run_local(runs, workers)
    return [{"run_dir": str(d), "argv": argv, "returncode": int(c)} for (d, argv), c in zip(runs, codes)]
