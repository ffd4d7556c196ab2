"""``rd2 pbt``: placeholder until its feature lands."""

from __future__ import annotations

import argparse
import sys

HELP = "pbt (not available yet in this version)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 pbt``."""


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 pbt``."""
    print("rd2 pbt: not available yet in this version", file=sys.stderr)
    return 1
