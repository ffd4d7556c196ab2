"""Arm mounts against the robotless mount: tracking, latency, the wrench at the flange, start-pose IK, cost per step.

Prints, per mount (lap-joint tool unless stated):

- a commanded 12 mm / 4 deg move (1.2 s at 25 Hz, then 0.4 s still, start raised by 2 cm): the piece's position
  (mm) and angle (deg) error against the commanded displacement, and the largest joint error from the servo's
  setpoint during the move (mrad);
- the response delay: the time (ms) from the start of a commanded move until the piece has moved 0.05 mm;
- a known load (5, -3, 20 N applied 2.2 cm off the piece centre): the largest error of the reading (N / Nm);
- a flat press held still: the reading's f_z against the robotless mount's and against the contact's normal force,
  and f_z while pushing at full speed (the admittance's damping times the speed adds to the lead bound);
- IK at 30 level-5 starts: largest residual and failures;
- the time per control step as a ratio to the robotless mount's, measured in this run;
- then, on PegInHole-L1 under the scripted controller (seeds 0-5): the first contact's peak f_z (N) in the first
  15 steps and how far (mm) the peg rises after that peak (off the chamfer).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_tracking.py``
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401
from rd2_envs.spatial import quat_to_matrix, rotation_angle, rotvec_to_matrix

MOUNTS = ("robotless", "panda", "ur10", "kr60")
HOLD = np.zeros(6, dtype=np.float32)


def make(robot, **kwargs):
    return gym.make("rd2_envs/LapJoint-v0", robot=robot, **kwargs).unwrapped


def servo_error(env):
    return getattr(env.mount, "servo_error", lambda: 0.0)()


def move(env):
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
    p0, q0 = env.piece_pose_task()
    v = np.array([0.6, 0.0, -0.8]) * 0.012 / 1.2
    w = np.array([0.0, 1.0, 0.0]) * np.deg2rad(4.0) / 1.2
    action = np.concatenate([v / 0.02, w / np.deg2rad(5.0)]).astype(np.float32)
    worst, delay, started = 0.0, None, time.perf_counter()
    for step in range(30):
        env.step(action)
        worst = max(worst, servo_error(env))
        if delay is None and np.linalg.norm(env.piece_pose_task()[0] - p0) > 5e-5:
            delay = step
    seconds = (time.perf_counter() - started) / 30
    for _ in range(10):
        env.step(HOLD)
    p1, q1 = env.piece_pose_task()
    angle = rotation_angle(quat_to_matrix(q1) @ quat_to_matrix(q0).T @ rotvec_to_matrix(w * 1.2).T)
    return 1e3 * np.linalg.norm(p1 - p0 - v * 1.2), np.degrees(angle), 1e3 * worst, seconds


def response_delay_ms(env):
    """Physics steps until the piece has moved 0.05 mm after a full-speed command from rest (one control step)."""
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
    p0 = env.piece_pose_task()[0]
    mount = env.mount
    mount.command(np.array([0.02, 0.0, 0.0]), np.zeros(3))
    dt = getattr(mount, "physics_dt", 1.0 / 500.0)
    for step in range(round(0.04 / dt)):
        mount.substep(dt)
        env._step_physics()
        mount.sense()
        if np.linalg.norm(mount.piece_pose()[0] - p0) > 5e-5:
            mount.wrench()
            return 1e3 * (step + 1) * dt
    mount.wrench()
    return float("nan")


def known_load(env):
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.03], "angular_offset": [0.0, 0.0, 0.0]})
    client, tool = env.client, env.tool
    force, arm = np.array([5.0, -3.0, 20.0]), np.array([0.01, 0.02, 0.0])

    def point():
        pos, quat = client.getLinkState(tool.body, tool.piece_link)[4:6]
        return np.asarray(pos) + quat_to_matrix(quat) @ arm

    step = env._step_physics

    def pushed():
        client.applyExternalForce(tool.body, tool.piece_link, list(force), list(point()), client.WORLD_FRAME)
        step()

    env._step_physics = pushed
    for _ in range(40):
        _, _, _, _, info = env.step(HOLD)
    env._step_physics = step
    p_s, R_s = tool.sensor_pose()
    f_s = R_s.T @ force
    error = info["wrench"] - np.concatenate([f_s, np.cross(R_s.T @ (point() - p_s), f_s)])
    return np.abs(error[:3]).max(), np.abs(error[3:]).max()


def press(env):
    env.reset(seed=0, options={"linear_offset": [0.006, 0.0, 0.0], "angular_offset": [0.0, 0.0, 0.0]})
    for _ in range(80):  # at half speed: the KR60 rams a full-speed landing past the 500 N protective stop
        _, _, _, _, info = env.step(np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0], dtype=np.float32))
    pushing = info["wrench"][2]
    readings = []
    for _ in range(25):
        _, _, _, _, info = env.step(HOLD)
        readings.append(info["wrench"][2])
    normal = sum(c[9] for c in env.client.getContactPoints(env.tool.body, env.fixture))
    return float(np.mean(readings[-5:])), normal, pushing


def ik_starts(robot):
    env = make(robot, level=5)
    residuals, failures = [0.0], 0
    for seed in range(30):
        try:
            env.reset(seed=seed)
            residuals.append(getattr(env.mount, "last_ik_residual", 0.0))
        except RuntimeError:
            failures += 1
    env.close()
    return max(residuals), failures


def first_contact(robot, seeds=range(6)):
    """Scripted PegInHole-L1: mean and largest first-contact peak f_z, and the mean rise after the peak."""
    env = gym.make("rd2_envs/PegInHole-L1-v0", robot=robot)
    controller = env.unwrapped.scripted_controller()
    peaks, rises = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        controller.reset()
        forces, heights = [], []
        for _ in range(15):
            obs, _, terminated, truncated, info = env.step(controller(obs))
            forces.append(info["wrench"][2])
            heights.append(env.unwrapped.piece_pose_task()[0][2])
            if terminated or truncated:
                break
        peak = int(np.argmax(forces))
        peaks.append(forces[peak])
        rises.append(1e3 * (max(heights[peak:]) - heights[peak]))
    env.close()
    return float(np.mean(peaks)), float(np.max(peaks)), float(np.mean(rises))


def main():
    print(
        "| mount | 12 mm / 4 deg move error (mm / deg) | servo error (mrad) | response delay (ms) | known load error "
        "(N / Nm) | press held f_z (N) vs robotless, vs contact | f_z pushing at 1 cm/s (N) | IK residual, failures | "
        "time per step vs robotless |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    reference_seconds, reference_press = None, None
    for robot in MOUNTS:
        env = make(robot)
        dp, angle, servo, seconds = move(env)
        delay = response_delay_ms(env)
        load_f, load_t = known_load(env)
        held, normal, pushing = press(env)
        env.close()
        residual, failures = ik_starts(robot)
        reference_seconds = reference_seconds or seconds
        reference_press = reference_press or held
        print(
            f"| {robot} | {dp:.3f} / {angle:.3f} | {servo:.2f} | {delay:.0f} | {load_f:.3f} / {load_t:.4f} | "
            f"{held:.1f}: {held / reference_press - 1:+.1%}, {held / normal - 1:+.1%} | {pushing:.0f} | "
            f"{residual:.1e}, {failures} | {seconds / reference_seconds:.1f}x |"
        )
    print("\n| mount | first-contact peak f_z, mean / max (N) | rise after the peak (mm) |")
    print("|---|---|---|")
    for robot in MOUNTS:
        mean, largest, rise = first_contact(robot)
        print(f"| {robot} | {mean:.1f} / {largest:.1f} | {rise:.2f} |")


if __name__ == "__main__":
    main()
