"""Atomic, non-clobbering output writing.

Every file the project writes goes through :func:`atomic_path`: the writer fills a temporary file
beside the target, which is flushed to disk and then renamed over the target (``os.replace``), so a
crash or a kill never leaves a half-written result, and an old result stays whole until then.
:func:`refuse_existing` is the one check before writing that an output is not overwritten without
``--force``; :func:`staged_dir` makes a set of files appear together or not at all.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import BadInputError, OutputExistsError

_UMASK = os.umask(0o022)
os.umask(_UMASK)

STAGING_PREFIX = ".staging-"
"""Name prefix of :func:`staged_dir`'s hidden folders (a killed run's leftovers carry it)."""


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes (to tell whether a run's input changed)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def refuse_existing(paths: Iterable[Path], force: bool, hint: str = "pass --force to overwrite it") -> None:
    """Raise :class:`OutputExistsError` for the first of ``paths`` that exists, unless ``force``."""
    if force:
        return
    for p in paths:
        if Path(p).exists():
            raise OutputExistsError(Path(p), hint)


def refuse_occupied_dir(path: Path, force: bool) -> None:
    """Raise :class:`OutputExistsError` when the run directory ``path`` already holds files, unless
    ``force`` (a run there is continued with ``--resume`` or replaced with ``--force``)."""
    path = Path(path)
    if not force and path.is_dir() and any(path.iterdir()):
        raise OutputExistsError(path, "pass --resume to continue it or --force to start over",
                                what="already holds a run")


def ensure_dir(path: Path) -> Path:
    """Create the output folder ``path`` (and its parents) if needed; a path that cannot be a
    folder (a file is in the way, no permission) is a :class:`BadInputError` naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInputError(f"{path}: cannot be used as an output folder ({exc.strerror or exc})") from exc
    return path


def _fsync_path(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine (a leftover's writer may still be running)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _remove_path(p: Path) -> None:
    """Remove a file or a folder tree, whichever ``p`` is (gone already is fine)."""
    if p.is_dir():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)


_LEFTOVER = re.compile(r"^\.(?:staging-|.+\.tmp-)(\d+)-")


def remove_leftovers(directory: Path) -> list[Path]:
    """Remove from ``directory`` the temporary files and staging folders of :func:`atomic_path` and
    :func:`staged_dir` whose process is gone (a killed run's); returns them. Their names carry
    the writer's process id, so a run still writing is left alone."""
    directory = Path(directory)
    gone = []
    try:
        entries = list(directory.iterdir())
    except OSError:
        return gone
    for p in entries:
        m = _LEFTOVER.match(p.name)
        if m and not pid_alive(int(m[1])):
            _remove_path(p)
            gone.append(p)
    return gone


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is synced to disk and replaces
    ``path``, on error it is removed. A killed writer's temporary files there are removed first."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(path.parent)
    # the temporary name ends with the target's suffix, so writers that pick a format from the
    # extension (matplotlib's savefig, for one) write the right one
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-{os.getpid()}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; give outputs the usual mode
        _fsync_path(tmp)
        os.replace(tmp, path)
        _fsync_path(path.parent, directory=True)  # the rename itself survives a power cut
    finally:
        if tmp.exists():
            tmp.unlink()


def _created_dirs(path: Path) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first."""
    missing = []
    for p in (path, *path.parents):
        if p.exists():
            break
        missing.append(p)
    return missing


def _remove_if_empty(dirs: list[Path]) -> None:
    for d in dirs:  # deepest first
        try:
            d.rmdir()
        except OSError:
            return


@contextmanager
def staged_dir(out_dir: Path) -> Iterator[Path]:
    """Yield a hidden staging folder inside ``out_dir``; on success every file written there is
    moved into ``out_dir`` (same relative path, ``os.replace``), on error nothing is, and the
    folders this call created are removed again. A killed run's staging folders are removed first."""
    out_dir = Path(out_dir)
    created = _created_dirs(out_dir)
    ensure_dir(out_dir)
    remove_leftovers(out_dir)
    stage = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=out_dir))
    ok = False
    try:
        yield stage
        for src in sorted(p for p in stage.rglob("*") if p.is_file()):
            dst = out_dir / src.relative_to(stage)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        ok = True
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if not ok:
            _remove_if_empty(created)


INCOMPLETE_MARK = ".incomplete"
"""Written into a multi-stage run's folder while it runs (see :func:`multi_stage_run`)."""


def _remove_names(out_dir: Path, names: Iterable[str]) -> None:
    for name in names:
        _remove_path(Path(out_dir) / name)


def remove_killed_run(out_dir: Path, outputs: Iterable[str]) -> bool:
    """If ``out_dir`` holds :data:`INCOMPLETE_MARK` of a run that is gone (killed), remove that
    run's ``outputs`` and the mark; returns whether it did. Call it before refusing existing
    outputs, so that a killed run's leftovers do not block the next run."""
    mark = Path(out_dir) / INCOMPLETE_MARK
    if not mark.exists():
        return False
    try:
        pid = int(mark.read_text().split()[1])
    except (OSError, IndexError, ValueError):  # an unreadable mark is no live writer's
        pid = -1
    if pid_alive(pid) and pid != os.getpid():
        raise OutputExistsError(Path(out_dir), f"process {pid} is writing there", what="is in use")
    _remove_names(out_dir, outputs)
    mark.unlink(missing_ok=True)
    return True


@contextmanager
def multi_stage_run(out_dir: Path, outputs: Iterable[str]) -> Iterator[Path]:
    """A run that writes ``outputs`` (names inside ``out_dir``) stage by stage.

    While it runs, ``out_dir`` holds :data:`INCOMPLETE_MARK` (with its process id). A run that
    finds the mark of a killed one first removes that run's ``outputs``
    (:func:`remove_killed_run`). A run that fails removes the ``outputs`` it added and the
    folders it created, so a failure leaves nothing behind; a finished run's outputs remain.
    """
    out_dir = Path(out_dir)
    names = list(outputs)
    created = _created_dirs(out_dir)
    ensure_dir(out_dir)
    remove_killed_run(out_dir, names)
    remove_leftovers(out_dir)
    before = {n for n in names if (out_dir / n).exists()}
    mark = out_dir / INCOMPLETE_MARK
    write_text(mark, f"pid {os.getpid()}\n")
    ok = False
    try:
        yield out_dir
        ok = True
    finally:
        mark.unlink(missing_ok=True)
        if not ok:
            _remove_names(out_dir, [n for n in names if n not in before])
            _remove_if_empty(created)


def write_bytes(path: Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=json_default) + "\n")


def json_default(o):
    # numpy scalars and paths appear in configs and counts
    if hasattr(o, "item"):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, (set, tuple)):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
