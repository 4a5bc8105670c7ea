"""Atomic file output: write to a temporary file beside the target, then ``os.replace`` it into place,
so that a crash or a kill never leaves a half-written result (and an old result stays until then)."""

from __future__ import annotations

import os
from pathlib import Path

from preprocessing.outputs import atomic_path as atomic_output  # one implementation for the project


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())
