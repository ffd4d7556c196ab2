"""What the reset's tare leaves in the reading and what its hold does to the start, per mount.

For each mount and task (level 2 starts, seeds 0..N-1) it prints:

- the tare with an ideal sensor (noise-free, no offset): what the drive or the arm's gravity compensation reads
  with the piece held still in free space, which the tare would subtract as if it were offset;
- the residual offset after the tare with the default sensor, ``tare - offset`` (standard deviation over
  episodes, N and Nm): the mean of ``TARE_READINGS`` readings' noise;
- how far the hold moves the piece: the start pose with the tare against the same seed without it;
- the guarded approach's steps with the tare.

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/tare_check.py --episodes 10``
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.assembly_env import SENSOR_NOISE, TARE_READINGS
from rd2_envs.robots import ROBOTS

IDEAL = {"sensor_noise": (0.0, 0.0), "sensor_bias": (0.0, 0.0)}


def check(task: str, robot: str, episodes: int) -> dict[str, float]:
    """The figures of one task on one mount over ``episodes`` seeds."""
    make = lambda **kw: gym.make(f"rd2_envs/{task}-L2-v0", robot=robot, **kw).unwrapped  # noqa: E731
    ideal, tared, raw = (
        make(guarded_approach=False, **IDEAL),
        make(guarded_approach=False),
        make(guarded_approach=False, sensor_tare=False),
    )
    approach = make()
    try:
        ideal_tare, residual, moved, steps = [], [], [], []
        for seed in range(episodes):
            ideal.reset(seed=seed)
            ideal_tare.append(np.abs(ideal.tare))
            tared.reset(seed=seed)
            raw.reset(seed=seed)
            residual.append(tared.tare - tared._bias)
            moved.append(np.linalg.norm(tared.piece_pose_task()[0] - raw.piece_pose_task()[0]))
            steps.append(approach.reset(seed=seed)[1]["approach_steps"])
        residual_std = np.std(residual, axis=0)
        return {
            "ideal_force": float(np.max(ideal_tare, axis=0)[:3].max()),
            "ideal_torque": float(np.max(ideal_tare, axis=0)[3:].max()),
            "residual_force": float(residual_std[:3].mean()),
            "residual_torque": float(residual_std[3:].mean()),
            "moved_um": float(np.max(moved) * 1e6),
            "steps_min": float(min(steps)),
            "steps_max": float(max(steps)),
        }
    finally:
        for e in (ideal, tared, raw, approach):
            e.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    expected = np.asarray(SENSOR_NOISE) / np.sqrt(TARE_READINGS)
    print(f"residual expected from {TARE_READINGS} readings: {expected[0]:.3f} N, {expected[1]:.4f} Nm")
    print(
        "| task | mount | ideal-sensor tare, max (N / Nm) | residual offset, std (N / Nm) "
        "| piece moved by the hold, max (um) | approach steps |"
    )
    print("|---|---|---|---|---|---|")
    for task in ("LapJoint", "PegInHole"):
        for robot in ("robotless", *ROBOTS):
            r = check(task, robot, args.episodes)
            print(
                f"| {task} | {robot} | {r['ideal_force']:.4f} / {r['ideal_torque']:.5f} "
                f"| {r['residual_force']:.3f} / {r['residual_torque']:.4f} | {r['moved_um']:.2f} "
                f"| {r['steps_min']:.0f}-{r['steps_max']:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
