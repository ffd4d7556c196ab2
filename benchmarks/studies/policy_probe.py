"""What a saved policy does in one episode: its deterministic action, the reading and the piece's offset from
the seat, every ``--every`` steps (the probe behind RESULTS.md's "RD2 without demonstrations on PegInHole-L2").

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/policy_probe.py MODEL.zip --env rd2_envs/PegInHole-L2-v0
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import run_episode
from sb3_rd2.evaluation import PolicyController, load_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved model zip, 'scripted' or 'open-loop'")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--seed", type=int, default=123)
    parser.add_argument("--every", type=int, default=40)
    args = parser.parse_args()
    env = gym.make(args.env)
    controller = PolicyController(load_policy(args.model, env))
    np.set_printoptions(precision=2, suppress=True)

    lines: list[str] = []

    def show(step: int, action: np.ndarray, obs: np.ndarray, info: dict) -> None:
        p, _ = env.unwrapped.piece_pose_task()
        offset_mm = (p - env.unwrapped.task.goal_position) * 1e3
        lines.append(f"step {step:3d} action {action} reading {obs} d {info['distance']:.2f} offset_mm {offset_mm}")
        if step % args.every == 0:
            print(lines[-1])

    info = run_episode(env, controller, seed=args.seed, on_step=show)
    if (info["steps"] - 1) % args.every:
        print(lines[-1])  # the last step
    stop = info.get("sim_error") or info.get("protective_stop") or info.get("workspace_exit")
    end = stop or ("seated" if info["is_success"] else "time")
    print(f"ended after {info['steps']} steps: {end}")
    env.close()


if __name__ == "__main__":
    main()
