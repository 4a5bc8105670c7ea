"""The command lines: ``ngsim-gail`` (this module) and ``ngsim-preprocess`` (:mod:`.preprocess`).

Each module of :data:`COMMAND_MODULES` exposes ``register(subparsers)``, which adds parsers whose
``func(args) -> int`` runs the command. Every command runs in
:func:`ngsim_gail.base.guard.run_guarded`: exit codes 0 success, 2 bad input, 1 a run that failed,
with one line on stderr for either error. The CLI modules parse arguments and print; the work is
done by the library functions they call.
"""

from __future__ import annotations

import importlib
import sys

from ngsim_gail.base.guard import Parser, run_command

COMMAND_MODULES = (
    "ngsim_gail.cli.demo",
    "ngsim_gail.cli.rollout",
    "ngsim_gail.cli.core",
    "ngsim_gail.cli.ngsim",
)


def build_parser() -> Parser:
    parser = Parser(prog="ngsim-gail",
                    description="Driver imitation on NGSIM I-80 in SUMO: GAIL, WGAIL, WGAIL-GP.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    return run_command(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
