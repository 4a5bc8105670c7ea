"""The ``ngsim-gail`` command line.

Each part of the project registers its own sub-commands: a module listed in
:data:`COMMAND_MODULES` exposes ``register(subparsers)``, which adds parsers whose
``func(args) -> int`` runs the command. Exit codes: 0 success, 2 bad input, 1 other failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys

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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
