"""``rd2 evaluate``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "evaluate (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 evaluate``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 evaluate``."""
    print("rd2 evaluate: not available yet in this version", file=sys.stderr)
    return 1
