"""The guard every command-line entry point runs in, and its argument parser.

:func:`run_guarded` runs a command's body and turns the project's errors into one line on stderr
and an exit code: 2 for :class:`~ngsim_gail.base.errors.BadInputError` (and for an operating-system
error on a path the user gave, such as an unwritable ``--out``), 1 for
:class:`~ngsim_gail.base.errors.RunFailedError`, 130 for Ctrl-C. Any other exception is a bug: it
propagates with its traceback. :class:`Parser` makes argparse's own usage errors one line too.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

from .errors import NgsimGailError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def one_line(text: str) -> str:
    """``text`` with its line breaks folded, so an error is always a single line."""
    return " | ".join(part.strip() for part in str(text).splitlines() if part.strip())


def report(prog: str, message: str) -> None:
    print(f"{prog}: error: {one_line(message)}", file=sys.stderr, flush=True)


def run_guarded(body: Callable[[], int | None], prog: str) -> int:
    """Run ``body``; return its exit code, or report an expected error and return its code."""
    try:
        return int(body() or EXIT_OK)
    except NgsimGailError as exc:
        report(prog, str(exc))
        return exc.exit_code
    except OSError as exc:
        if exc.filename is None:  # not about a path: an unexpected fault, keep the traceback
            raise
        report(prog, f"{exc.filename}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        report(prog, "interrupted")
        return EXIT_INTERRUPTED


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (exit code 2), and whose commands
    (``set_defaults(func=...)``) remember their full name for :func:`run_command`'s messages."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")

    def set_defaults(self, **kwargs) -> None:
        if "func" in kwargs:
            kwargs.setdefault("command_prog", self.prog)
        super().set_defaults(**kwargs)


def run_command(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command's ``func(args)`` in :func:`run_guarded`; print
    help and return 2 when no command was chosen."""
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    return run_guarded(lambda: func(args), getattr(args, "command_prog", parser.prog))
