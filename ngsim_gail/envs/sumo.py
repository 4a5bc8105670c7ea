"""The process's one libsumo simulation: start once, reload per episode, FCD files written
atomically, always released.

libsumo holds a single simulation per process and a second ``start()`` silently replaces the
first, so :class:`SumoSession` records which session owns it. A session that loads while another
owns the simulation takes it over and marks the other as stopped, so the other env's next
``step`` fails loudly instead of reading someone else's traffic (gymnasium's ``check_env`` does
create a second env; parallel envs belong in separate processes).
``reset`` uses ``libsumo.load`` (a few milliseconds for the I-80 network) instead of a new process.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import libsumo

import sumo_networks as net
from ngsim_gail.base.errors import RunFailedError
from ngsim_gail.base.schema import FRAME_S

_owner: object | None = None
"""The object currently holding this process's libsumo simulation."""


def partial_fcd_path(final: str | Path, pid: int | None = None) -> Path:
    """Where SUMO writes the FCD file ``final`` while process ``pid`` (default this one) runs it."""
    final = Path(final)
    return final.with_name(f".{final.stem}.part-{os.getpid() if pid is None else int(pid)}{final.suffix}")


def remove_partial_fcd(directory: str | Path, pid: int) -> list[Path]:
    """Remove the unfinished FCD files that process ``pid`` left in ``directory`` (a process that
    died before it moved them into place); returns them."""
    mark = re.compile(rf"\.part-{int(pid)}(\.|$)")
    gone = [p for p in Path(directory).glob(f".*.part-{int(pid)}*") if mark.search(p.name)]
    for p in gone:
        p.unlink(missing_ok=True)
    return gone


class SumoStartError(RunFailedError):
    """SUMO could not start or load a simulation; the message holds the options used."""


def base_options(net_file: str | Path = net.I80_NET) -> list[str]:
    """SUMO options shared by every episode and by the benchmark's bare replay.

    No teleports; collisions are not SUMO's business (the env detects the ego's from geometry,
    and NGSIM's tracking overlaps between replayed vehicles would only flood the log).
    """
    return ["-n", str(net_file), "--step-length", str(FRAME_S), "--time-to-teleport", "-1",
            "--collision.action", "none", "--no-step-log", "true", "--duration-log.disable", "true",
            "--no-warnings", "true"]


class SumoSession:
    """Owner of libsumo in this process for one environment.

    :meth:`load` starts SUMO on first use and reloads it afterwards; each load may write its own
    FCD file, which SUMO writes to a temporary name and which is moved into place (``os.replace``)
    once SUMO has closed it, at the next load or at :meth:`close`.
    """

    def __init__(self):
        self.running = False
        self._pending: tuple[Path, Path] | None = None  # (temporary FCD file, final path)

    def load(self, begin_s: float, seed: int, extra: list[str] | None = None,
             fcd_path: str | Path | None = None, net_file: str | Path = net.I80_NET) -> None:
        """(Re)load the simulation beginning at ``begin_s`` (s)."""
        global _owner
        previous = _owner if _owner is not self else None
        options = base_options(net_file) + ["--begin", f"{begin_s:.3f}", "--seed", str(int(seed))]
        # an extra option replaces ours of the same name (SUMO refuses an option given twice)
        for name in (tok for tok in (extra or []) if tok.startswith("-")):
            if name in options:
                i = options.index(name)
                del options[i:i + 2]
        tmp = None
        if fcd_path is not None:
            final = Path(fcd_path)
            final.parent.mkdir(parents=True, exist_ok=True)
            tmp = partial_fcd_path(final)
            options += ["--fcd-output", str(tmp), "--fcd-output.acceleration", "true"]
        options += list(extra or [])
        try:
            if self.running or previous is not None:
                libsumo.load(options)  # closes the previous run's outputs
            else:
                libsumo.start(["sumo"] + options)
        except libsumo.TraCIException as exc:
            if previous is not None:
                previous.running = False
                previous._publish_pending()
            if self.running or previous is not None:
                try:
                    libsumo.close()
                except libsumo.TraCIException:
                    pass
            self.running = False
            _owner = None
            self._publish_pending()
            if tmp is not None:
                tmp.unlink(missing_ok=True)
            raise SumoStartError(f"SUMO could not start with options {options}: {exc}") from exc
        if previous is not None:
            previous.running = False
            previous._publish_pending()
        self.running = True
        _owner = self
        self._publish_pending()
        self._pending = (tmp, Path(fcd_path)) if tmp is not None else None

    def close(self) -> None:
        """Release libsumo (idempotent) and move a finished FCD file into place."""
        global _owner
        if self.running and _owner is self:
            try:
                libsumo.close()
            finally:
                self.running = False
                _owner = None
        self._publish_pending()

    def _publish_pending(self) -> None:
        if self._pending is not None:
            tmp, final = self._pending
            self._pending = None
            if tmp.exists():
                os.replace(tmp, final)
