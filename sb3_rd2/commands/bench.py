"""``rd2 bench``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "bench (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 bench``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 bench``."""
    print("rd2 bench: not available yet in this version", file=sys.stderr)
    return 1
