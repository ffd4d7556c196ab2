"""The ``rd2`` command line: one subcommand per module in :mod:`sb3_rd2.commands`.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
Heavy imports (torch, pybullet) happen inside ``run`` so that ``rd2 --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMANDS = ("train", "evaluate", "compare", "pbt", "zoo", "bench", "demo")


class _OneLineErrorParser(argparse.ArgumentParser):
    """Argument errors as a single line on stderr, exit code 2 (argparse's code, without the usage block)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every subcommand registered."""
    from sb3_rd2 import __version__

    parser = _OneLineErrorParser(
        prog="rd2",
        description="Train, evaluate, compare and tune RD2 on force-guided assembly tasks.",
    )
    parser.add_argument("--version", action="version", version=f"sb3-rd2 {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineErrorParser)
    subparsers.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"sb3_rd2.commands.{name}")
        # argparse %-formats help strings but not descriptions
        sub = subparsers.add_parser(name, help=module.HELP.replace("%", "%%"), description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rd2`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C: one line, not a traceback; 130 is the shell's code for SIGINT
        print(f"rd2 {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
