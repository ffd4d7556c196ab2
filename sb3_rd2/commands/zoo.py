"""``rd2 zoo``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "zoo (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 zoo``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 zoo``."""
    print("rd2 zoo: not available yet in this version", file=sys.stderr)
    return 1
