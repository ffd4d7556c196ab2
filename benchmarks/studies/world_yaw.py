"""Is the simulation invariant to the assembly's yaw in the world? Success per world yaw of the whole assembly.

Gravity is along world z, so turning the whole assembly (fixture, start pose, task frame) about the vertical
axis changes nothing physical: actions are twists in the task frame and the sensor reads in the tool's frame,
which turn with it. A policy's success should therefore be the same at every world yaw, within the binomial
noise. Any difference is the simulator's (its contact generation between boxes whose edges are or are not
aligned with the world axes) or a frame bug, and a policy trained at yaw 0 may have learned it.

Each policy runs the same seeded episodes of one level at each yaw (the reset option ``target_orientation``;
the level's own start offsets are drawn in the task frame, so the starts relative to the fixture are the same).
Prints one row per policy: successes per yaw, with Wilson 95 % intervals.

Command (the scripted controller and the shipped policies, 30 level-2 episodes per yaw):

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/world_yaw.py --env rd2_envs/LapJoint-L2-v0 \\
        --policies scripted sb3_rd2/policies/rd2_lap_joint_L5.zip --episodes 30 --yaws 0 5 30 45 90
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import run_episode
from rd2_envs.spatial import matrix_to_quat, quat_to_matrix, rotvec_to_matrix
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.evaluation import PolicyController, load_policy


def turned(orientation: np.ndarray, yaw_deg: float) -> tuple[float, ...]:
    """``orientation`` (x, y, z, w) turned by ``yaw_deg`` about the world's vertical axis."""
    R = rotvec_to_matrix(np.radians([0.0, 0.0, yaw_deg])) @ quat_to_matrix(orientation)
    return tuple(float(c) for c in matrix_to_quat(R))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/LapJoint-L2-v0")
    parser.add_argument("--policies", nargs="+", default=["scripted"], help="model zips, 'scripted' or 'open-loop'")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--yaws", type=float, nargs="+", default=[0.0, 5.0, 30.0, 45.0, 90.0], help="degrees")
    args = parser.parse_args()
    env = gym.make(args.env)
    base = np.asarray(env.unwrapped.target_orientation, dtype=np.float64)
    print(f"{args.env}, episode seeds {args.seed}-{args.seed + args.episodes - 1}, the assembly turned about world z")
    print("| policy | " + " | ".join(f"{yaw:g} deg" for yaw in args.yaws) + " |")
    print("|---|" + "---|" * len(args.yaws))
    for name in args.policies:
        controller = PolicyController(load_policy(name, env))
        entries = []
        for yaw in args.yaws:
            options = {"target_orientation": turned(base, yaw)}
            ends = [run_episode(env, controller, args.seed + i, options) for i in range(args.episodes)]
            successes = sum(bool(end.get("is_success", False)) for end in ends)
            low, high = wilson_interval(successes, args.episodes)
            entries.append(f"{successes}/{args.episodes} [{100 * low:.0f}-{100 * high:.0f} %]")
        label = name.rsplit("/", 1)[-1]
        print(f"| {label} | " + " | ".join(entries) + " |", flush=True)
    env.close()


if __name__ == "__main__":
    main()
