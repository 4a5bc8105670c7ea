"""A grid of runs, algorithms × envs × seeds: local worker processes, or tasks on a Ray cluster.

Every run of the grid is a :class:`Job`: a :class:`~ngsim_gail.core.config.Config` trained into
``OUT/ALGO-ENV-sSEED`` by the same :class:`~ngsim_gail.core.trainer.Trainer` as a single
``ngsim-gail train`` (or ``expert train`` for ``trpo``), so a sweep's runs can be resumed, plotted
and inspected one by one. Locally each run is a fresh worker process (``workers`` at a time; its
output goes to ``OUT/ALGO-ENV-sSEED.log``). With ``ray_address`` each run is a Ray task (one CPU
each): ``local`` starts a private single-node Ray instance on this machine; any other value is
passed to ``ray.init(address=...)``, e.g. ``auto`` or ``ray://head:10001``. A cluster needs this
package and the expert files at the same paths on every node (e.g. a shared file system); run
directories are written by the workers.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import socket
import sys
import traceback
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.guard import EXIT_FAILED, run_guarded
from ngsim_gail.core.config import ALGOS, Config, build_config
from ngsim_gail.core.rollout import base_env_id, same_env


class SweepError(BadInputError):
    """The grid or its expert files are ill-specified."""


@dataclass(frozen=True)
class Job:
    """One run of a sweep: its config, directory, expert file and how to treat an existing run."""

    config: Config
    run_dir: Path
    expert: str | None
    resume: bool = False
    force: bool = False

    @property
    def log_path(self) -> Path:
        return self.run_dir.parent / f"{self.run_dir.name}.log"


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
         steps: int | None = None, overrides: list[str] | None = None, force: bool = False,
         resume: bool = False) -> list[Job]:
    """The :class:`Job` of every run of the grid; every config is built (and checked) here."""
    for algo in algos:
        if algo not in ALGOS:
            raise SweepError(f"unknown algo {algo!r}: expected one of {', '.join(ALGOS)}")
    from ngsim_gail.core.expert_data import load_expert_data

    jobs = []
    checked: set[tuple[str, str]] = set()
    for algo, env, seed in itertools.product(algos, envs, seeds):
        expert = None
        if algo != "trpo":
            if env not in experts:
                raise SweepError(f"no expert file for env {env!r} (give --expert {env}=FILE)")
            if not Path(experts[env]).is_file():
                raise SweepError(f"expert file {experts[env]} for {env} does not exist")
            expert = str(Path(experts[env]).resolve())
            if (expert, env) not in checked:  # before any worker starts: a bad file fails the sweep, not its runs
                data = load_expert_data(expert)
                if not same_env(data.env_id, env):
                    raise SweepError(f"{experts[env]}: expert data is for env {data.env_id!r}, not {env!r}")
                checked.add((expert, env))
        config = build_config(algo, env, seed, steps=steps, overrides=overrides)
        jobs.append(Job(config, Path(out) / f"{algo}-{base_env_id(env)}-s{seed}", expert, resume, force))
    return jobs


@contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (file descriptors 1 and 2, so child processes' output
    too) to ``path`` for the duration, then restore them."""
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "w") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def run_job(job: Job) -> int:
    """Train one job, its output in :attr:`Job.log_path`; returns its exit code (0 done, 2 bad
    input, 1 failed; an unexpected error is logged with its traceback and gives 1)."""
    from ngsim_gail.core.trainer import Trainer  # torch and the envs load in the worker only

    with _output_to(job.log_path):
        print(f"run {job.run_dir}: {job.config.algo} on {job.config.env_id}, seed {job.config.seed}", flush=True)
        def train() -> int:
            if job.resume:
                Trainer.resume(job.run_dir, job.config, expert=job.expert).train()
            else:
                Trainer.new(job.config, job.run_dir, expert=job.expert, force=job.force).train()
            return 0

        try:
            return run_guarded(train, f"sweep {job.run_dir.name}")
        except Exception:  # a bug in one run must not take the others down; its traceback is logged
            traceback.print_exc()
            return EXIT_FAILED


def _run_local(jobs: list[Job], workers: int) -> list[int]:
    context = multiprocessing.get_context("spawn")  # a fresh interpreter per run: no inherited state
    with ProcessPoolExecutor(max(1, workers), mp_context=context, max_tasks_per_child=1) as pool:
        futures = []
        for job in jobs:
            futures.append(pool.submit(run_job, job))
            print(f"queued {job.run_dir} (log {job.log_path})", flush=True)
        codes = []
        for job, future in zip(jobs, futures):
            try:
                codes.append(int(future.result()))
            except Exception as exc:  # the worker process died (e.g. a segfault in a simulator)
                print(f"{job.run_dir}: worker died: {exc!r}", flush=True)
                codes.append(EXIT_FAILED)
            print(f"finished {job.run_dir}: exit {codes[-1]}", flush=True)
    return codes


RAY_CONNECT_TIMEOUT_S = 10.0


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Refuse, within ``timeout_s``, a Ray address ``HOST:PORT`` or ``ray://HOST:PORT`` where nothing
    listens (``ray.init`` itself retries for minutes). ``auto`` and ``local`` pass."""
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise SweepError(f"--ray-address {address!r}: expected HOST:PORT, ray://HOST:PORT, auto or local")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise SweepError(f"--ray-address {address}: no Ray head answers there "
                         f"({exc.strerror or exc.__class__.__name__}, within {timeout_s:g} s)") from None


def _run_ray(jobs: list[Job], address: str, workers: int) -> list[int]:
    import ray

    if address == "local":
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address)  # run_sweep has checked that it answers
    try:
        task = ray.remote(num_cpus=1)(run_job)
        return [int(c) for c in ray.get([task.remote(job) for job in jobs])]
    finally:
        ray.shutdown()


def run_sweep(algos: list[str], envs: list[str], seeds: list[int], experts: list[str], out: Path,
              workers: int = 2, ray_address: str | None = None, steps: int | None = None,
              overrides: list[str] | None = None, force: bool = False, resume: bool = False) -> list[dict]:
    """Run the grid; one record (run directory, algo, env, seed, exit code) per run."""
    jobs = grid(algos, envs, seeds, parse_experts(experts, envs), Path(out), steps, overrides, force, resume)
    if ray_address:
        check_ray_address(ray_address)
    codes = _run_ray(jobs, ray_address, workers) if ray_address else _run_local(jobs, workers)
    return [{"run_dir": str(j.run_dir), "algo": j.config.algo, "env_id": j.config.env_id, "seed": j.config.seed,
             "returncode": c} for j, c in zip(jobs, codes)]
