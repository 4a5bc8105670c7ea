"""A run whose numbers stopped being finite: raised where the check finds the NaN or inf."""

from __future__ import annotations

import torch

from ngsim_gail.base.errors import RunFailedError


class TrainingDiverged(RunFailedError):
    """A loss, reward, advantage, observation or parameter became NaN/inf; the run stops there.

    The trainer re-raises it with the iteration and the last good checkpoint, which it keeps.
    """


def check_parameters(module: torch.nn.Module, name: str) -> None:
    """Raise :class:`TrainingDiverged` unless every parameter of ``module`` is finite."""
    if not all(bool(torch.isfinite(p).all()) for p in module.parameters()):
        raise TrainingDiverged(f"{name} parameters contain NaN or inf")
