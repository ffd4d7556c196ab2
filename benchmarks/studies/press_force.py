"""How hard a policy presses on each mount: peak contact force, the press command behind it, and the cell's bound.

A cell's admittance loop adds the policy's twist to its own velocity, so a piece held against a surface presses
with the drive's spring (``K`` times the lead bound, the training drive's cap) plus the loop's damping ``D`` times
the commanded speed (:class:`rd2_envs.mounts.arm.Admittance`). ``D`` grows with the arm's stiffness and the
interface's delay; on the KR60 it is about 26 times the Panda's. This rolls a policy out from the same starts on
each mount and prints, per episode, how it ended, the peak force at the sensor, the press command (``a_z``) over
the five steps up to that peak, and the cell's static bound at that command, ``K lead + D |v_z|``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/press_force.py \\
        --model sb3_rd2/policies/rd2_lap_joint_L5.zip --task lap-joint --robots robotless panda ur10 kr60
"""

from __future__ import annotations

import argparse

import numpy as np

from rd2_envs.mounts.arm import Admittance
from rd2_envs.units import MAX_LINEAR_SPEED
from sb3_rd2.evaluation import CONDITIONS, load_policy, make_env


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sb3_rd2/policies/rd2_lap_joint_L5.zip")
    parser.add_argument("--task", default="lap-joint", choices=("lap-joint", "peg-in-hole"))
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--robots", nargs="+", default=["robotless", "panda", "ur10", "kr60"])
    parser.add_argument("--episodes", type=int, default=3, help="episode seeds 0 ..")
    parser.add_argument("--condition", default="nominal", choices=sorted(CONDITIONS), help="e.g. arm-rated-speed")
    args = parser.parse_args(argv)

    print("| mount | seed | end (step) | peak force (N) | a_z, 5 steps to the peak | D_z (N s/m) | K lead + D v_z (N) |")
    print("|---|---|---|---|---|---|---|")
    for robot in args.robots:
        env = make_env(args.task, robot, args.level, CONDITIONS[args.condition])
        policy = load_policy(args.model, env)
        for seed in range(args.episodes):
            obs, _ = env.reset(seed=seed)
            state, start, forces, press = None, True, [], []
            terminated = truncated = False
            while not (terminated or truncated):
                action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                start = False
                forces.append(float(np.linalg.norm(info["wrench"][:3])))
                press.append(float(np.asarray(action).ravel()[2]))
            end = "stop" if "protective_stop" in info else "seated" if info.get("is_success") else "not seated"
            peak = int(np.argmax(forces))
            recent = press[max(0, peak - 4) : peak + 1]
            loop: Admittance | None = getattr(env.unwrapped.mount, "admittance", None)  # None: the drive
            if loop is None:
                damping, bound = "-", "-"
            else:
                speed = abs(float(np.mean(recent))) * MAX_LINEAR_SPEED
                if loop.max_speed is not None:  # the rated cell slows the twist (z binds on every arm it slows)
                    speed = min(speed, float(loop.max_speed[2]))
                damping = f"{loop.damping[2]:.0f}"
                bound = f"{loop.stiffness[2] * loop.max_lead[2] + loop.damping[2] * speed:.0f}"
            commands = ", ".join(f"{value:+.2f}" for value in recent)
            print(f"| {robot} | {seed} | {end} ({len(forces)}) | {forces[peak]:.0f} | {commands} | {damping} | {bound} |")
        env.close()


if __name__ == "__main__":
    main()
