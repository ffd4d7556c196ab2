"""Asynchronous actors against the synchronous loop: env steps/s and learner updates/s, side by side in one run.

Every configuration trains RD2 with the same learner settings (zoo_configs/rd2.yml's for the assembly tasks:
64-unit networks, two critics, batch 32 of 16 (+5) steps, ``train_freq=2`` with 2 envs, so the synchronous loop
makes one update per 4 transitions) for the same wall-clock budget:

- ``sync``: SB3's loop, 2 envs in a DummyVecEnv, stepping in lock-step with the learner;
- ``async-N``: ``actors="async"`` with N actors of one env each; the replay ratio is capped at the synchronous
  loop's 0.25 updates per transition (``replay_ratio_cap`` left at its default).

Rates are measured from the end of ``learning_starts`` to the end of the budget (process start-up excluded).
Each configuration writes its curve as it goes: ``<csv-dir>/<config>.csv`` with wall time, env steps, learner
updates, mean episode return and success rate over the last 100 episodes.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_async.py --env rd2_envs/PegInHole-L3-v0 --seconds 60
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2

ZOO_SETTINGS: dict[str, Any] = dict(
    learning_rate=1e-3,
    actor_learning_rate=1e-4,
    policy_delay=2,
    target_policy_noise=0.2,
    sequence_length=16,
    train_freq=2,
    buffer_size=200_000,
    policy_kwargs=dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], n_critics=2),
)


class Curve(BaseCallback):
    """Writes a CSV row every ``every_s`` seconds, marks the end of the warm-up and stops after ``seconds``."""

    def __init__(self, path: pathlib.Path, seconds: float, every_s: float = 5.0) -> None:
        super().__init__()
        self.path, self.seconds, self.every_s = path, seconds, every_s
        self.warm: tuple[float, int, int] | None = None

    def _on_training_start(self) -> None:
        self.start = self.last = time.perf_counter()
        self.file = self.path.open("w", newline="")
        self.writer = csv.writer(self.file)
        self.writer.writerow(["wall_s", "env_steps", "updates", "ep_rew_mean", "success_rate"])

    def _on_step(self) -> bool:
        now = time.perf_counter()
        model = self.model
        if self.warm is None and model.num_timesteps >= model.learning_starts:
            self.warm = (now, model.num_timesteps, model._n_updates)
        if now - self.last >= self.every_s:
            self.last = now
            returns = [info["r"] for info in model.ep_info_buffer]
            successes = list(model.ep_success_buffer)
            self.writer.writerow([
                f"{now - self.start:.2f}", model.num_timesteps, model._n_updates,
                f"{np.mean(returns):.3f}" if returns else "", f"{np.mean(successes):.3f}" if successes else "",
            ])  # fmt: skip
            self.file.flush()
        if now - self.start < self.seconds:
            return True
        self.end = (now, model.num_timesteps, model._n_updates)
        return False

    def _on_training_end(self) -> None:
        self.file.close()


def run(config: str, env_id: str, seconds: float, seed: int, learning_starts: int, csv_dir: pathlib.Path) -> dict[str, float]:
    settings = dict(ZOO_SETTINGS, learning_starts=learning_starts, seed=seed)
    if config == "sync":
        model = RD2("LSTMPolicy", make_vec_env(env_id, n_envs=2, seed=seed), **settings)
    else:
        n_actors = int(config.split("-")[1])
        model = RD2("LSTMPolicy", env_id, actors="async", n_actors=n_actors, **settings)
    curve = Curve(csv_dir / f"{config}.csv", seconds)
    model.learn(10**9, callback=curve)
    assert curve.warm is not None, f"{config}: learning_starts={learning_starts} not reached in {seconds} s"
    (t0, steps0, updates0), (t1, steps1, updates1) = curve.warm, curve.end
    return {"env_steps_per_s": (steps1 - steps0) / (t1 - t0), "updates_per_s": (updates1 - updates0) / (t1 - t0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L3-v0", help="gymnasium id")
    parser.add_argument("--seconds", type=float, default=60.0, help="wall-clock budget of each configuration")
    parser.add_argument("--actors", default="1,2,4", help="numbers of asynchronous actors, comma-separated")
    parser.add_argument("--learning-starts", type=int, default=2000, help="random steps before learning")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv-dir", type=pathlib.Path, default=pathlib.Path("benchmarks/results/async"))
    args = parser.parse_args()
    args.csv_dir.mkdir(parents=True, exist_ok=True)
    configs = ["sync", *(f"async-{n}" for n in args.actors.split(","))]
    results = {
        config: run(config, args.env, args.seconds, args.seed, args.learning_starts, args.csv_dir) for config in configs
    }
    sync = results["sync"]["env_steps_per_s"]
    print(f"{args.env}, {args.seconds:.0f} s per configuration, rates after learning_starts={args.learning_starts}")
    print(f"{'config':>10} {'env steps/s':>12} {'updates/s':>10} {'steps/s vs sync':>16}")
    for config, result in results.items():
        steps, updates = result["env_steps_per_s"], result["updates_per_s"]
        print(f"{config:>10} {steps:12.0f} {updates:10.1f} {steps / sync:15.1f}x")


if __name__ == "__main__":
    main()
