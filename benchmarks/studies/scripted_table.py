"""Success rate of the scripted force-guided controller per task and level, and the horizon it needs.

Each level runs ``--episodes`` seeded episodes (seeds 0..N-1, the same draws as every other table) with a long
horizon (``--horizon``, default 600 steps = 24 s), and reports the success within the registered horizon
(:data:`rd2_envs.assembly_env.DEFAULT_MAX_EPISODE_STEPS`) and within shorter and longer ones, read from the
step at which each episode was seated: the horizon is chosen so that the controller finishes its search.

Run: ``python benchmarks/studies/scripted_table.py [--episodes 100] [--jobs 2]``
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from rd2_envs import LEVELS
from rd2_envs.assembly_env import CONTROL_HZ, DEFAULT_MAX_EPISODE_STEPS, AssemblyEnv
from rd2_envs.scripted import ScriptedController, run_episode
from sb3_rd2.common.stats import wilson_interval

HORIZONS = (150, 250, DEFAULT_MAX_EPISODE_STEPS, 600)


def evaluate(job: tuple[str, int, int, int]) -> dict:
    """Seated-at step (or ``None``) of each seeded episode, mean return and simulation errors."""
    task, level, episodes, horizon = job
    started = time.perf_counter()
    env = AssemblyEnv(task=task, level=level, max_episode_steps=horizon)
    try:
        controller = ScriptedController.for_env(env)
        results = [run_episode(env, controller, seed=seed) for seed in range(episodes)]
    finally:
        env.close()
    return {
        "task": task,
        "level": level,
        "seated_at": [r["steps"] if r["is_success"] else None for r in results],
        "sim_errors": sum("sim_error" in r for r in results),
        "seconds": time.perf_counter() - started,
    }


def row(result: dict) -> str:
    seated = [s for s in result["seated_at"] if s is not None]
    n = len(result["seated_at"])
    cells = []
    for h in HORIZONS:
        k = sum(s <= h for s in seated)
        low, high = wilson_interval(k, n)
        cells.append(f"{k / n:.2f} [{low:.2f}-{high:.2f}]" if h == DEFAULT_MAX_EPISODE_STEPS else f"{k / n:.2f}")
    p95 = f"{np.percentile(seated, 95) / CONTROL_HZ:.1f} s" if seated else "-"
    return f"| {result['task']} | {result['level']} | " + " | ".join(cells) + f" | {p95} | {result['sim_errors']} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--horizon", type=int, default=max(HORIZONS), help="steps each episode may run")
    parser.add_argument("--tasks", nargs="*", default=["lap_joint", "peg_in_hole"])
    parser.add_argument("--jobs", type=int, default=2, help="worker processes, one (task, level) each")
    args = parser.parse_args()
    print(f"scripted controller, {args.episodes} episodes per level (seeds 0..{args.episodes - 1})")
    header = " | ".join(f"<= {h} steps" + (" (registered)" if h == DEFAULT_MAX_EPISODE_STEPS else "") for h in HORIZONS)
    print(f"| task | level | {header} | 95th pct. time to seat | sim errors |")
    print("|---|---|" + "---|" * (len(HORIZONS) + 2))
    jobs = [(task, level, args.episodes, args.horizon) for task in args.tasks for level in LEVELS]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for result in pool.map(evaluate, jobs):
            print(row(result) + f"  <!-- {result['seconds']:.0f} s -->", flush=True)


if __name__ == "__main__":
    main()
