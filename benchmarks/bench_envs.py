"""Env stepping speed against raw PyBullet stepping of the same scene with the same substeps, in the same run.

For each task and two situations (free space; pressing on the fixture, the contact-rich case) it times
``env.step`` and, on the same world restored to the same state, ``SUBSTEPS`` bare ``stepSimulation`` calls per
control step. Gravity is off in the raw stepping (the env compensates the tool's weight) and sleeping is disabled
so Bullet cannot skip the tool. In free space the tool is at rest and stays where the env held it. When pressing,
the env's drive is replaced by a fixed user constraint solved inside Bullet (no Python per substep) whose target
lies ``PRESS_DEPTH`` below the pose the env reached, with its force limit set to the contact force the env pressed
with, so the raw scene keeps the same contacts carrying the same load. The constraint's rows make the raw steps a
little dearer than bare stepping (about 1 us per substep on a free tool), so the pressing ratios lean slightly in
the env's favour. The contact count and total normal force on the tool after each timing
are printed for both, so one can check that the two time the same scene. The ratio (env / raw control steps
per second) measures the env's own overhead: the drive, the F/T sampling, the reward. Rounds alternate env and
raw timing and the median ratio is reported (the machine is shared).

A second table times whole episodes of the scripted controller (``rd2_envs/scripted.py``) at each level: there the
raw side is the time Bullet's own ``stepSimulation`` calls take inside the env's steps, so it is literally the
same scene, substeps and trajectory, with the turning, sliding and approach a real episode has. Its ratio is the
physics' share of ``env.step``; the timing wrapper's two clock reads per substep count against the env. The share
of control steps that end in contact is printed next to it.

A third table times the arm mounts against the robotless mount on the same scripted episodes (``--mount-episodes``
per mount and round, the rounds alternating the mounts, medians reported): env steps/s of each mount and its
ratio to the robotless env's, with each arm's physics rate and the episodes' success.

Run: ``python benchmarks/bench_envs.py [--steps 300] [--rounds 5] [--episodes 10] [--mount-episodes 3]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from rd2_envs.assembly_env import PHYSICS_DT, SUBSTEPS, AssemblyEnv

DOWN = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0], dtype=np.float32)
HOLD = np.zeros(6, dtype=np.float32)
#: (name, reset options, action): where the tool is while it is timed
SITUATIONS = {
    "free space": ({"linear_offset": [0.0, 0.0, 0.05], "angular_offset": [0.0, 0.0, 0.0]}, HOLD),
    "pressing": ({"linear_offset": [0.006, 0.0, 0.0], "angular_offset": [0.0, 0.0, 0.0]}, DOWN),
}
#: how far (m) below the pressed pose the raw holding constraint aims, so that it pushes at its force limit
PRESS_DEPTH = 5e-3


def contacts(env: AssemblyEnv) -> tuple[int, float]:
    """Number of contact points on the tool and their total normal force (N), from the last physics step."""
    points = env.client.getContactPoints(bodyA=env.tool.body)
    return len(points), float(sum(point[9] for point in points))


def _prepare(env: AssemblyEnv, options: dict, action: np.ndarray) -> tuple[int, float]:
    """Reset into the situation and step until it is steady; return a saved state to restart the timings from and
    the normal force the env presses with there."""
    env.reset(seed=0, options=options)
    forces = []
    for step in range(50):  # reach the surface and settle; the force is the mean over the last 10 steps
        env.step(action)
        if step >= 40:
            forces.append(contacts(env)[1])
    return env.client.saveState(), float(np.mean(forces))


def _time_env(env: AssemblyEnv, state: int, action: np.ndarray, steps: int) -> tuple[float, tuple[int, float]]:
    env.client.restoreState(stateId=state)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - start), contacts(env)


def _time_raw(env: AssemblyEnv, state: int, steps: int, press_force: float) -> tuple[float, tuple[int, float]]:
    """Bare stepping from the same state; when pressing, the tool is held by a fixed constraint (module docstring)."""
    client = env.client
    client.restoreState(stateId=state)
    client.changeDynamics(env.tool.body, -1, activationState=client.ACTIVATION_STATE_DISABLE_SLEEPING)
    client.setGravity(0.0, 0.0, 0.0)
    hold = None
    if press_force > 0.0:  # in free space the tool is at rest and, without gravity, stays there unheld
        pos, quat = client.getBasePositionAndOrientation(env.tool.body)
        target = list(np.asarray(pos) + env._task_R @ np.array([0.0, 0.0, -PRESS_DEPTH]))
        hold = client.createConstraint(
            env.tool.body, -1, -1, -1, client.JOINT_FIXED, [0, 0, 0], [0, 0, 0], target, childFrameOrientation=quat
        )
        client.changeConstraint(hold, target, jointChildFrameOrientation=quat, maxForce=press_force)
    step = client.stepSimulation
    start = time.perf_counter()
    for _ in range(steps):
        for _ in range(SUBSTEPS):
            step()
    rate = steps / (time.perf_counter() - start)
    scene = contacts(env)
    if hold is not None:
        client.removeConstraint(hold)
    client.setGravity(0.0, 0.0, -9.81)
    return rate, scene


def bench(task: str, situation: str, steps: int, rounds: int) -> dict[str, float]:
    """Median env and raw control steps per second, their median ratio, and the contact scene of both."""
    options, action = SITUATIONS[situation]
    env = AssemblyEnv(task=task, max_episode_steps=10**9, workspace=None)  # the free-space scene is above the region
    try:
        state, force = _prepare(env, options, action)
        press_force = force if situation == "pressing" else 0.0
        env_rates, raw_rates, ratios, env_scenes, raw_scenes = [], [], [], [], []
        for _ in range(rounds):
            env_rate, env_scene = _time_env(env, state, action, steps)
            raw_rate, raw_scene = _time_raw(env, state, steps, press_force)
            env_rates.append(env_rate)
            raw_rates.append(raw_rate)
            ratios.append(env_rate / raw_rate)
            env_scenes.append(env_scene)
            raw_scenes.append(raw_scene)
        return {
            "env": statistics.median(env_rates),
            "raw": statistics.median(raw_rates),
            "ratio": statistics.median(ratios),
            "env_contacts": statistics.median(n for n, _ in env_scenes),
            "env_force": statistics.median(f for _, f in env_scenes),
            "raw_contacts": statistics.median(n for n, _ in raw_scenes),
            "raw_force": statistics.median(f for _, f in raw_scenes),
        }
    finally:
        env.close()


def bench_episodes(task: str, level: int, episodes: int) -> dict[str, float]:
    """Scripted-controller episodes: env steps/s, the same steps' physics-only rate, their ratio, contact share."""
    env = AssemblyEnv(task=task, level=level)
    physics_step, physics = env._step_physics, [0.0]

    def timed_physics_step() -> None:
        start = time.perf_counter()
        physics_step()
        physics[0] += time.perf_counter() - start

    env._step_physics = timed_physics_step
    controller = env.scripted_controller()
    total, steps, in_contact, successes = 0.0, 0, 0, 0
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=episode)
            controller.reset()
            done = False
            while not done:
                action = controller(obs)
                start = time.perf_counter()
                obs, _, terminated, truncated, info = env.step(action)
                total += time.perf_counter() - start
                steps += 1
                in_contact += contacts(env)[0] > 0
                done = terminated or truncated
            successes += bool(info["is_success"])
    finally:
        env.close()
    return {
        "env": steps / total,
        "raw": steps / physics[0],
        "ratio": physics[0] / total,
        "contact": in_contact / steps,
        "steps": steps,
        "success": successes / episodes,
    }


