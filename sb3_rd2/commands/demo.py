"""``rd2 demo`` (``make demo``): the paper's transfer tables from the shipped policies, or from the scripted controller.

For each task it looks for a shipped RD2 policy in ``sb3_rd2/policies/`` (``rd2_lap_joint_L5.zip``,
``rd2_peg_in_hole_L3.zip``) and rolls it out on robotless, Panda, UR10 and KR60 under the conditions of the
paper's Table II (lap joint: nominal, 3 mm offset, 5 deg rotation) or Table III (peg in hole: nominal, 20 % F/T
noise, 20 % friction noise), from the starts of level 2, where the best open-loop policy fails. Every cell is
shown beside the open-loop baseline and the scripted force-guided controller on the same episodes. Without a
shipped policy it runs the two baselines alone, with few episodes, and says so.

Both policies were learned robotless from their own experience, without demonstrations, on the current env: the
lap-joint policy at levels 2, 4 and 5 in turn, the peg-in-hole policy at level 3 (``SHIPPED_TRAINING``; each with
its observation statistics beside it, ``<stem>_vecnormalize.pkl``). A policy of an older env would be marked
stale (``SHIPPED_STALE``) beside its numbers.
"""

from __future__ import annotations

import argparse
import os
import time

from rd2_envs.tasks import LapJoint, PegInHole
from sb3_rd2.commands.evaluate import add_rerun_argument, print_reused

HELP = "run the shipped policies (or the scripted controller) on robotless + three arms; print Tables II and III"

#: task -> file name of its shipped policy in sb3_rd2/policies/
SHIPPED = {LapJoint.label: "rd2_lap_joint_L5.zip", PegInHole.label: "rd2_peg_in_hole_L3.zip"}
#: task -> the last level its shipped policy was trained at (robotless); the file is named after it
SHIPPED_LEVEL = {LapJoint.label: 5, PegInHole.label: 3}
#: task -> how its shipped policy was trained (benchmarks/RESULTS.md has the runs and their commands)
SHIPPED_TRAINING = {
    LapJoint.label: "at levels 2, 4 and 5 in turn (400 000, 200 000 and 100 000 steps, each stage from the last "
    "one's checkpoint and replay)",
    PegInHole.label: "at level 3 (800 000 steps)",
}
#: task -> whether its shipped policy predates the 0.2 environments (contact starts, seated success, the wrist sensor)
SHIPPED_STALE = {LapJoint.label: False, PegInHole.label: False}
#: task -> whether its shipped policy was trained before rd2_envs 0.6 (Bullet's 2 cm contact breaking distance)
SHIPPED_BEFORE_CONTACT_FIX = {LapJoint.label: False, PegInHole.label: True}
#: task -> the level whose starts the tables use: the first one that the open-loop baseline fails
TABLE_LEVEL = {LapJoint.label: 2, PegInHole.label: 2}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 demo``."""
    parser.add_argument("--episodes", type=int, default=10, help="episodes per robot and condition (default 10, the paper's)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel worker processes (default 2)")
    parser.add_argument("--out", default="runs/demo", help="where the tables are written (default runs/demo)")
    add_rerun_argument(parser)


def shipped_policy(task: str) -> str | None:
    """Path of the shipped policy for ``task``, or ``None``."""
    import sb3_rd2

    path = os.path.join(os.path.dirname(sb3_rd2.__file__), "policies", SHIPPED[task])
    return path if os.path.isfile(path) else None


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 demo``."""
    from sb3_rd2.evaluation import (
        PAPER_TABLES,
        ROBOTS,
        SCRIPTED,
        CellStore,
        evaluate_transfer,
        print_progress,
        result_tables,
        write_results,
    )

    started = time.perf_counter()
    for number, (task, conditions) in zip(("II", "III"), PAPER_TABLES.items(), strict=True):
        model = shipped_policy(task)
        episodes = args.episodes
        if model is None:
            model, episodes = SCRIPTED, min(args.episodes, 5)
            print(
                f"rd2 demo: no shipped policy sb3_rd2/policies/{SHIPPED[task]}; running the scripted force-guided "
                f"controller (rd2_envs.scripted, no learning) instead, {episodes} episode(s) per cell, so Table "
                f"{number} shows the transfer gap without learning."
            )
        else:
            print(
                f"rd2 demo: running the shipped policy {model}, {episodes} episode(s) per cell, beside the open-loop "
                f"baseline and the scripted controller. It was trained robotless {SHIPPED_TRAINING[task]}"
                + (
                    " of the environments before 0.2 (free-space starts, old levels and success test, ideal sensor): "
                    "STALE until retrained, not a result."
                    if SHIPPED_STALE[task]
                    else " of the current environments, from its own experience (no demonstrations)"
                    + (
                        ", before rd2_envs 0.6 made Bullet drop contact points beyond 1 mm (it kept them to 2 cm); the"
                        " tables below are on the current physics."
                        if SHIPPED_BEFORE_CONTACT_FIX[task]
                        else "."
                    )
                )
            )
        level = TABLE_LEVEL[task]
        store = CellStore(os.path.join(args.out, "cells"), reuse=not args.rerun)
        cells = evaluate_transfer(
            model, task=task, robots=ROBOTS, conditions=conditions, episodes=episodes, level=level, jobs=args.jobs,
            on_cell=print_progress, store=store,
        )  # fmt: skip
        print_reused("demo", store)
        stale = " (stale policy)" if model != SCRIPTED and SHIPPED_STALE[task] else ""
        title = f"Table {number} ({task}, level {level} starts): {os.path.basename(model)}{stale} on four mounts"
        print(result_tables(cells, title=title))
        md_path, csv_path = write_results(cells, args.out, stem=f"table_{number}_{task}")
        print(f"rd2 demo: wrote {md_path} and {csv_path}\n")
    print(f"rd2 demo: done in {time.perf_counter() - started:.0f} s")
    return 0
