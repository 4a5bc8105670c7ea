"""The ``ngsim-gail`` command line.

Each part of the project registers its own sub-commands: a module listed in
:data:`COMMAND_MODULES` exposes ``register(subparsers)``, which adds parsers whose
``func(args) -> int`` runs the command. Exit codes: 0 success, 2 bad input, 1 other failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Any, Callable

COMMAND_MODULES = (
    "ngsim_gail.main_job",
    "ngsim_gail.envs.cli",
    "ngsim_gail.core.cli",
    "ngsim_gail.ngsim.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ngsim-gail",
        description="Driver imitation on NGSIM I-80 in SUMO: GAIL, WGAIL, WGAIL-GP.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # that part is not built yet; its commands are simply absent
                continue
            raise
        module.register(sub)
    return parser


def dispatch(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen command's ``func``; help and exit code 2 without one."""
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


def exit_code(run: Callable[[], Any], bad_input: tuple[type[BaseException], ...],
              failure: tuple[type[BaseException], ...] = (), prefix: str = "error") -> int:
    """Run a command body; bad input prints one line and gives 2, an expected failure 1."""
    try:
        return int(run() or 0)
    except bad_input as exc:
        print(f"{prefix}: {exc}", file=sys.stderr)
        return 2
    except failure as exc:
        print(f"{prefix}: {exc}", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    return dispatch(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