MOUNTS = ("robotless", "panda", "ur10", "kr60")


def _scripted_rate(env: AssemblyEnv, episodes: int, first_seed: int) -> tuple[float, float]:
    """Env steps/s over ``episodes`` scripted episodes, and their success rate."""
    controller = env.scripted_controller()
    total, steps, successes = 0.0, 0, 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=first_seed + episode)
        controller.reset()
        done, info = False, {}
        while not done:
            action = controller(obs)
            start = time.perf_counter()
            obs, _, terminated, truncated, info = env.step(action)
            total += time.perf_counter() - start
            steps += 1
            done = terminated or truncated
        successes += bool(info["is_success"])
    return steps / total, successes / episodes


def bench_mounts(task: str, level: int, episodes: int, rounds: int) -> dict[str, dict[str, float]]:
    """Per mount: median env steps/s over alternating rounds, the median ratio to robotless, physics rate, success."""
    envs = {mount: AssemblyEnv(task=task, level=level, robot=mount) for mount in MOUNTS}
    rates: dict[str, list[float]] = {mount: [] for mount in MOUNTS}
    ratios: dict[str, list[float]] = {mount: [] for mount in MOUNTS}
    success: dict[str, list[float]] = {mount: [] for mount in MOUNTS}
    try:
        for round_ in range(rounds):
            measured = {}
            for mount, env in envs.items():
                measured[mount], rate = _scripted_rate(env, episodes, round_ * episodes)
                success[mount].append(rate)
            for mount in MOUNTS:
                rates[mount].append(measured[mount])
                ratios[mount].append(measured[mount] / measured["robotless"])
        return {
            mount: {
                "rate": statistics.median(rates[mount]),
                "ratio": statistics.median(ratios[mount]),
                "physics_hz": 1.0 / getattr(envs[mount].mount, "physics_dt", PHYSICS_DT),
                "success": statistics.mean(success[mount]),
            }
            for mount in MOUNTS
        }
    finally:
        for env in envs.values():
            env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="control steps per timing")
    parser.add_argument("--rounds", type=int, default=5, help="alternating env/raw rounds (median reported)")
    parser.add_argument("--episodes", type=int, default=10, help="scripted episodes per level (0: skip that table)")
    parser.add_argument("--mount-episodes", type=int, default=3, help="scripted episodes per mount and round (0: skip)")
    args = parser.parse_args()
    print(
        f"{'task':<12} {'situation':<11} {'env steps/s':>11} {'raw steps/s':>11} {'ratio':>6}"
        f" {'env contacts / N':>17} {'raw contacts / N':>17}  (control steps of {SUBSTEPS} substeps)"
    )
    for task in ("lap_joint", "peg_in_hole"):
        for situation in SITUATIONS:
            r = bench(task, situation, args.steps, args.rounds)
            env_scene = f"{r['env_contacts']:.0f} / {r['env_force']:.1f}"
            raw_scene = f"{r['raw_contacts']:.0f} / {r['raw_force']:.1f}"
            print(
                f"{task:<12} {situation:<11} {r['env']:>11.0f} {r['raw']:>11.0f} {r['ratio']:>6.2f}"
                f" {env_scene:>17} {raw_scene:>17}"
            )

    if args.episodes > 0:
        print(
            f"\n{'task':<12} {'level':>5} {'env steps/s':>11} {'raw steps/s':>11} {'ratio':>6} {'in contact':>10}"
            f" {'steps':>6} {'success':>7}  (scripted episodes; raw = the physics steps inside them)"
        )
        for task in ("lap_joint", "peg_in_hole"):
            for level in range(1, 6):
                r = bench_episodes(task, level, args.episodes)
                print(
                    f"{task:<12} {level:>5} {r['env']:>11.0f} {r['raw']:>11.0f} {r['ratio']:>6.2f} {r['contact']:>10.2f}"
                    f" {r['steps']:>6.0f} {r['success']:>7.2f}"
                )

    if args.mount_episodes > 0:
        print(
            f"\n{'task':<12} {'level':>5} {'mount':<10} {'physics Hz':>10} {'env steps/s':>11} {'vs robotless':>12}"
            f" {'success':>7}  (scripted episodes, {args.rounds} alternating rounds, medians)"
        )
        for task, level in (("peg_in_hole", 1), ("lap_joint", 2)):
            for mount, r in bench_mounts(task, level, args.mount_episodes, args.rounds).items():
                print(
                    f"{task:<12} {level:>5} {mount:<10} {r['physics_hz']:>10.0f} {r['rate']:>11.0f} {r['ratio']:>12.3f}"
                    f" {r['success']:>7.2f}"
                )


if __name__ == "__main__":
    main()
