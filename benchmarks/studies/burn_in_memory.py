"""Does burn-in give RD2 the memory its windows are too short for? A cue shown at the first step decides the reward
of the last one (``CueMemoryEnv``), and the replayed windows are shorter than the cue's delay.

With ``sequence_length`` m below the delay, the window holding the rewarded step does not hold the cue: from a zero
state the learner cannot tell the cues apart there, and a memoryless policy's success is at most 1/2 in
expectation. With ``burn_in`` K >= delay + 1 - m the window starts from a state that has seen the cue. The reference
arm replays windows that hold whole episodes (m > delay). Success over 100 evaluation episodes per seed.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/burn_in_memory.py --delay 8 --seeds 3
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rd2 import RD2
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.envs import CueMemoryEnv


def success_rate(model: RD2, env, episodes: int) -> float:
    successes: list[bool] = []

    def record(locals_: dict, _globals: dict) -> None:
        if locals_["done"]:
            successes.append(bool(locals_["info"].get("is_success", False)))

    evaluate_policy(model, env, n_eval_episodes=episodes, callback=record)
    return float(np.mean(successes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delay", type=int, default=8)
    parser.add_argument("--sequence-length", type=int, default=4, help="m of the short-window arms")
    parser.add_argument("--burn-in", type=int, nargs="+", default=[0, 8], help="K of the short-window arms")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--timesteps", type=int, default=6000)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    whole = args.delay + 2 + (args.delay + 2) % 2  # an even window longer than the episode (delay + 1 steps)
    arms = [(f"m={args.sequence_length}, K={k}", args.sequence_length, k) for k in args.burn_in]
    arms.append((f"m={whole} (whole episodes), K=0", whole, 0))
    print(f"| arm (delay {args.delay}) | " + " | ".join(f"seed {s}" for s in range(args.seeds)) + " | all | s/run |")
    print("|---|" + "---|" * (args.seeds + 2))
    for name, m, k in arms:
        rates, seconds = [], []
        for seed in range(args.seeds):
            start = time.perf_counter()
            env = make_vec_env(CueMemoryEnv, n_envs=1, seed=seed, env_kwargs=dict(delay=args.delay))
            model = RD2(
                "LSTMPolicy", env, learning_starts=200, batch_size=32, sequence_length=m, n_step=1, burn_in=k,
                train_freq=4, gradient_steps=2, learning_rate=1e-3,
                policy_kwargs=dict(net_arch=[32], lstm_hidden_size=32), seed=seed,
            )  # fmt: skip
            model.learn(args.timesteps)
            rates.append(success_rate(model, env, args.episodes))
            seconds.append(time.perf_counter() - start)
        wins = round(sum(rates) * args.episodes)
        low, high = wilson_interval(wins, args.episodes * args.seeds)
        cells = " | ".join(f"{r:.2f}" for r in rates)
        print(f"| {name} | {cells} | {np.mean(rates):.2f} [{low:.2f}-{high:.2f}] | {np.mean(seconds):.0f} |", flush=True)


if __name__ == "__main__":
    main()
