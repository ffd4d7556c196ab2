"""Does a trained critic know which way the hole is? Its sideways action gradient against the true direction.

Runs the saved policy deterministically (or, with ``--driver reflex``, the force reflex without the search,
which holds the peg where it landed at 15 N: the same histories for every model) from ``--starts`` level
starts (episode seeds 0, 1, ...). At every
``--every``-th step from ``--from-step`` on, the first critic is unrolled over the last ``sequence_length``
steps of the episode (the window it is trained on, from a zero state), and its gradient dQ/d(vx, vy) at the
policy's action is compared with the direction from the peg to the hole's axis (the truth the critic never
sees). Prints the mean cosine between the two (1: the critic would slide the peg straight to the hole, 0: no
idea, -1: away) and the mean gradient magnitude, per band of the peg's distance from the axis.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/critic_direction.py MODEL.zip --env rd2_envs/PegInHole-L2-v0
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import FORCE_REFLEX, run_episode
from sb3_rd2 import RD2
from sb3_rd2.evaluation import PolicyController, load_policy
from sb3_rd2.rd2.policies import RecurrentCritics


def trace_to_hole(env: gym.Env, controller: Any, seed: int) -> tuple[list, list, list]:
    """One episode of ``controller``: per step, the observation it acted on, its action, and the vector (m) from
    the piece to the goal's axis in the task frame before the action."""
    observations, actions, towards = [], [], []
    first, _ = env.reset(seed=seed)
    unwrapped = env.unwrapped
    towards.append(unwrapped.task.goal_position[:2] - unwrapped.piece_pose_task()[0][:2])

    def record(step: int, action: np.ndarray, obs: np.ndarray, info: dict) -> None:
        actions.append(np.asarray(action))
        observations.append(obs)
        towards.append(unwrapped.task.goal_position[:2] - unwrapped.piece_pose_task()[0][:2])

    run_episode(env, controller, seed=seed, on_step=record)
    return [first, *observations[:-1]], actions, towards[:-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--from-step", type=int, default=20)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--driver", choices=["policy", "reflex"], default="policy", help="what moves the peg")
    parser.add_argument("--env-kwargs", default="{}", help="a Python dict literal, e.g. \"{'sensor_bias': (0, 0)}\"")
    args = parser.parse_args()
    import ast

    env = gym.make(args.env, **ast.literal_eval(args.env_kwargs))
    model = RD2.load(args.model, device="cpu")
    critic = model.critic.critics[0] if isinstance(model.critic, RecurrentCritics) else model.critic
    m = model.sequence_length
    if args.driver == "policy":
        controller = PolicyController(load_policy(args.model, env))
    else:
        controller = env.unwrapped.scripted_controller(**FORCE_REFLEX)
    bands = {"0-4 mm": (0.0, 4e-3), "4-6 mm": (4e-3, 6e-3), "6-8 mm": (6e-3, 8e-3), "8+ mm": (8e-3, 1.0)}
    cosines: dict[str, list[float]] = {name: [] for name in bands}
    magnitudes: dict[str, list[float]] = {name: [] for name in bands}
    for seed in range(args.starts):
        observations, actions, towards = trace_to_hole(env, controller, seed)
        actions = [model.policy.scale_action(a) for a in actions]
        for t in range(max(args.from_step, m - 1), len(actions), args.every):
            window = slice(t - m + 1, t + 1)
            obs = th.as_tensor(np.array(observations[window]), dtype=th.float32)[None]
            act = th.as_tensor(np.array(actions[window]), dtype=th.float32)[None].requires_grad_(True)
            previous = th.cat([th.zeros_like(act[:, :1]), act[:, :-1]], dim=1).detach()
            q, _ = critic(obs, act, previous_actions=previous)
            q[0, -1, 0].backward()
            gradient = act.grad[0, -1, :2].numpy()
            direction = towards[t]
            distance = float(np.linalg.norm(direction))
            band = next(name for name, (lo, hi) in bands.items() if lo <= distance < hi)
            norm = float(np.linalg.norm(gradient))
            if norm > 0 and distance > 0:
                cosines[band].append(float(gradient @ direction) / (norm * distance))
                magnitudes[band].append(norm)
    print(f"{args.model} on {args.env}, driven by the {args.driver}, {args.starts} starts, critic windows of {m} steps")
    print("| peg's distance from the axis | windows | mean cosine of dQ/d(vx, vy) with the way to the hole | mean norm |")
    print("|---|---|---|---|")
    for name in bands:
        if cosines[name]:
            print(f"| {name} | {len(cosines[name])} | {np.mean(cosines[name]):+.2f} | {np.mean(magnitudes[name]):.3g} |")


if __name__ == "__main__":
    main()
