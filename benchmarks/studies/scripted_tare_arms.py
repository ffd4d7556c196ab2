"""Is the scripted controller's gap on the arms the env's tare? The same episodes with and without it.

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/scripted_tare_arms.py --robots panda kr60 --episodes 60``
(episode seeds 10 000 on; the scripted controller tares itself either way).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.evaluation import CONDITIONS, load_policy, run_episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--robots", nargs="+", default=["panda", "kr60"])
    parser.add_argument("--episodes", type=int, default=60)
    args = parser.parse_args()
    print("| mount | env tare | scripted success [Wilson 95 %] | search-region exits |")
    print("|---|---|---|---|")
    for robot in args.robots:
        for tare in (True, False):
            env = gym.make(args.env, robot=robot, sensor_tare=tare)
            result = run_episodes(load_policy("scripted", env), env, CONDITIONS["nominal"], args.episodes, 10_000)
            env.close()
            k = result["successes"]
            low, high = wilson_interval(k, args.episodes)
            print(
                f"| {robot} | {tare} | {k / args.episodes:.2f} [{low:.2f}, {high:.2f}] | {result['workspace_exits']} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
