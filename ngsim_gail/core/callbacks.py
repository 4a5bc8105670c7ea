"""Extension points of the training loop, in the style of Stable-Baselines3's callbacks.

``Trainer.train(callbacks=[...])`` calls, in this order:

* ``on_training_start(trainer)`` once, after the run's reference returns exist and before the first
  iteration of this call (also when the run resumes);
* ``on_iteration(trainer, rollout, row)`` after every iteration, once its metrics ``row`` is appended to
  ``metrics.csv`` and before the iteration's line is logged. ``rollout`` is the iteration's
  :class:`~ngsim_gail.core.rollout.Rollout`, with the vector env's info of every step
  (``rollout.infos``, ``rollout.step_info(key)``). A returned string is appended to the logged line
  (after ``"  | "``); ``None`` leaves it as it is;
* ``on_checkpoint(trainer, path)`` after each checkpoint is written to ``path``;
* ``on_training_end(trainer)`` once, when the loop stops (finished, diverged or failed), before the
  envs are closed.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pathlib import Path

    from ngsim_gail.core.rollout import Rollout
    from ngsim_gail.core.trainer import Trainer


class Callback:
    """Base class: every method does nothing; override those you need."""

    def on_training_start(self, trainer: Trainer) -> None:
        pass

    def on_iteration(self, trainer: Trainer, rollout: Rollout, row: dict[str, float]) -> str | None:
        return None

    def on_checkpoint(self, trainer: Trainer, path: Path) -> None:
        pass

    def on_training_end(self, trainer: Trainer) -> None:
        pass


class CallbackList(Callback):
    """Several callbacks called in order; ``on_iteration`` joins their notes with ``"  | "``."""

    def __init__(self, callbacks: Iterable[Callback] = ()):
        self.callbacks = list(callbacks)

    def on_training_start(self, trainer: Trainer) -> None:
        for cb in self.callbacks:
            cb.on_training_start(trainer)

    def on_iteration(self, trainer: Trainer, rollout: Rollout, row: dict[str, float]) -> str | None:
        notes = [note for cb in self.callbacks if (note := cb.on_iteration(trainer, rollout, row)) is not None]
        return "  | ".join(notes) if notes else None

    def on_checkpoint(self, trainer: Trainer, path: Path) -> None:
        for cb in self.callbacks:
            cb.on_checkpoint(trainer, path)

    def on_training_end(self, trainer: Trainer) -> None:
        for cb in self.callbacks:
            cb.on_training_end(trainer)
