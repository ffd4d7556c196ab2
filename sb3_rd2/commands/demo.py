"""``rd2 demo``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "demo (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 demo``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 demo``."""
    print("rd2 demo: not available yet in this version", file=sys.stderr)
    return 1
