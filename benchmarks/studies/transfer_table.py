"""The transfer gap without learning: the scripted force-guided controller on robotless, Panda, UR10 and KR60.

Runs :func:`sb3_rd2.evaluation.evaluate_transfer` with ``MODEL = scripted`` on both tasks, under the paper's
conditions (Table II for the lap joint, Table III for the peg in hole) plus the extra ones (larger offsets, 40 %
noise, F/T bias, a moved assembly) and the conditions that probe the arm (servo gains x0.5 and x2, one more cycle
of latency, a 20 % payload mass error; no robotless cell), and prints the tables (success % with Wilson 95 %
intervals).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/transfer_table.py --episodes 50 --jobs 2``
"""

from __future__ import annotations

import argparse
import time

from sb3_rd2.evaluation import ROBOTS, evaluate_transfer, format_cell, markdown_table

CONDITIONS = {
    "lap-joint": ("nominal", "offset-3mm", "rot-5deg", "offset-5mm", "rot-10deg", "moved-assembly"),
    "peg-in-hole": ("nominal", "ft-noise-20", "friction-noise-20", "ft-noise-40", "ft-bias", "moved-assembly"),
}
ARM_CONDITIONS = ("arm-gains-x0.5", "arm-gains-x2", "arm-latency+1", "payload-error-20")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--level", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tasks", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    args = parser.parse_args()

    def progress(c):
        print(f"  {c.robot} {c.condition}: {format_cell(c)} ({c.seconds:.0f} s)", flush=True)

    for task in args.tasks:
        started = time.perf_counter()
        conditions = CONDITIONS[task] + ARM_CONDITIONS
        cells = evaluate_transfer(
            "scripted", task=task, robots=ROBOTS, conditions=conditions, episodes=args.episodes, level=args.level,
            jobs=args.jobs, on_cell=progress,
        )  # fmt: skip
        print(markdown_table(cells, title=f"scripted controller, {task}"))
        print(f"({time.perf_counter() - started:.0f} s with {args.jobs} workers)\n")


if __name__ == "__main__":
    main()
