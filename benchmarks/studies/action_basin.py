"""How precise must a policy be? Success of constant actions "straight down plus one other component".

Holds ``a = (0, 0, -1, 0, 0, 0)`` with one more component set to each of ``--values`` (normalised actions) for
whole episodes and prints the success rate and mean return per component and value. On LapJoint-L1 the
offsets are inside the clearance, so straight down succeeds; the table shows how far from zero each other
component may be before the open-loop insertion fails, i.e. the size of the target a learner has to hit.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/action_basin.py
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/action_basin.py --env rd2_envs/PegInHole-L1-v0
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.open_loop import OpenLoopPlan, rollout

COMPONENTS = {"vx": 0, "vy": 1, "wx": 3, "wy": 4, "wz": 5}


def success_of(env: gym.Env, action: np.ndarray, episodes: int) -> tuple[float, float]:
    """Success rate and mean return of holding ``action`` for ``episodes`` seeded episodes."""
    plan = OpenLoopPlan(np.asarray(action, dtype=np.float32).reshape(1, 6), segment_steps=1)
    results = [rollout(env, plan, seed=100 + episode) for episode in range(episodes)]
    return float(np.mean([success for success, _ in results])), float(np.mean([ret for _, ret in results]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/LapJoint-L1-v0")
    parser.add_argument("--values", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1, 0.2, 0.4])
    parser.add_argument("--episodes", type=int, default=8)
    args = parser.parse_args()
    env = gym.make(args.env)
    print(f"{args.env}: success / mean return of (0, 0, -1, 0, 0, 0) with one component set, {args.episodes} episodes")
    print("component | " + " | ".join(f"{v:g}" for v in args.values))
    print("---|" + "---|" * len(args.values))
    for name, index in COMPONENTS.items():
        cells = []
        for value in args.values:
            action = np.zeros(6, dtype=np.float32)
            action[2], action[index] = -1.0, value
            success, mean_return = success_of(env, action, args.episodes)
            cells.append(f"{success:.2f} / {mean_return:.0f}")
        print(f"{name} | " + " | ".join(cells), flush=True)
    env.close()


if __name__ == "__main__":
    main()
