"""Learning-curve comparisons of RD2 and its baselines (the paper's figures 5 and 6), through ``rd2 compare``.

Each preset is one ``rd2 compare`` call with the shipped zoo configs; runs go to ``runs/compare/<preset>/`` (and
resume from there), the curves, plot and table are copied to ``benchmarks/compare/<preset>/``. Prints the
markdown table of final evaluations.

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/studies/compare_learners.py pendulum
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/studies/compare_learners.py lapjoint --timesteps 30000

The same as one command: ``rd2 compare --env PendulumNoVel-v1 --algos rd2 apex_ddpg ppo_lstm ddpg --seeds 3
--timesteps 50000 --eval-freq 5000``.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import torch

from sb3_rd2.compare import compare

#: name -> (env id, learners, default budget per run)
PRESETS = {
    "pendulum": ("PendulumNoVel-v1", ["rd2", "apex_ddpg", "ppo_lstm", "ddpg"], 50_000),
    "lapjoint": ("rd2_envs/LapJoint-L1-v0", ["rd2", "apex_ddpg", "ppo_lstm", "scripted"], 100_000),
    "peginhole": ("rd2_envs/PegInHole-L1-v0", ["rd2", "apex_ddpg", "ppo_lstm", "scripted"], 100_000),
}
FIGURES = Path(__file__).resolve().parents[1] / "compare"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("preset", choices=sorted(PRESETS))
    parser.add_argument("--timesteps", type=int, default=None, help="budget per run (default: the preset's)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2, help="parallel runs (2 cores here)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    env_id, algos, budget = PRESETS[args.preset]
    timesteps = args.timesteps or budget
    start = time.perf_counter()
    result = compare(
        env_id, algos, seeds=args.seeds, timesteps=timesteps, out_dir=Path("runs") / "compare" / args.preset,
        jobs=args.jobs, eval_freq=max(1, timesteps // 10), n_eval_episodes=args.eval_episodes,
    )  # fmt: skip
    figures = FIGURES / args.preset
    figures.mkdir(parents=True, exist_ok=True)
    for key in ("csv", "plot", "table"):
        if result[key].exists():
            shutil.copy2(result[key], figures / result[key].name)
    print(result["markdown"])
    print(f"{args.preset}: {len(algos)} learners x {args.seeds} seeds x {timesteps} timesteps in "
          f"{time.perf_counter() - start:.0f} s (jobs={args.jobs}); figures in {figures}")  # fmt: skip
    for run_dir, message in result["failures"]:
        print(f"FAILED {run_dir}: {message}")


if __name__ == "__main__":
    main()
