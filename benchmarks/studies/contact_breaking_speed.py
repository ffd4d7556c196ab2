"""Env steps per second at Bullet's default contact breaking distance (2 cm) against the package's (1 mm).

Each round runs the scripted controller for 8 level-3 episodes per task and distance, alternating them, in one
process; the medians over the rounds are printed with their ratio (the machine's load cancels in the ratio).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/contact_breaking_speed.py --rounds 3
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import ScriptedController, run_episode
from rd2_envs.units import CONTACT_BREAKING_THRESHOLD

BULLET_DEFAULT = 0.02


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=8)
    args = parser.parse_args()
    rates: dict[tuple[str, float], list[float]] = {}
    for _ in range(args.rounds):
        for task in ("LapJoint", "PegInHole"):
            for distance in (BULLET_DEFAULT, CONTACT_BREAKING_THRESHOLD):
                env = gym.make(f"rd2_envs/{task}-L3-v0")
                env.unwrapped.client.setPhysicsEngineParameter(contactBreakingThreshold=distance)
                controller = ScriptedController.for_env(env)
                started, steps = time.perf_counter(), 0
                for seed in range(args.episodes):
                    steps += run_episode(env, controller, seed)["steps"]
                rates.setdefault((task, distance), []).append(steps / (time.perf_counter() - started))
                env.close()
    print("| task | steps/s at 2 cm | steps/s at 1 mm | ratio |")
    print("|---|---|---|---|")
    for task in ("LapJoint", "PegInHole"):
        slow, fast = (float(np.median(rates[task, d])) for d in (BULLET_DEFAULT, CONTACT_BREAKING_THRESHOLD))
        print(f"| {task} | {slow:.0f} | {fast:.0f} | {fast / slow:.2f} |")


if __name__ == "__main__":
    main()
