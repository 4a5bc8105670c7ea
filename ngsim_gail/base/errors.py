"""The project's errors: one base class, a bad-input family and a run-failure family.

Every error the project raises on purpose derives from :class:`NgsimGailError`, through one of:

- :class:`BadInputError` (exit code 2): what the user gave cannot be used (a file, an option, a
  run directory, a checkpoint); the message names the file, line, field or value and what was
  expected, and nothing was written;
- :class:`RunFailedError` (exit code 1): the input was fine but the run failed (SUMO crashed,
  training diverged).

:func:`ngsim_gail.base.guard.run_guarded` turns both into one line on stderr and the exit code;
any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class NgsimGailError(Exception):
    """Base class of every error the project raises on purpose."""

    exit_code = 1


class BadInputError(NgsimGailError, ValueError):
    """The user's input (file, option, directory, checkpoint) cannot be used: exit code 2."""

    exit_code = 2


class RunFailedError(NgsimGailError, RuntimeError):
    """A run with valid input failed (a simulator fault, a diverged training): exit code 1."""

    exit_code = 1


class InputError(BadInputError):
    """Bad input in a file: names the file, the line (1-based, when known), the field and what was
    expected."""

    def __init__(self, path, expected: str, *, line: int | None = None, field: str | None = None,
                 got: str | None = None):
        self.path = str(path)
        self.line = line
        self.field = field
        self.expected = expected
        self.got = got
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path
        if self.line is not None:
            where += f": line {self.line}"
        if self.field is not None:
            where += f", field {self.field}"
        text = f"{where}: expected {self.expected}"
        if self.got is not None:
            text += f", got {self.got}"
        return text


class OutputExistsError(BadInputError, FileExistsError):
    """An output would overwrite an existing file and ``--force`` was not given."""

    def __init__(self, path: Path, hint: str = "pass --force to overwrite it", what: str = "output exists"):
        self.path = Path(path)
        super().__init__(f"{self.path}: {what}; {hint}")
