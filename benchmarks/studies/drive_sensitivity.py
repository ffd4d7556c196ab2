"""How much a policy trained on the robotless drive depends on that drive: the same episodes on altered drives.

Each row rebuilds the robotless mount with other constructor arguments (``mount_kwargs`` of the env:
:class:`rd2_envs.mounts.robotless.RobotlessMount`'s ``max_frequency``, ``damping_ratio``, ``max_lead``, ...) and
rolls out the policy and the scripted controller over the same episode seeds. A drive change that costs the policy
its episodes, and not the scripted controller, is a dynamics the policy has overfitted; the arm mounts differ from
the training drive in such ways (their admittance loops are slower and damp harder, ``Admittance``).

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/drive_sensitivity.py --episodes 30``
(the shipped lap-joint policy on LapJoint-L2 starts, episode seeds 0-29).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2.evaluation import CONDITIONS, SCRIPTED, TASK_IDS, load_policy, run_episodes

#: the nominal drive, then one change at a time: a lower frequency cap (softer and slower), more damping (slower at
#: the same stiffness), a shorter and a longer lead bound (less, more sideways push before the target is held back)
SETTINGS = (
    {},
    {"max_frequency": 60.0},
    {"max_frequency": 30.0},
    {"max_frequency": 15.0},
    {"damping_ratio": 3.0},
    {"max_lead": [0.5e-3, 0.5e-3, 2.5e-3]},
    {"max_lead": [2e-3, 2e-3, 2.5e-3]},
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sb3_rd2/policies/rd2_lap_joint_L5.zip")
    parser.add_argument("--task", default="lap-joint", choices=sorted(TASK_IDS))
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--settings", type=json.loads, default=list(SETTINGS), help="JSON list of mount_kwargs")
    args = parser.parse_args()
    condition = CONDITIONS["nominal"]
    seeds = f"{args.seed}-{args.seed + args.episodes - 1}"
    print(f"{args.model} and {SCRIPTED} on {TASK_IDS[args.task]} level {args.level}, seeds {seeds}")
    print("| drive (mount_kwargs) | policy: seated | mean length | scripted: seated | mean length |")
    print("|---|---|---|---|---|")
    for mount_kwargs in args.settings:
        env = gym.make(TASK_IDS[args.task], robot="robotless", level=args.level, mount_kwargs=mount_kwargs)
        policy = run_episodes(load_policy(args.model, env), env, condition, args.episodes, args.seed)
        scripted = run_episodes(load_policy(SCRIPTED, env), env, condition, args.episodes, args.seed)
        print(
            f"| {json.dumps(mount_kwargs) if mount_kwargs else 'nominal'} | {policy['successes']} / {args.episodes} | "
            f"{policy['mean_length']:.0f} | {scripted['successes']} / {args.episodes} | {scripted['mean_length']:.0f} |",
            flush=True,
        )
        env.close()


if __name__ == "__main__":
    main()
