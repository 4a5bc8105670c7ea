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
from collections.abc import Callable

from .errors import NgsimGailError
from .schema import FRAME_S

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
    help and return 2 when no command was chosen. Usage errors and ``--help`` return argparse's
    exit code instead of raising ``SystemExit``, so that callers in-process get a code too."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    return run_guarded(lambda: func(args), getattr(args, "command_prog", parser.prog))


def _number(kind: type, test: Callable[[float], bool], expected: str) -> Callable[[str], int | float]:
    """An argparse ``type`` that parses ``kind`` and checks ``test``; a failure is a usage error
    naming the value and what was expected."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value
    parse.__name__ = expected  # argparse names the type in some messages
    return parse


seed = _number(int, lambda v: 0 <= v < 2**32, "a seed (an integer in [0, 2**32))")
positive_int = _number(int, lambda v: v >= 1, "an integer >= 1")
non_negative_int = _number(int, lambda v: v >= 0, "an integer >= 0")
positive_float = _number(float, lambda v: 0.0 < v < float("inf"), "a finite number > 0")
fraction = _number(float, lambda v: 0.0 < v < 1.0, "a number in (0, 1)")
frames_s = _number(float, lambda v: 0.0 <= v < float("inf") and abs(v / FRAME_S - round(v / FRAME_S)) < 1e-6,
                   f"seconds >= 0 in whole frames of {FRAME_S:g} s")
"""Seconds that must be a whole number of the data's frames (``round(value / FRAME_S)`` steps)."""


def agents_count(text: str) -> int | str:
    """``--agents``: ``all`` or a positive count."""
    if text == "all":
        return text
    try:
        return positive_int(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"expected a positive number or 'all', got {text!r}") from exc


def sizes(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated integers >= 1, e.g. layer sizes ``100,100``."""
    parts = [p.strip() for p in text.split(",")]
    if not parts or not all(p.isdigit() and int(p) >= 1 for p in parts):
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 1 (e.g. 100,100), got {text!r}")
    return tuple(int(p) for p in parts)


def file_name(*suffixes: str) -> Callable[[str], str]:
    """argparse type: a file name ending in one of ``suffixes`` (e.g. ``".npz"``), so that what is
    written is what its name says."""
    def parse(text: str) -> str:
        if not text.lower().endswith(suffixes):
            raise argparse.ArgumentTypeError(f"expected a file name ending in {' or '.join(suffixes)}, got {text!r}")
        return text
    parse.__name__ = f"a {'/'.join(suffixes)} file name"
    return parse
