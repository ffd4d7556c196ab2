"""Success rate of the scripted force-guided controller per task and level (the classical baseline).

Episodes are seeded 0..N-1, so the table is reproducible; each level draws its own offsets per episode.
``--horizon`` other than the registered 150 steps shows what the controller reaches with more time (the levels
are solvable; a blind search of a level-5 range does not fit in 6 s).

Run: ``python benchmarks/studies/scripted_table.py [--episodes 100] [--horizon 150]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from rd2_envs.assembly_env import DEFAULT_MAX_EPISODE_STEPS, AssemblyEnv
from rd2_envs.scripted import ScriptedController, run_episode


def evaluate(task: str, level: int, episodes: int, horizon: int) -> dict:
    """Success rate, mean steps, mean return and simulation errors of ``episodes`` seeded episodes."""
    env = AssemblyEnv(task=task, level=level, max_episode_steps=horizon)
    try:
        controller = ScriptedController.for_env(env)
        results = [run_episode(env, controller, seed=seed) for seed in range(episodes)]
    finally:
        env.close()
    return {
        "success": float(np.mean([r["is_success"] for r in results])),
        "steps": float(np.mean([r["steps"] for r in results])),
        "return": float(np.mean([r["return"] for r in results])),
        "sim_errors": sum("sim_error" in r for r in results),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--horizon", type=int, default=DEFAULT_MAX_EPISODE_STEPS)
    parser.add_argument("--tasks", nargs="*", default=["lap_joint", "peg_in_hole"])
    args = parser.parse_args()
    print(f"scripted controller, {args.episodes} episodes per level, horizon {args.horizon} steps")
    print("| task | level | success | mean steps | mean return | sim errors |")
    print("|---|---|---|---|---|---|")
    for task in args.tasks:
        for level in range(1, 6):
            start = time.perf_counter()
            r = evaluate(task, level, args.episodes, args.horizon)
            print(
                f"| {task} | {level} | {r['success']:.2f} | {r['steps']:.0f} | {r['return']:.0f} | {r['sim_errors']} |"
                f"  <!-- {time.perf_counter() - start:.0f} s -->",
                flush=True,
            )


if __name__ == "__main__":
    main()
