"""Env stepping speed against raw PyBullet stepping of the same scene with the same substeps, in the same run.

For each task and two situations (free space; pressing on the fixture, the contact-rich case) it times
``env.step`` and, on the same world restored to the same state, ``SUBSTEPS`` bare ``stepSimulation`` calls per
control step (with gravity off, so that the undriven tool stays in that state). The ratio (env / raw control
steps per second) measures the env's own overhead: the drive, the F/T sampling, the reward. Rounds alternate
env and raw timing and the median ratio is reported (the machine is shared).

Run: ``python benchmarks/bench_envs.py [--steps 300] [--rounds 5]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from rd2_envs.assembly_env import SUBSTEPS, AssemblyEnv

DOWN = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0], dtype=np.float32)
HOLD = np.zeros(6, dtype=np.float32)
#: (name, reset options, action): where the tool is while it is timed
SITUATIONS = {
    "free space": ({"linear_offset": [0.0, 0.0, 0.05], "angular_offset": [0.0, 0.0, 0.0]}, HOLD),
    "pressing": ({"linear_offset": [0.006, 0.0, 0.0], "angular_offset": [0.0, 0.0, 0.0]}, DOWN),
}


def _prepare(env: AssemblyEnv, options: dict, action: np.ndarray) -> int:
    """Reset into the situation and step until it is steady; return a saved state to restart the raw timing from."""
    env.reset(seed=0, options=options)
    for _ in range(40):  # reach the surface and settle
        env.step(action)
    return env.client.saveState()


def _time_env(env: AssemblyEnv, state: int, action: np.ndarray, steps: int) -> float:
    env.client.restoreState(stateId=state)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - start)


def _time_raw(env: AssemblyEnv, state: int, steps: int) -> float:
    """Bare stepping from the same state. Gravity is switched off so that the undriven tool stays where the env
    held it (in free space, or in the same contacts), and sleeping is disabled so Bullet cannot skip it."""
    env.client.restoreState(stateId=state)
    env.client.changeDynamics(env.tool.body, -1, activationState=env.client.ACTIVATION_STATE_DISABLE_SLEEPING)
    env.client.setGravity(0.0, 0.0, 0.0)
    step = env.client.stepSimulation
    start = time.perf_counter()
    for _ in range(steps):
        for _ in range(SUBSTEPS):
            step()
    rate = steps / (time.perf_counter() - start)
    env.client.setGravity(0.0, 0.0, -9.81)
    return rate


def bench(task: str, situation: str, steps: int, rounds: int) -> tuple[float, float, float]:
    """Median env and raw control steps per second and their median ratio."""
    options, action = SITUATIONS[situation]
    env = AssemblyEnv(task=task, max_episode_steps=10**9)
    try:
        state = _prepare(env, options, action)
        env_rates, raw_rates, ratios = [], [], []
        for _ in range(rounds):
            env_rate = _time_env(env, state, action, steps)
            raw_rate = _time_raw(env, state, steps)
            env_rates.append(env_rate)
            raw_rates.append(raw_rate)
            ratios.append(env_rate / raw_rate)
        return statistics.median(env_rates), statistics.median(raw_rates), statistics.median(ratios)
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="control steps per timing")
    parser.add_argument("--rounds", type=int, default=5, help="alternating env/raw rounds (median reported)")
    args = parser.parse_args()
    print(
        f"{'task':<12} {'situation':<11} {'env steps/s':>11} {'raw steps/s':>11} {'ratio':>6}"
        f"  (control steps of {SUBSTEPS} substeps)"
    )
    for task in ("lap_joint", "peg_in_hole"):
        for situation in SITUATIONS:
            env_rate, raw_rate, ratio = bench(task, situation, args.steps, args.rounds)
            print(f"{task:<12} {situation:<11} {env_rate:>11.0f} {raw_rate:>11.0f} {ratio:>6.2f}")


if __name__ == "__main__":
    main()
