"""SUMO where a crash cannot take the caller down: one spawned worker process per job set.

libsumo runs SUMO inside the calling process, so a segmentation fault in SUMO kills whoever
called it. A :class:`Worker` builds a *runner* in a spawned process (``multiprocessing``'s spawn
context) from a picklable factory and its arguments, pickled once; each :meth:`Worker.run` sends
the runner one job's small inputs and returns what it returns (:meth:`Worker.call` calls one of its
methods). The process lives as long as the worker, so the runner's env is built once and reset per
job (~15 ms), not per job. :meth:`Worker.configure` calls the runner's ``configure`` now and again
in every fresh process, before its first job.

* A Python exception in the runner comes back and is raised in the caller (the worker's traceback
  as its cause); the worker goes on.
* When the process dies (a signal such as SIGSEGV, ``os._exit``), :meth:`Worker.run` raises
  :class:`WorkerDied` with its exit code and pid; the next :meth:`Worker.run` starts a fresh
  process from the same factory and arguments.
* :func:`run_retried` is the retry policy of evaluation and extraction: a job whose worker died
  runs once more in a fresh worker, and is given up after a second death.

The worker ignores SIGINT: Ctrl-C interrupts the caller, which ends the worker on its way out.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import sys
import traceback
from collections.abc import Callable
from typing import Any

from tqdm.auto import tqdm

CLOSE_TIMEOUT_S = 60.0
"""How long :meth:`Worker.close` waits for the runner to close (an env publishes its FCD file)."""


class WorkerDied(Exception):
    """The worker process died while it ran a job (``exitcode``: negative for a signal)."""

    def __init__(self, exitcode: int | None, pid: int | None):
        self.exitcode, self.pid = exitcode, pid
        how = (f"killed by signal {-exitcode} ({signal.Signals(-exitcode).name})"
               if exitcode is not None and exitcode < 0 and -exitcode in signal.valid_signals()
               else f"exit code {exitcode}")
        super().__init__(f"worker process {pid} died ({how})")


class RemoteTraceback(Exception):
    """The traceback of an exception raised in the worker (the cause of the one re-raised here)."""

    def __str__(self) -> str:
        return "\n" + str(self.args[0])


def _reply(conn, kind: str, value: Any, tb: str | None) -> None:
    try:
        conn.send((kind, value, tb))
    except Exception:  # an exception that does not pickle comes back as its text
        conn.send((kind, RuntimeError(repr(value)), tb))


def _serve(conn, payload: bytes) -> None:
    """The worker process: build the runner, then run each request until ``None`` or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        factory, args = pickle.loads(payload)
        runner = factory(*args)
    except Exception as exc:
        _reply(conn, "error", exc, traceback.format_exc())
        return
    _reply(conn, "ok", None, None)
    try:
        while True:
            try:
                request = conn.recv()
            except EOFError:
                break
            except Exception as exc:  # a request that does not unpickle here (a class only the caller has)
                _reply(conn, "error", exc, traceback.format_exc())
                continue
            if request is None:
                break
            method, args = request
            try:
                result = (runner if method is None else getattr(runner, method))(*args)
            except Exception as exc:
                _reply(conn, "error", exc, traceback.format_exc())
            else:
                _reply(conn, "ok", result, None)
    finally:
        close = getattr(runner, "close", None)
        if close is not None:
            close()
        conn.close()


class Worker:
    """A runner ``factory(*args)`` in a spawned process; :meth:`run` calls it (see module doc)."""

    def __init__(self, factory: Callable[..., Callable], *args):
        self._payload = pickle.dumps((factory, args), protocol=pickle.HIGHEST_PROTOCOL)
        self._proc = None
        self._conn = None
        self._config: tuple | None = None
        self.pid: int | None = None
        """The current worker process's id (that of the last one once it died or closed)."""
        self.started = 0
        """How many worker processes were started."""

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        here, there = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(there, self._payload), daemon=True, name="sumo-worker")
        proc.start()
        there.close()  # only the worker holds its end: its death is EOF here
        self._proc, self._conn, self.pid = proc, here, proc.pid
        self.started += 1
        try:
            self._receive()  # the runner is built
        except WorkerDied:
            raise
        except BaseException:  # it could not be built: the process has ended
            self._reap()
            raise
        if self._config is not None:
            self._request("configure", self._config)

    def _receive(self):
        try:
            kind, value, tb = self._conn.recv()
        except (EOFError, OSError):
            raise self._died() from None
        if kind == "error":
            raise value from RemoteTraceback(tb)
        return value

    def _died(self) -> WorkerDied:
        code = self._reap()
        return WorkerDied(code, self.pid)

    def _reap(self) -> int | None:
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if conn is not None:
            conn.close()
        if proc is None:
            return None
        proc.join(CLOSE_TIMEOUT_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
        return proc.exitcode

    @property
    def running(self) -> bool:
        """Whether a worker process is running (none before the first job and after a death)."""
        return self._proc is not None

    def _request(self, method: str | None, args: tuple):
        try:
            self._conn.send((method, args))
        except OSError:
            raise self._died() from None
        return self._receive()

    def call(self, method: str | None, *args):
        """The runner's ``method(*args)`` (its ``__call__`` when ``method`` is None), in the worker
        process (started now if there is none); :class:`WorkerDied` when the process died on it."""
        if self._proc is None:
            self._start()
        return self._request(method, args)

    def run(self, *args):
        """The runner's result for ``args``: :meth:`call` of its ``__call__``."""
        return self.call(None, *args)

    def configure(self, *args) -> None:
        """The runner's ``configure(*args)``, now if the process runs and in every fresh process
        before its first job (the process starts at the next job)."""
        self._config = args
        if self._proc is not None:
            self._request("configure", args)

    def close(self) -> None:
        """Let the runner close (its env publishes the last FCD file) and end the process."""
        if self._proc is None:
            return
        try:
            self._conn.send(None)
        except OSError:
            pass
        self._reap()

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def log_to_stderr(line: str) -> None:
    """The default ``log`` of :func:`run_retried`: one line on stderr, above any progress bar."""
    tqdm.write(line, file=sys.stderr)


def run_retried(worker: Worker, *args, what: str, attempts: int = 2,
                after_death: Callable[[WorkerDied], None] | None = None,
                log: Callable[[str], None] = log_to_stderr, method: str | None = None) -> tuple[Any, list[WorkerDied]]:
    """Run one job (``what`` names it in the log; the runner's ``method``, default its
    ``__call__``) on ``worker``, in a fresh process after each death, at most ``attempts`` times.
    Returns ``(result, deaths)``; ``result`` is None when the worker died every time.
    ``after_death`` is called with each death (to clean up what the dead process left); ``log``
    gets a line for each."""
    deaths: list[WorkerDied] = []
    for attempt in range(1, attempts + 1):
        try:
            return worker.call(method, *args), deaths
        except WorkerDied as died:
            deaths.append(died)
            if after_death is not None:
                after_death(died)
            then = "running it again in a fresh worker" if attempt < attempts else \
                f"given up after {attempts} crash{'es' if attempts > 1 else ''}"
            log(f"SUMO crashed: {died} in {what}; {then}")
    return None, deaths
