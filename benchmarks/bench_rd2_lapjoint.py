"""A first look at RD2 on rd2_envs/LapJoint-L1-v0: learning curve (mean return, success rate) to CSV and PNG.

Short CPU runs in the CPU regime of ``benchmarks/studies/pendulum_novel.py`` with two SubprocVecEnv actors; the longer,
multi-seed comparisons are ``benchmarks/studies/compare_learners.py``. Writes ``benchmarks/results/lapjoint_l1_rd2.csv``
and ``.png``.

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_rd2_lapjoint.py --timesteps 30000
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_rd2_lapjoint.py --critic-action-input history \
        --set '{"actor_learning_rate": 1e-4}'
    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_rd2_lapjoint.py --env rd2_envs/PegInHole-L1-v0 \
        --n-critics 2 --set '{"actor_learning_rate": 1e-4, "policy_delay": 2, "target_policy_noise": 0.2}'

Each evaluation line also prints the deterministic policy's first action, the quickest sign of a drifting actor
(a straight insertion is ``(0, 0, -1, 0, 0, 0)``).
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import time

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import rd2_envs  # noqa: F401  (registers the assembly envs)
from sb3_rd2 import RD2
from sb3_rd2.common.checkpoint import atomic_save
from sb3_rd2.demonstrations import add_demonstrations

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


def evaluate(model: RD2, env, episodes: int) -> tuple[float, float, np.ndarray]:
    """Mean return, success rate and first action of the deterministic policy over ``episodes`` episodes."""
    returns, successes, first_action = [], [], None
    obs = env.reset()
    state, starts = None, np.ones(env.num_envs, dtype=bool)
    episode_return = np.zeros(env.num_envs)
    while len(returns) < episodes:
        action, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        first_action = action[0] if first_action is None else first_action
        obs, rewards, dones, infos = env.step(action)
        episode_return += rewards
        for i in np.nonzero(dones)[0]:
            returns.append(episode_return[i])
            successes.append(bool(infos[i].get("is_success", False)))
            episode_return[i] = 0.0
        starts = dones
    return float(np.mean(returns)), float(np.mean(successes)), np.asarray(first_action)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default=ENV_ID)
    parser.add_argument("--n-envs", type=int, default=2, help="actors (SubprocVecEnv); train_freq is per actor")
    parser.add_argument("--critic-action-input", choices=["lstm", "head", "history"], default="lstm")
    parser.add_argument("--n-critics", type=int, default=1, help="2 with policy_delay / target_policy_noise: TD3")
    parser.add_argument("--set", type=json.loads, default={}, help="RD2 keyword overrides as JSON")
    parser.add_argument(
        "--demonstrations", type=int, default=0, help="scripted-controller episodes stored in the replay before learning"
    )
    parser.add_argument("--demonstration-noise", type=float, default=0.0, help="Gaussian noise on demonstrated actions")
    parser.add_argument(
        "--train-env-kwargs",
        type=json.loads,
        default={},
        help="training actors' env keyword arguments as JSON, e.g. '{\"friction_noise\": 0.2}' (evaluation stays nominal)",
    )
    parser.add_argument("--save-best", type=pathlib.Path, default=None, help="save the best-evaluated model here (.zip)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results")
    args = parser.parse_args()
    th.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(
        args.env, n_envs=args.n_envs, seed=args.seed, vec_env_cls=SubprocVecEnv, env_kwargs=args.train_env_kwargs
    )
    eval_env = make_vec_env(args.env, n_envs=1, seed=10_000 + args.seed)
    settings = {**SETTINGS, **args.set}
    settings["policy_kwargs"] = {
        **SETTINGS["policy_kwargs"],
        "critic_action_input": args.critic_action_input,
        "n_critics": args.n_critics,
    }
    model = RD2("LSTMPolicy", env, seed=args.seed, **settings)
    if args.demonstrations:
        demos = add_demonstrations(
            model, env.env_method("scripted_controller"), args.demonstrations, args.demonstration_noise, seed=args.seed
        )
        print(f"demonstrations: {len(demos.returns)} episodes, {demos.steps} steps, success {demos.success_rate:.2f}")
    name = args.env.split("/")[-1].lower().replace("-v0", "").replace("-", "_") + ("_td3" if args.n_critics > 1 else "")
    name += f"_demo{args.demonstrations}" if args.demonstrations else ""
    name += "".join(f"_{key}{value}" for key, value in sorted(args.train_env_kwargs.items()))
    rows, start, best = [], time.time(), -np.inf
    while model.num_timesteps < args.timesteps:
        model.learn(args.eval_every, reset_num_timesteps=False)
        mean_return, success, first_action = evaluate(model, eval_env, args.eval_episodes)
        rows.append(dict(timesteps=model.num_timesteps, mean_return=mean_return, success_rate=success))
        if args.save_best is not None and mean_return > best:
            best = mean_return
            atomic_save(model, args.save_best)
        print(
            f"steps {model.num_timesteps} return {mean_return:.1f} success {success:.2f} "
            f"first action {np.round(first_action, 2)} ({time.time() - start:.0f} s)"
        )
        with (args.out / f"{name}_rd2.csv").open("w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    env.close()
    plot(rows, args.out / f"{name}_rd2.png", args.env)


def plot(rows: list[dict], path: pathlib.Path, env_id: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [row["timesteps"] for row in rows]
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.2))
    left.plot(steps, [row["mean_return"] for row in rows], marker="o")
    left.set(xlabel="env steps", ylabel="mean return", title=f"RD2 on {env_id.split('/')[-1]}")
    right.plot(steps, [row["success_rate"] for row in rows], marker="o")
    right.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    figure.tight_layout()
    figure.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
