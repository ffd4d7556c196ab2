"""RD2's synchronous (lock-step) loop against SB3's TD3 at the same transitions per update, in one run.

Both train on the same env with 2 envs in a DummyVecEnv, ``train_freq=2`` and one gradient step (one update per 4
transitions) for the same wall-clock budget; RD2 with zoo_configs/rd2.yml's settings (64-unit LSTM networks, two
critics, 32 windows of 16 steps) with its critics on two threads (the default) and on one, TD3 with an MLP of
64-64 and batches of 512 transitions (32 x 16). Rates are measured after ``learning_starts``; the gradient step
is also timed apart from the env. Goal: RD2 at >= 0.6x TD3's env steps/s.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_lockstep.py --env rd2_envs/PegInHole-L1-v0 --seconds 60
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
from bench_async import ZOO_SETTINGS, Curve
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2


def measure(name: str, model, seconds: float, csv_dir: pathlib.Path) -> dict[str, float]:
    curve = Curve(csv_dir / f"lockstep-{name}.csv", seconds)
    model.learn(10**9, callback=curve)
    assert curve.warm is not None, f"{name}: learning_starts not reached"
    (t0, steps0, updates0), (t1, steps1, updates1) = curve.warm, curve.end
    return {"env_steps_per_s": (steps1 - steps0) / (t1 - t0), "updates_per_s": (updates1 - updates0) / (t1 - t0)}


def update_times(rd2: RD2, td3: TD3, blocks: int = 7, updates: int = 20) -> dict[str, float]:
    """Median ms per gradient step of RD2 with the critics on two threads and on one, and of TD3 (its ``train``
    call, sampling included), blocks interleaved: the learners' own costs, apart from the env's (which depends on
    what the policy does). RD2's steps run on one batch of its replay."""
    batch = rd2.replay_buffer.sample(rd2.batch_size, beta=rd2.is_beta)
    steps = {
        "rd2": lambda: rd2._update(batch),
        "rd2, one thread": lambda: rd2._update(batch),
        "td3": lambda: td3.train(1, td3.batch_size),
    }
    times: dict[str, list[float]] = {name: [] for name in steps}
    for _ in range(blocks):
        for name, step in steps.items():
            rd2.parallel_critics = name == "rd2"
            start = time.perf_counter()
            for _ in range(updates):
                step()
            times[name].append((time.perf_counter() - start) / updates * 1e3)
    rd2.parallel_critics = True
    return {name: float(np.median(values)) for name, values in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L1-v0", help="gymnasium id")
    parser.add_argument("--seconds", type=float, default=60.0, help="wall-clock budget of each learner")
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv-dir", type=pathlib.Path, default=pathlib.Path("benchmarks/results/async"))
    args = parser.parse_args()
    args.csv_dir.mkdir(parents=True, exist_ok=True)
    common = dict(learning_starts=args.learning_starts, seed=args.seed, train_freq=2, gradient_steps=1)

    def envs():
        return make_vec_env(args.env, n_envs=2, seed=args.seed)

    models = {
        "td3": TD3("MlpPolicy", envs(), batch_size=512, policy_kwargs=dict(net_arch=[64, 64]), buffer_size=200_000, **common),
        "rd2": RD2("LSTMPolicy", envs(), **{**ZOO_SETTINGS, **common}),
        "rd2, one thread": RD2("LSTMPolicy", envs(), parallel_critics=False, **{**ZOO_SETTINGS, **common}),
    }
    results = {
        name: measure(name.replace(", ", "-").replace(" ", "-"), model, args.seconds, args.csv_dir)
        for name, model in models.items()
    }
    print(f"{args.env}, {args.seconds:.0f} s each, rates after learning_starts={args.learning_starts}")
    td3_steps = results["td3"]["env_steps_per_s"]
    for name, result in results.items():
        steps, updates = result["env_steps_per_s"], result["updates_per_s"]
        print(f"{name:>15}: {steps:7.1f} env steps/s {updates:6.1f} updates/s  {steps / td3_steps:.2f}x TD3")
    times = update_times(models["rd2"], models["td3"])
    print(
        f"gradient step: RD2 {times['rd2']:.2f} ms with the critics on two threads, {times['rd2, one thread']:.2f} ms "
        f"on one, TD3 {times['td3']:.2f} ms (medians of 7 interleaved blocks of 20)"
    )
    # a lock-step cycle of 4 transitions is TD3's step plus what both pay alike (env, acting, storing)
    cycle = 4e3 / td3_steps
    shared = cycle - times["td3"]
    print(
        f"TD3's cycle of 4 transitions: {cycle:.1f} ms, {shared:.1f} ms of it besides its step; RD2 with the same "
        f"{shared:.1f} ms reaches at most {cycle / (shared + times['rd2']):.2f}x TD3"
    )


if __name__ == "__main__":
    main()
