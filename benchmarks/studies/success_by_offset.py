"""Where a policy stops assembling: its success rate per band of the lateral start offset (robotless).

Each band's starts are drawn with :meth:`rd2_envs.assembly_env.AssemblyEnv.set_start_range` (the level's tilt and
yaw kept), the same episode seeds in every band. A policy that only presses succeeds within the fit's capture
(about 3 mm for the peg: the chamfer and the hull margin) and fails beyond it; a force-guided one keeps
succeeding as the offset grows.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/success_by_offset.py MODEL.zip --env rd2_envs/PegInHole-L2-v0

prints one row per band: successes / episodes [Wilson 95 %]; ``scripted`` and ``open-loop`` are valid MODELs.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import run_episode
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.evaluation import PolicyController, load_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved model zip, 'scripted' or 'open-loop'")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--bands", type=float, nargs="+", default=[0.0, 2.0, 4.0, 6.0, 8.0], help="band edges (mm)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per band")
    args = parser.parse_args()
    env = gym.make(args.env)
    controller = PolicyController(load_policy(args.model, env))
    print(f"{args.model} on {args.env}, {args.episodes} episodes per band (seeds 0-{args.episodes - 1})")
    print("| lateral start offset (mm) | success [Wilson 95 %] |")
    print("|---|---|")
    for low, high in zip(args.bands[:-1], args.bands[1:], strict=True):
        env.unwrapped.set_start_range((low * 1e-3, high * 1e-3))
        successes = sum(bool(run_episode(env, controller, seed=seed)["is_success"]) for seed in range(args.episodes))
        lo, hi = wilson_interval(successes, args.episodes)
        print(f"| {low:g}-{high:g} | {successes}/{args.episodes} [{lo:.2f}, {hi:.2f}] |")
    env.close()


if __name__ == "__main__":
    main()
