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


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is synced to disk and replaces
    ``path``, on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the temporary name ends with the target's suffix, so writers that pick a format from the
    # extension (matplotlib's savefig, for one) write the right one
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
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


@contextmanager
def staged_dir(out_dir: Path) -> Iterator[Path]:
    """Yield a hidden staging folder inside ``out_dir``; on success every file written there is
    moved into ``out_dir`` (same relative path, ``os.replace``), on error nothing is."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_dir))
    try:
        yield stage
        for src in sorted(p for p in stage.rglob("*") if p.is_file()):
            dst = out_dir / src.relative_to(stage)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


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
