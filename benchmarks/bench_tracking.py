"""Arm mounts against the robotless mount: twist tracking, wrench agreement, start-pose IK, and the cost per step.

Prints, per mount:

- free-space tracking of a commanded twist (1 s at 25 Hz, 1 cm/s + 2.9 deg/s, lap-joint start raised by 2 cm):
  the piece's displacement error against the robotless mount's (mm, deg), the flange's worst distance from where
  it belongs on the tool (mm), and the delivered twist against the commanded one (relative error);
- the wrench at rest out of contact (N, Nm, largest component);
- the wrench after a tilted, off-centre press held still, against robotless (largest force / torque difference);
- IK at 100 level-5 starts and 30 moved-assembly starts: largest residual and failures;
- the time per control step as a ratio to the robotless mount's, measured in this run.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_tracking.py``
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401
from rd2_envs.spatial import quat_to_matrix, rotation_angle

MOUNTS = ("robotless", "panda", "ur10", "kr60")
TWIST = np.array([0.5, -0.3, 0.2, 0.4, -0.4, 0.6], dtype=np.float32)


def make(robot, **kwargs):
    return gym.make("rd2_envs/LapJoint-v0", robot=robot, **kwargs).unwrapped


def hold(env, action, steps):
    info = {}
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        assert not (terminated or truncated), info
    return info


def free_motion(robot):
    env = make(robot)
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
    p0, q0 = env.piece_pose_task()
    worst_flange, delivered_error = 0.0, 0.0
    commanded = np.concatenate([env._task_R @ (TWIST[:3] * 0.02), env._task_R @ (TWIST[3:] * np.deg2rad(5.0))])
    started = time.perf_counter()
    for _ in range(25):
        env.step(TWIST)
        if robot != "robotless":
            worst_flange = max(worst_flange, env.mount.tracking_error()[0])
            delivered_error = max(
                delivered_error, np.linalg.norm(env.mount.delivered_twist - commanded) / np.linalg.norm(commanded)
            )
    seconds = (time.perf_counter() - started) / 25
    rest = hold(env, np.zeros(6), 10)["wrench"]
    p1, q1 = env.piece_pose_task()
    env.close()
    return p1 - p0, quat_to_matrix(q1) @ quat_to_matrix(q0).T, worst_flange, delivered_error, seconds, rest


def press(robot):
    env = make(robot)
    env.reset(seed=0, options={"linear_offset": [0.04, 0.0, 0.0], "angular_offset": np.deg2rad([1.0, 0.0, 0.0])})
    hold(env, [0.0, 0.0, -0.5, 0.0, 0.0, 0.0], 60)  # about 24 mm down: onto the edge, then blocked
    wrench = hold(env, np.zeros(6), 5)["wrench"]
    env.close()
    return wrench


def ik_starts(robot):
    residuals, failures = [], 0
    for env, count in (
        (make(robot, level=5), 100),
        (make(robot, target_position_range=0.1, target_rotation_range=np.deg2rad(15.0)), 30),
    ):
        for seed in range(count):
            try:
                env.reset(seed=seed)
                residuals.append(getattr(env.mount, "last_ik_residual", 0.0))
            except RuntimeError:
                failures += 1
        env.close()
    return max(residuals), failures


def main():
    reference = free_motion("robotless")
    reference_press = press("robotless")
    moved = f"{1e3 * np.linalg.norm(reference[0]):.2f} mm, {np.degrees(rotation_angle(reference[1])):.2f} deg"
    print(f"robotless: free motion {moved} in 1 s; press reads {np.round(reference_press, 2)}")
    print(
        "| mount | piece error vs robotless (mm / deg) | flange off the tool (mm) | delivered twist error | "
        "rest reading (N / Nm) | press difference (N / Nm) | IK residual, failures | time per step vs robotless |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for robot in MOUNTS:
        dp, dR, flange, delivered, seconds, rest = free_motion(robot)
        wrench = press(robot)
        residual, failures = ik_starts(robot)
        dp_err = 1e3 * np.linalg.norm(dp - reference[0])
        angle = np.degrees(rotation_angle(dR @ reference[1].T))
        print(
            f"| {robot} | {dp_err:.4f} / {angle:.4f} | {1e3 * flange:.4f} | {delivered:.2%} | "
            f"{np.abs(rest[:3]).max():.3f} / {np.abs(rest[3:]).max():.4f} | "
            f"{np.abs(wrench[:3] - reference_press[:3]).max():.3f} / {np.abs(wrench[3:] - reference_press[3:]).max():.4f} | "
            f"{residual:.1e}, {failures} | {seconds / reference[4]:.1f}x |"
        )


if __name__ == "__main__":
    main()
