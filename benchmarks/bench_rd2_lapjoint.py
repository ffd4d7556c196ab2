"""A first look at RD2 on rd2_envs/LapJoint-L1-v0: learning curve (mean return, success rate) to CSV and PNG.

Short CPU runs in the CPU regime of ``benchmarks/pendulum_novel.py`` with two SubprocVecEnv actors; the longer,
multi-seed comparisons are ``benchmarks/compare_learners.py``. Writes ``benchmarks/results/lapjoint_l1_rd2.csv``
and ``.png``.

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_rd2_lapjoint.py --timesteps 30000
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import time

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import rd2_envs  # noqa: F401  (registers the assembly envs)
from sb3_rd2 import RD2

ENV_ID = "rd2_envs/LapJoint-L1-v0"
SETTINGS = dict(
    learning_rate=1e-3,
    buffer_size=200_000,
    learning_starts=2000,
    batch_size=32,
    sequence_length=16,
    n_step=5,
    train_freq=2,  # steps per env: one gradient step per 4 transitions with 2 actors
    gradient_steps=1,
    exploration_sigma=0.3,
    policy_kwargs=dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64]),
)


def evaluate(model: RD2, env, episodes: int) -> tuple[float, float]:
    """Mean return and success rate of the deterministic policy over ``episodes`` episodes."""
    returns, successes = [], []
    obs = env.reset()
    state, starts = None, np.ones(env.num_envs, dtype=bool)
    episode_return = np.zeros(env.num_envs)
    while len(returns) < episodes:
        action, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        obs, rewards, dones, infos = env.step(action)
        episode_return += rewards
        for i in np.nonzero(dones)[0]:
            returns.append(episode_return[i])
            successes.append(bool(infos[i].get("is_success", False)))
            episode_return[i] = 0.0
        starts = dones
    return float(np.mean(returns)), float(np.mean(successes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results")
    args = parser.parse_args()
    th.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(ENV_ID, n_envs=2, seed=args.seed, vec_env_cls=SubprocVecEnv)
    eval_env = make_vec_env(ENV_ID, n_envs=1, seed=10_000 + args.seed)
    model = RD2("LSTMPolicy", env, seed=args.seed, **SETTINGS)
    rows, start = [], time.time()
    while model.num_timesteps < args.timesteps:
        model.learn(args.eval_every, reset_num_timesteps=False)
        mean_return, success = evaluate(model, eval_env, args.eval_episodes)
        rows.append(dict(timesteps=model.num_timesteps, mean_return=mean_return, success_rate=success))
        print(f"steps {model.num_timesteps} return {mean_return:.1f} success {success:.2f} ({time.time() - start:.0f} s)")
        with (args.out / "lapjoint_l1_rd2.csv").open("w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    env.close()
    plot(rows, args.out / "lapjoint_l1_rd2.png")


def plot(rows: list[dict], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [row["timesteps"] for row in rows]
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.2))
    left.plot(steps, [row["mean_return"] for row in rows], marker="o")
    left.set(xlabel="env steps", ylabel="mean return", title=f"RD2 on {ENV_ID.split('/')[1]}")
    right.plot(steps, [row["success_rate"] for row in rows], marker="o")
    right.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    figure.tight_layout()
    figure.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
