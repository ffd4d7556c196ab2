"""Does each mount read a held press's centre of pressure where the robotless drive reads it?

The scripted search slides by the contact's centre of pressure, ``(-tau_y, tau_x) / f_z`` about the piece centre. Here
the peg starts 6 mm off the hole along +x, +y or -x, lands (guarded approach), and the force reflex
(``FORCE_REFLEX``: no search, no compliance) holds 15 N with an ideal sensor (no noise, no offset); over control
steps 30-59 it prints the mean centre of pressure from the reading and from the true contact wrench, and the
standard deviation of the reading (zero where the piece is still: a mount that rings shows it here).

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/press_compass.py --robots robotless panda ur10 kr60``
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import FORCE_REFLEX, ScriptedController
from rd2_envs.units import FORCE_SCALE, TORQUE_SCALE

OFFSETS_MM = ((6.0, 0.0), (0.0, 6.0), (-6.0, 0.0))


def centre_of_pressure(wrench: np.ndarray, sensor_to_piece: np.ndarray) -> np.ndarray:
    """(x, y) in mm of the vertical load's centre about the piece centre, as the scripted controller computes it."""
    tau = wrench[3:] - np.cross(sensor_to_piece, wrench[:3])
    return np.array([-tau[1], tau[0]]) / wrench[2] * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--robots", nargs="+", default=["robotless", "panda", "ur10", "kr60"])
    args = parser.parse_args()
    scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
    print("| mount | start offset (mm) | f_z (N) | centre of pressure read (mm) | from the true wrench (mm) | "
          "reading std: f_x, f_y (N) / tau_x, tau_y (Nm) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for robot in args.robots:
        env = gym.make(args.env, robot=robot, sensor_noise=(0.0, 0.0), sensor_bias=(0.0, 0.0))
        for dx, dy in OFFSETS_MM:
            controller = ScriptedController.for_env(env, **FORCE_REFLEX)
            options = {"linear_offset": [dx * 1e-3, dy * 1e-3, 0.0], "angular_offset": [0.0, 0.0, 0.0]}
            obs, _ = env.reset(seed=0, options=options)
            controller.reset()
            readings, true = [], []
            for step in range(60):
                obs, _, terminated, truncated, info = env.step(controller(obs))
                if step >= 30:
                    readings.append(obs * scale)
                    true.append(info["wrench"])
                if terminated or truncated:
                    break
            lever = np.asarray(controller.sensor_to_piece)
            mean, std = np.mean(readings, axis=0), np.std(readings, axis=0)
            read, actual = centre_of_pressure(mean, lever), centre_of_pressure(np.mean(true, axis=0), lever)
            print(
                f"| {robot} | ({dx:+.0f}, {dy:+.0f}) | {mean[2]:.1f} | ({read[0]:+.2f}, {read[1]:+.2f}) | "
                f"({actual[0]:+.2f}, {actual[1]:+.2f}) | {std[0]:.2f}, {std[1]:.2f} / {std[3]:.3f}, {std[4]:.3f} |",
                flush=True,
            )
        env.close()


if __name__ == "__main__":
    main()
