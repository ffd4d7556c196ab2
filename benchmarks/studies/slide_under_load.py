"""How far a sideways command moves a peg pressed onto the surface: the slide against the pressing speed.

Each row holds one action for ``--steps`` control steps from ``--starts`` level starts (episode seeds 0, 1, ...):
vx = 0.5 (10 mm/s) sideways and a constant vz, and reports how far the peg moved along x and the contact force
at the end. The action is a velocity, so a constant vz < 0 against the surface winds the drive's force up to its
bound; the rows show what that does to a slide (RESULTS.md, "Why exploration never slides").

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/slide_under_load.py --env rd2_envs/PegInHole-L2-v0
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.units import CONTROL_HZ, MAX_LINEAR_SPEED


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--steps", type=int, default=125)
    parser.add_argument("--vz", type=float, nargs="+", default=[-0.3, -0.05, -0.02, 0.0])
    args = parser.parse_args()
    env = gym.make(args.env, workspace=None)  # the slide may cross the search region's edge
    unwrapped = env.unwrapped
    seconds = args.steps / CONTROL_HZ
    print(f"{args.env}: vx 0.5 ({0.5 * MAX_LINEAR_SPEED * 1e3:g} mm/s) for {seconds:g} s, starts 0-{args.starts - 1}")
    print("| vz | x moved per start (mm) | median | contact force at the end, per start (N) |")
    print("|---|---|---|---|")
    for vz in args.vz:
        moved, forces = [], []
        for seed in range(args.starts):
            env.reset(seed=seed)
            start = np.array(unwrapped.piece_pose_task()[0])
            info: dict = {}
            for _ in range(args.steps):
                _, _, terminated, truncated, info = env.step(np.array([0.5, 0, vz, 0, 0, 0], np.float32))
                if terminated or truncated:
                    break
            moved.append((unwrapped.piece_pose_task()[0][0] - start[0]) * 1e3)
            forces.append(info["wrench"][2])
        cells = ", ".join(f"{m:.1f}" for m in moved), f"{np.median(moved):.1f}", ", ".join(f"{f:.0f}" for f in forces)
        print(f"| {vz:g} | {cells[0]} | {cells[1]} | {cells[2]} |")
    env.close()


if __name__ == "__main__":
    main()
