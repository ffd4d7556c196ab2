"""``rd2 evaluate``: one policy on every robot and condition, success rates with Wilson 95 % intervals (Tables II-III)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sb3_rd2.evaluation import CellStore

HELP = "evaluate a policy (or the scripted controller) on robotless + arms under the paper's conditions"


def _condition(name: str) -> str:
    """A ``--conditions`` value, checked as it is parsed (one line of error for a bad one)."""
    from sb3_rd2.evaluation import get_condition

    try:
        get_condition(name)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return name


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 evaluate`` (choices are listed without importing pybullet or torch)."""
    from sb3_rd2.algorithms import ALGORITHMS
    from sb3_rd2.evaluation import CONDITIONS, ROBOTS, TASK_IDS

    parser.add_argument("model", metavar="MODEL",
                        help="'scripted' (the env's scripted controller), 'open-loop' (the level's best open-loop "
                             "policy) or a saved model zip")  # fmt: skip
    parser.add_argument("--task", choices=sorted(TASK_IDS), default=None,
                        help="the assembly task (default: the task of MODEL's run; required for the baselines and "
                             "for a zip outside a run folder)")  # fmt: skip
    parser.add_argument("--robots", nargs="+", choices=list(ROBOTS), default=list(ROBOTS), metavar="ROBOT",
                        help=f"mounts, from {' '.join(ROBOTS)} (default: all)")  # fmt: skip
    parser.add_argument("--conditions", nargs="+", type=_condition, default=["nominal"], metavar="CONDITION",
                        help=f"from {' '.join(CONDITIONS)}, or several joined by '+' to apply together "
                             "(kr60-compliant-wrist+rot-5deg) (default: nominal)")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=100, help="episodes per robot and condition (default 100)")
    parser.add_argument(
        "--level",
        type=int,
        default=2,
        help="task level of the start distribution (default 2, the first the open-loop baseline fails)",
    )
    parser.add_argument("--seed", type=int, default=0, help="first episode seed (the same seeds on every robot)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default=None,
                        help="algorithm that saved MODEL (default: read from the zip)")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=1, help="parallel worker processes, one cell each (default 1)")
    parser.add_argument("--no-baselines", action="store_true",
                        help="skip the open-loop and scripted baselines on the same episodes")  # fmt: skip
    parser.add_argument("--out", default=None, help="output folder (default: runs/evaluate/<task>)")
    add_rerun_argument(parser)


def add_rerun_argument(parser: argparse.ArgumentParser) -> None:
    """``--rerun``: roll out every cell again instead of reusing those stored in ``<out>/cells``."""
    parser.add_argument("--rerun", action="store_true",
                        help="roll out every cell again; by default a cell already stored in OUT/cells for the same "
                             "policy file, settings and environment code is reused, so a stopped run resumes")  # fmt: skip


def print_reused(command: str, store: CellStore) -> None:
    """Say how many cells ``store`` gave instead of rollouts."""
    if store.reused:
        print(f"rd2 {command}: {store.reused} cell(s) read from {store.directory}, not rolled out again (--rerun does)")


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 evaluate``: print one line per finished cell, then the table; write it as markdown and CSV."""
    from sb3_rd2.evaluation import (
        TASK_IDS,
        CellStore,
        evaluate_transfer,
        policy_name,
        print_progress,
        result_tables,
        task_of_model,
        write_results,
    )

    recorded = task_of_model(args.model)
    if args.task is None and recorded is None:
        print(
            f"rd2 evaluate: error: --task is required: {args.model!r} records no assembly task (a baseline, or a zip "
            f"outside a finished run folder); choose from {', '.join(sorted(TASK_IDS))}",
            file=sys.stderr,
        )
        return 2
    if args.task is not None and recorded is not None and args.task != recorded:
        print(
            f"rd2 evaluate: error: {args.model!r} was trained on {recorded}, not --task {args.task}",
            file=sys.stderr,
        )
        return 2
    args.task = args.task or recorded
    out = args.out or f"runs/evaluate/{args.task}"
    store = CellStore(os.path.join(out, "cells"), reuse=not args.rerun)
    try:
        cells = evaluate_transfer(
            args.model, task=args.task, robots=args.robots, conditions=args.conditions, episodes=args.episodes,
            level=args.level, seed=args.seed, algo=args.algo, jobs=args.jobs, on_cell=print_progress,
            baselines=not args.no_baselines, store=store,
        )  # fmt: skip
    except ValueError as error:
        print(f"rd2 evaluate: error: {error}", file=sys.stderr)
        return 2
    print_reused("evaluate", store)
    print()
    print(result_tables(cells, title=f"{args.model} on {args.task}"))
    stem = f"transfer_{policy_name(args.model)}_{args.task}_L{args.level}"  # a baseline runs on either task
    md_path, csv_path = write_results(cells, out, stem=stem)
    print(f"rd2 evaluate: wrote {md_path} and {csv_path}")
    return 0
