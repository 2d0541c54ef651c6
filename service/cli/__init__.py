"""The ``shm`` command line (CONTRACT.md, "Command line").

Each area registers its subcommands from its own module; the shared
behaviour (``--json``, exit codes, cable argument) lives in
:mod:`service.cli.common`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from service.cli import common, diag_cmds, ident_cmds, model_cmds, ops_cmds, study_cmds

_AREAS = (ops_cmds, model_cmds, ident_cmds, study_cmds, diag_cmds)


def build_parser() -> argparse.ArgumentParser:
    """The full ``shm`` parser with every area's subcommands."""
    parser = common.ArgumentParser(
        prog="shm",
        description="Stay-cable structural-health monitoring: model, identification, "
        "calibration, wind, dampers, sim-to-real diagnosis.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for area in _AREAS:
        area.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``shm``; returns the exit status (0 ok, 2 bad input, 1 other)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return common.run(args)


if __name__ == "__main__":  # python -m service.cli
    sys.exit(main())
