"""``rd2 train``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "train (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 train``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 train``."""
    print("rd2 train: not available yet in this version", file=sys.stderr)
    return 1
