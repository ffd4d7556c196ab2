"""The UR10 cell's ``speedj`` ramp: the scripted controller's success per ramp acceleration, and how often it binds.

For each acceleration (``none``: no ramp) the UR10's :data:`rd2_envs.robots.controllers.CONTROLLERS` entry is
replaced in this process, and the scripted controller plays the same episodes as an ``rd2 evaluate`` cell of that
task, level and condition (episode seeds 0 on). At every interface cycle the study records the largest change of a
joint's rate that the cell asked for (its target against the setpoint's rate before the cycle) and whether the ramp
held it back. The demand is counted while the ramp binds too, so at a low acceleration it includes the lag the ramp
built up.

Command (the figures of RESULTS.md "`rd2_envs` 0.9"):
``OMP_NUM_THREADS=1 python benchmarks/studies/ur10_ramp.py --tasks lap-joint peg-in-hole --accelerations 0.5 1.4 3 none``
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from rd2_envs.robots import controllers
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.evaluation import SCRIPTED, get_condition, load_policy, make_env, run_episodes


class RampRecorder:
    """Wraps :meth:`JointSetpoints.tick` to record each cycle's demanded rate change and whether the ramp bound."""

    def __init__(self) -> None:
        self.demand: list[float] = []
        self.bound = 0
        self._tick = controllers.JointSetpoints.tick

    def __enter__(self) -> RampRecorder:
        recorder, tick = self, self._tick

        def recording_tick(setpoints: controllers.JointSetpoints, rates: Any) -> None:
            before = setpoints.qdot_d.copy()
            tick(setpoints, rates)
            if setpoints.acceleration is not None:
                change = float(np.max(np.abs(setpoints._target - before)))
                recorder.demand.append(change / setpoints.period)
                recorder.bound += change > setpoints.acceleration * setpoints.period * (1 + 1e-9)

        controllers.JointSetpoints.tick = recording_tick  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        controllers.JointSetpoints.tick = self._tick  # type: ignore[method-assign]


def measure(task: str, level: int, condition_name: str, acceleration: float | None, episodes: int) -> str:
    """One table row: success, insertion steps, and the ramp's binding for one acceleration."""
    original = controllers.CONTROLLERS["ur10"]
    controllers.CONTROLLERS["ur10"] = dataclasses.replace(original, acceleration=acceleration)
    condition = get_condition(condition_name)
    env = make_env(task, "ur10", level, condition)
    try:
        with RampRecorder() as recorder:
            counts = run_episodes(load_policy(SCRIPTED, env), env, condition, episodes, seed=0)
    finally:
        env.close()
        controllers.CONTROLLERS["ur10"] = original
    low, high = wilson_interval(counts["successes"], episodes)
    success = f"{counts['successes'] / episodes:.0%} [{low:.0%}-{high:.0%}]"
    if recorder.demand:
        p50, p90, p99 = np.percentile(recorder.demand, [50, 90, 99])
        binding = f"{recorder.bound / len(recorder.demand):.0%} | {p50:.1f} / {p90:.1f} / {p99:.1f}"
    else:
        binding = "- | -"
    label = "none" if acceleration is None else f"{acceleration:g}"
    return f"| {task} | {label} | {success} | {counts['mean_insertion_steps']:.0f} | {binding} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=["lap-joint", "peg-in-hole"])
    parser.add_argument("--accelerations", nargs="+", default=["0.5", "1.4", "3", "none"], help="rad/s^2, or none")
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--condition", default="nominal")
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    print(f"The scripted controller on the UR10, level {args.level}, {args.condition}, {args.episodes} episodes per row.\n")
    print("| task | ramp (rad/s^2) | success | steps to insert | cycles it binds | demand (rad/s^2) p50 / p90 / p99 |")
    print("|---|---|---|---|---|---|")
    for task in args.tasks:
        for value in args.accelerations:
            acceleration = None if value == "none" else float(value)
            print(measure(task, args.level, args.condition, acceleration, args.episodes), flush=True)


if __name__ == "__main__":
    main()
