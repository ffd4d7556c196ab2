"""Learning benchmark: RD2 against memoryless DDPG on PendulumNoVel-v1 (Pendulum with the velocity masked).

Goal of the issue: mean return >= -200 within 60 000 steps. Prints one line per evaluation and a summary, and
writes ``benchmarks/results/pendulum_novel_<algo>.csv`` (algo, seed, timesteps, mean_return, std_return).

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/studies/pendulum_novel.py --algo rd2 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import time

import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.noise import NormalActionNoise

import sb3_rd2.envs  # noqa: F401  (registers PendulumNoVel-v1)
from sb3_rd2 import RD2

ENV_ID = "PendulumNoVel-v1"

#: The CPU regime: Table I's layout with 64 units (a 256-unit LSTM step costs ~10x more on one core) plus one
#: 64-unit layer after the LSTM (its bounded output otherwise makes the critic slow to reach returns of -1000),
#: one gradient step on 32 windows of 16 every 4 env steps. gamma and learning rate as rl-zoo's TD3 Pendulum.
RD2_SETTINGS = dict(
    learning_rate=1e-3,
    gamma=0.98,
    buffer_size=200_000,
    learning_starts=1000,
    batch_size=32,
    sequence_length=16,
    n_step=3,
    train_freq=4,
    gradient_steps=1,
    exploration_sigma=0.3,
    # the critic reads the action at its LSTM input: on this task it learns several times faster than with the
    # action after the LSTM (benchmarks/RESULTS.md, RD2 section)
    policy_kwargs=dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], critic_action_input="lstm"),
)


def make_model(algo: str, seed: int, overrides: dict, critic_action_input: str | None = None):
    env = make_vec_env(ENV_ID, n_envs=1, seed=seed)
    if algo == "rd2":
        settings = {**RD2_SETTINGS, **overrides}
        if critic_action_input is not None:
            settings["policy_kwargs"] = {**settings["policy_kwargs"], "critic_action_input": critic_action_input}
        return RD2("LSTMPolicy", env, seed=seed, **settings)
    # the memoryless floor: rl-zoo's DDPG settings for Pendulum
    noise = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))
    return DDPG(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        gamma=0.98,
        buffer_size=200_000,
        learning_starts=1000,
        action_noise=noise,
        policy_kwargs=dict(net_arch=[400, 300]),
        seed=seed,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=["rd2", "ddpg"], default="rd2")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=60_000)
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--set", type=json.loads, default={}, help='RD2 settings to override, JSON: {"n_step": 5}')
    parser.add_argument("--tag", default="", help="suffix of the CSV name")
    parser.add_argument("--critic-action-input", choices=["head", "lstm"], help="where the critic reads the action")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parents[1] / "results")
    args = parser.parse_args()
    th.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    out_file = args.out / f"pendulum_novel_{args.algo}{args.tag}.csv"
    rows = []
    for seed in args.seeds:
        model = make_model(args.algo, seed, args.set, args.critic_action_input)
        eval_env = make_vec_env(ENV_ID, n_envs=1, seed=1000 + seed)
        start = time.time()
        while model.num_timesteps < args.timesteps:
            model.learn(args.eval_every, reset_num_timesteps=False)
            mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes)
            rows.append(dict(algo=args.algo, seed=seed, timesteps=model.num_timesteps, mean_return=mean, std_return=std))
            elapsed = time.time() - start
            print(f"{args.algo} seed {seed} steps {model.num_timesteps} return {mean:.1f} +- {std:.1f} ({elapsed:.0f} s)")
        with out_file.open("w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    finals = [row["mean_return"] for row in rows if row["timesteps"] >= args.timesteps]
    print(
        f"{args.algo} {ENV_ID}: final mean return over seeds {np.mean(finals):.1f} (per seed {np.round(finals, 1).tolist()})"
    )


if __name__ == "__main__":
    main()
