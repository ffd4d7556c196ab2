"""Why a policy trained robotless loses its episodes on an arm: the same motion, read through each mount.

For each episode seed the policy runs closed-loop on the robotless mount; its action sequence is then replayed
open-loop on each arm from the same seed (same start; an ideal sensor everywhere, so no noise draw differs). Per
mount it reports:

- **replayed, seated**: how often the robotless action sequence still assembles on the arm. High means the arm
  reproduces the robotless motion and contact; the policy's failures on the arm then come from what it reads.
- **piece apart (mm)**: the piece's distance from where it was robotless at the same step, mean over the
  episodes, at steps 5, 20 and 80 (the replay drifts off the robotless path once the contacts differ).
- **obs gap**: the mean absolute difference of each observation channel, in the policy's normalised units (the
  training run's ``VecNormalize`` standard deviations), over the first ``--early`` steps, where the piece is
  still on the robotless path; ``f`` the force, ``tau`` the torque channels.
- **action gap**: the policy's action on the arm's observation sequence (unrolled from the episode's start, as
  the policy would see it) against its robotless action at the same step, as a fraction of the action range;
  and the share of steps where the two disagree on the sign of the lateral (x, y) velocity.
- **closed loop, seated**: the policy closed-loop on the arm from the same seeds.

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/arm_observation_gap.py --episodes 10``
(the shipped lap-joint policy, LapJoint-L2 starts, episode seeds 0-9).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from sb3_rd2.evaluation import CONDITIONS, PolicyController, load_policy, make_env

ARMS = ("panda", "ur10", "kr60")
STEPS_APART = (5, 20, 80)


def record(env: Any, controller: Any, seed: int, options: dict) -> dict[str, Any]:
    """One episode of ``controller`` (a callable on the observation) through the package's episode loop:
    the observation each action answered, the actions, the piece positions after each step."""
    from rd2_envs.scripted import run_episode

    observations: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    positions: list[np.ndarray] = []

    class Recorded:
        def reset(self) -> None:
            controller.reset()

        def __call__(self, obs: np.ndarray) -> np.ndarray:
            observations.append(obs)
            action = np.asarray(controller(obs), dtype=np.float32)
            actions.append(action)
            return action

    def on_step(step: int, action: np.ndarray, obs: np.ndarray, info: dict) -> None:
        positions.append(env.unwrapped.piece_pose_task()[0])

    end = run_episode(env, Recorded(), seed, options, on_step=on_step)
    return {
        "obs": np.array(observations),
        "actions": np.array(actions),
        "positions": np.array(positions),
        "seated": bool(end.get("is_success", False)),
    }


class Replay:
    """Play a recorded action sequence, then hold still."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.step = actions, 0

    def reset(self) -> None:
        self.step = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action = self.actions[self.step] if self.step < len(self.actions) else np.zeros_like(self.actions[0])
        self.step += 1
        return action


def policy_actions(policy: Any, observations: np.ndarray) -> np.ndarray:
    """The deterministic policy's actions along ``observations``, unrolled from the episode's start."""
    controller = PolicyController(policy)
    return np.array([controller(o) for o in observations])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sb3_rd2/policies/rd2_lap_joint_L5.zip")
    parser.add_argument("--task", default="lap-joint")
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--robots", nargs="+", default=list(ARMS))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--early", type=int, default=20, help="steps over which the observation gap is averaged")
    parser.add_argument("--no-closed-loop", action="store_true", help="skip the policy's own closed-loop arm episodes")
    args = parser.parse_args()

    condition = CONDITIONS["ideal-sensor"]
    robotless = make_env(args.task, "robotless", args.level, condition)
    policy = load_policy(args.model, robotless)
    statistics = getattr(policy, "statistics", None)
    std = np.ones(6) if statistics is None else np.sqrt(statistics.obs_rms.var[:6] + statistics.epsilon)
    rng = np.random.default_rng(args.seed)
    seeds = [args.seed + i for i in range(args.episodes)]
    options = [condition.reset_options(rng) for _ in seeds]
    references = [record(robotless, PolicyController(policy), s, o) for s, o in zip(seeds, options, strict=True)]
    print(f"robotless closed loop: {sum(r['seated'] for r in references)} / {len(seeds)} seated")
    print(
        "| mount | replayed, seated | closed loop, seated | piece apart at steps 5, 20, 80 (mm) | obs gap f_x, f_y, f_z | "
        "obs gap tau_x, tau_y, tau_z | action gap | lateral sign flips |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        env = make_env(args.task, robot, args.level, condition)
        replayed, closed, apart, obs_gap, action_gap, flips = 0, 0, [], [], [], []
        for seed, option, ref in zip(seeds, options, references, strict=True):
            arm = record(env, Replay(ref["actions"]), seed, option)
            replayed += arm["seated"]
            n = min(len(arm["actions"]), len(ref["actions"]))
            distance = np.linalg.norm(arm["positions"][:n] - ref["positions"][:n], axis=1) * 1e3
            apart.append([distance[min(k, n - 1)] for k in STEPS_APART])
            early = min(n, args.early)
            obs_gap.append((np.abs(arm["obs"][:early, :6] - ref["obs"][:early, :6]) / std).mean(axis=0))
            answered = policy_actions(policy, arm["obs"][:n])
            action_gap.append(np.abs(answered - ref["actions"][:n]).mean() / 2.0)  # actions lie in [-1, 1]
            flips.append(np.mean(np.sign(answered[:, :2]) != np.sign(ref["actions"][:n, :2])))
            if not args.no_closed_loop:
                closed += record(env, PolicyController(policy), seed, option)["seated"]
        gap = np.mean(obs_gap, axis=0)
        closed_text = "" if args.no_closed_loop else f"{closed} / {len(seeds)}"
        apart_text = ", ".join(f"{a:.2f}" for a in np.mean(apart, axis=0))
        print(
            f"| {robot} | {replayed} / {len(seeds)} | {closed_text} | {apart_text} | "
            f"{gap[0]:.2f}, {gap[1]:.2f}, {gap[2]:.2f} | {gap[3]:.2f}, {gap[4]:.2f}, {gap[5]:.2f} | "
            f"{np.mean(action_gap):.3f} | {np.mean(flips):.2f} |",
            flush=True,
        )
        env.close()


if __name__ == "__main__":
    main()
