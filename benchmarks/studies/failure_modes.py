"""Where the failed episodes end: jammed in the fit, on the surface near the hole, lost, stopped or out of the region.

Each policy is rolled out on the same seeded episodes of one level (``rd2_envs.scripted.run_episode``, the
package's episode loop), and each episode is classed by how it ended and where the piece then was, in the task
frame (simulator state, which no policy reads):

- ``seated``: the task's success test;
- ``protective stop`` / ``left the region``: the env's early ends (contact force beyond the sensor's rating, piece
  beyond the search region);
- ``jammed in the fit``: the episode ran out with the piece entered (below the task's ``entry_height``) but not
  seated: wedged, tilted or not pushed home;
- ``on the surface, near``: ran out on top of the fixture within ``--near-mm`` of the goal's axis;
- ``on the surface, lost``: ran out on top of the fixture further away.

A second table says where the seated episodes' time goes: the steps before the piece enters the fit for good
(below the task's ``entry_height``: the search) and after (the insertion), the mean magnitude of the action per
twist axis in each phase (normalised, 0 .. 1), and the mean downward command while inserting.

``--condition`` rolls out under one of ``rd2 evaluate``'s conditions, on the same episodes as its cell of that
level; the table then also gives each class's mean friction coefficient of the episode, as a multiple of the
task's (``friction-noise-20`` draws it per episode).

Command (the shipped peg policy, the scripted controller and the open-loop plan on 40 level-3 episodes):

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/failure_modes.py sb3_rd2/policies/rd2_peg_in_hole_L3.zip \\
        scripted open-loop --env rd2_envs/PegInHole-L3-v0 --episodes 40
"""

from __future__ import annotations

import argparse
import collections
import math

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import run_episode
from rd2_envs.spatial import quat_angle
from sb3_rd2.evaluation import PolicyController, get_condition, load_policy

CLASSES = (
    "seated",
    "jammed in the fit",
    "on the surface, near",
    "on the surface, lost",
    "protective stop",
    "left the region",
)


AXES = ("vx", "vy", "vz", "wx", "wy", "wz")


def piece_state(env: gym.Env) -> tuple[float, float, float]:
    """The piece's lateral distance from the goal's axis (m), its height above the goal (m), and its tilt from the
    goal orientation (deg)."""
    unwrapped = env.unwrapped
    p, q = unwrapped.piece_pose_task()
    goal = np.asarray(unwrapped.task.goal_position)
    return float(np.linalg.norm(p[:2] - goal[:2])), float(p[2] - goal[2]), math.degrees(quat_angle(q))


def classify(env: gym.Env, end: dict, near_mm: float) -> tuple[str, float, float, float]:
    """The class of a finished episode, with the piece's lateral distance from the goal's axis (mm), its height
    above the seat (mm) and its tilt from the goal orientation (deg)."""
    unwrapped = env.unwrapped
    lateral, height, angle_deg = piece_state(env)
    lateral_mm = lateral * 1e3
    if end.get("is_success", False):
        kind = "seated"
    elif "protective_stop" in end:
        kind = "protective stop"
    elif "workspace_exit" in end:
        kind = "left the region"
    elif height < unwrapped.task.entry_height:  # the piece centre's height above the goal, as the task's start pose
        kind = "jammed in the fit"
    elif lateral_mm <= near_mm:
        kind = "on the surface, near"
    else:
        kind = "on the surface, lost"
    return kind, lateral_mm, height * 1e3, angle_deg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", help="model zips, 'scripted' or 'open-loop'")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L3-v0")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--near-mm", type=float, default=3.0, help="'near' radius about the goal's axis (mm)")
    parser.add_argument("--condition", default="nominal", help="an rd2 evaluate condition (default nominal)")
    args = parser.parse_args()
    condition = get_condition(args.condition)
    env = gym.make(args.env, **condition.env_kwargs)
    print(f"{args.env}, {args.condition}, episode seeds {args.seed}-{args.seed + args.episodes - 1}")
    print("| policy | " + " | ".join(CLASSES) + " | steps to seat | jammed: height above seat, tilt | "
          "friction (x the task's), " + ", ".join(CLASSES) + " |")  # fmt: skip
    print("|---|" + "---|" * (len(CLASSES) + 3))
    entry_height = env.unwrapped.task.entry_height
    phases: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for name in args.policies:
        controller = PolicyController(load_policy(name, env))
        ends: dict[str, list[tuple[int, float, float, float]]] = collections.defaultdict(list)
        frictions: dict[str, list[float]] = collections.defaultdict(list)
        rng = np.random.default_rng(args.seed)  # the condition's draws, as rd2 evaluate makes them
        for i in range(args.episodes):
            actions: list[np.ndarray] = []
            entered: list[bool] = []

            def record(
                _step: int, action: np.ndarray, _obs: np.ndarray, _info: dict, actions=actions, entered=entered
            ) -> None:
                actions.append(np.asarray(action, dtype=float).ravel())
                entered.append(piece_state(env)[1] < entry_height)

            end = run_episode(env, controller, args.seed + i, condition.reset_options(rng), on_step=record)
            kind, lateral_mm, height_mm, angle_deg = classify(env, end, args.near_mm)
            ends[kind].append((end["steps"], lateral_mm, height_mm, angle_deg))
            frictions[kind].append(env.unwrapped.friction / env.unwrapped.task.friction)
            if kind == "seated":
                phases.setdefault(name, []).append((np.array(actions), np.array(entered)))
        seated = [steps for steps, *_ in ends["seated"]]
        jammed = ends["jammed in the fit"]
        jam_text = (
            f"{np.mean([h for _, _, h, _ in jammed]):.1f} mm, {np.mean([a for *_, a in jammed]):.1f} deg" if jammed else "-"
        )
        counts = " | ".join(str(len(ends[kind])) for kind in CLASSES)
        steps = f"{np.mean(seated):.0f}" if seated else "-"
        friction = ", ".join(f"{np.mean(frictions[kind]):.2f}" if frictions[kind] else "-" for kind in CLASSES)
        print(f"| {name} | {counts} | {steps} | {jam_text} | {friction} |", flush=True)
    print("\nWhere the seated episodes' time goes: steps before and after the piece enters the fit, and the mean")
    print("magnitude of the action per axis (normalised) in each phase\n")
    print("| policy | seated | steps searching | steps inserting | mean abs action searching (" + ", ".join(AXES) + ") | "
          "mean abs action inserting | mean vz inserting |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name, episodes in phases.items():
        # an episode enters once for good or touches the fit and comes out: its insertion starts at the last entry
        starts = [len(entered) - int(np.argmin(entered[::-1])) if not entered.all() else 0 for _, entered in episodes]
        search = np.concatenate([actions[:start] for (actions, _), start in zip(episodes, starts, strict=True)])
        insert = np.concatenate([actions[start:] for (actions, _), start in zip(episodes, starts, strict=True)])
        lengths = [len(actions) for actions, _ in episodes]

        def magnitude(values: np.ndarray) -> str:
            return ", ".join(f"{v:.2f}" for v in np.abs(values).mean(axis=0)) if len(values) else "-"

        print(f"| {name} | {len(episodes)} | {np.mean(starts):.0f} | {np.mean(lengths) - np.mean(starts):.0f} | "
              f"{magnitude(search)} | {magnitude(insert)} | {insert[:, 2].mean():+.2f} |")  # fmt: skip
    env.close()


if __name__ == "__main__":
    main()
