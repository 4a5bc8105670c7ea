"""Errors that the command line turns into exit code 2 and one readable line."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input: names the file, the line (1-based, when known), the field and what was expected."""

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


class OutputExistsError(FileExistsError):
    """An output would overwrite an existing file and ``--force`` was not given."""

    def __init__(self, path: Path):
        self.path = Path(path)
        super().__init__(f"{self.path}: output exists; pass --force to overwrite it")
