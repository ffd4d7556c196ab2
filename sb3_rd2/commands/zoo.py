"""``rd2 zoo``: rl-baselines3-zoo's scripts with rd2 and apex_ddpg registered (same as ``python -m sb3_rd2.zoo``)."""

from __future__ import annotations

import argparse

HELP = "run rl_zoo3's train / enjoy / plot scripts with rd2 and apex_ddpg registered"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 zoo``: a script name, then rl_zoo3's own arguments."""
    from sb3_rd2.zoo import SCRIPTS

    parser.add_argument("script", choices=SCRIPTS, help="the rl_zoo3 script")
    parser.add_argument("zoo_args", nargs=argparse.REMAINDER, help="arguments passed to the script unchanged")


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 zoo SCRIPT ARGS``."""
    from sb3_rd2.zoo import main

    return main([args.script, *args.zoo_args])
