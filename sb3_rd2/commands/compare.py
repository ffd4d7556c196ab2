"""``rd2 compare``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "compare (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 compare``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 compare``."""
    print("rd2 compare: not available yet in this version", file=sys.stderr)
    return 1
