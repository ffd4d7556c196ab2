"""Actors: env steps per second of RD2's collection with SubprocVecEnv, n_envs=2 against n_envs=1.

RD2 collects with its LSTM actor in the main process and the envs in worker processes; no training runs
(``learning_starts`` beyond the budget), so the figure is the collection throughput. Goal on 2 cores: >= 1.6x.
With ``--synthetic-ms`` the env is Pendulum plus that much CPU work per step (a stand-in for a physics step);
otherwise the given env id.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_actors.py --env-id rd2_envs/LapJoint-L1-v0
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_actors.py --synthetic-ms 2
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_rd2 import RD2


class BusyStep(gym.Wrapper):
    """Adds ``milliseconds`` of CPU work to every step."""

    def __init__(self, env: gym.Env, milliseconds: float) -> None:
        super().__init__(env)
        self.seconds = milliseconds / 1000.0

    def step(self, action):
        end = time.perf_counter() + self.seconds
        while time.perf_counter() < end:
            pass
        return self.env.step(action)


def make_env(env_id: str, synthetic_ms: float):
    def factory() -> gym.Env:
        if synthetic_ms > 0:
            return BusyStep(gym.make("Pendulum-v1"), synthetic_ms)
        import rd2_envs  # noqa: F401  (registers the assembly envs in the worker)

        return gym.make(env_id)

    return factory


def steps_per_second(env_id: str, synthetic_ms: float, n_envs: int, steps_per_env: int) -> float:
    env = make_vec_env(make_env(env_id, synthetic_ms), n_envs=n_envs, seed=0, vec_env_cls=SubprocVecEnv)
    model = RD2("LSTMPolicy", env, learning_starts=10**9, seed=0, policy_kwargs=dict(net_arch=[64], lstm_hidden_size=64))
    model.learn(20 * n_envs)  # warm up workers and caches
    start = time.perf_counter()
    model.learn(steps_per_env * n_envs, reset_num_timesteps=False)
    elapsed = time.perf_counter() - start
    env.close()
    return steps_per_env * n_envs / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-id", default="rd2_envs/LapJoint-L1-v0")
    parser.add_argument("--synthetic-ms", type=float, default=0.0)
    parser.add_argument("--steps-per-env", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    th.set_num_threads(1)
    one, two = [], []
    for _ in range(args.repeats):  # interleaved: the machine is shared
        one.append(steps_per_second(args.env_id, args.synthetic_ms, 1, args.steps_per_env))
        two.append(steps_per_second(args.env_id, args.synthetic_ms, 2, args.steps_per_env))
    name = f"Pendulum-v1 + {args.synthetic_ms} ms CPU per step" if args.synthetic_ms > 0 else args.env_id
    print(
        f"{name}: SubprocVecEnv n_envs=1 {np.median(one):.0f} steps/s, n_envs=2 {np.median(two):.0f} steps/s, "
        f"ratio {np.median(two) / np.median(one):.2f}"
    )


if __name__ == "__main__":
    main()
