"""Checkpoint files: one dict of tensors and plain values, written atomically, read weights-only.

A checkpoint holds everything a run needs to continue exactly (weights, optimiser states, observation
and reward statistics, RNG states, counters) and its config; :func:`ngsim_gail.core.policies.load_policy`
reads only the policy from one.
"""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.outputs import write_bytes

FORMAT = "ngsim-gail-checkpoint"
VERSION = 1


class CheckpointError(BadInputError):
    """A checkpoint file is missing, corrupt or not one of ours."""


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` to ``path`` via a temporary file and ``os.replace`` (a crash never leaves half a file)."""
    path = Path(path)
    buffer = io.BytesIO()
    torch.save({"format": FORMAT, "version": VERSION, **state}, buffer)
    write_bytes(path, buffer.getvalue())
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, pickle.UnpicklingError, EOFError, zipfile.BadZipFile, ValueError, OSError) as exc:
        raise CheckpointError(f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an ngsim-gail checkpoint (no format tag {FORMAT!r})")
    if state.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {state.get('version')}, this code reads {VERSION}")
    return state
