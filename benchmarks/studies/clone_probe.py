"""Offline behaviour cloning of scripted demonstrations into RD2's LSTM actor: can the actor represent the search?

No critic and no RL term: the actor is fitted with RD2's own cloning loss (``_behaviour_cloning_loss``) on the
demonstration buffer's zero-state windows, then its deterministic policy and the scripted controller are
evaluated on the same episodes (the same evaluation seeds and rollout loop). If cloning alone reaches the
demonstrator, a gap in RL training comes from the RL term or from too few actor updates, not from what the actor
can represent.

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/studies/clone_probe.py --env rd2_envs/LapJoint-L2-v0 \\
        --lr 1e-3 --eval-at 2500 7500 20000 --eval-episodes 50

Each evaluation line prints the cloning loss on the training windows and on the demonstrated episodes unrolled
from their start with the carried LSTM state (what acting does), and the success rate.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import rd2_envs  # noqa: F401  (registers the assembly envs)
from sb3_rd2 import RD2
from sb3_rd2.demonstrations import add_demonstrations
from sb3_rd2.evaluation import SCRIPTED, load_policy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the settings of the benchmark this study probes
from bench_rd2_lapjoint import SETTINGS, evaluate


def demonstrated_episodes(model: RD2) -> list[tuple[np.ndarray, np.ndarray]]:
    """The demonstrated episodes as (observations, actions) per env, from the recorded steps."""
    episodes, columns = [], {i: ([], []) for i in range(model.n_envs)}
    for obs, _, action, _, done, _ in model.demonstration_steps:
        for i, (observations, actions) in columns.items():
            observations.append(obs[i])
            actions.append(action[i])
            if done[i]:
                episodes.append((np.array(observations), np.array(actions)))
                columns[i] = ([], [])
    return episodes


def carried_state_loss(model: RD2, episodes: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Mean squared action error over whole demonstrated episodes, the actor unrolled from each episode's start."""
    with th.no_grad():
        errors = [
            ((model.actor(th.as_tensor(obs[None], dtype=th.float32))[0][0].numpy() - actions) ** 2).sum(-1)
            for obs, actions in episodes
        ]
    return float(np.concatenate(errors).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/LapJoint-L2-v0")
    parser.add_argument("--demonstrations", type=int, default=20)
    parser.add_argument("--sequence-length", type=int, default=16)
    parser.add_argument("--batch-size", type=int, default=16, help="demonstration windows per update")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--eval-at", type=int, nargs="+", default=[2500, 7500, 20000], help="updates")
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    th.set_num_threads(1)
    env = make_vec_env(args.env, n_envs=2, seed=args.seed)
    eval_env, eval_seed = make_vec_env(args.env, n_envs=1, seed=10_000 + args.seed), 10_000 + args.seed
    settings = {**SETTINGS, "sequence_length": args.sequence_length, "demonstration_batch_size": args.batch_size}
    model = RD2("LSTMPolicy", env, seed=args.seed, demonstration_bc_weight=1.0, **settings)
    demos = add_demonstrations(model, env.env_method("scripted_controller"), args.demonstrations, seed=args.seed)
    print(f"demonstrations: {len(demos.returns)} episodes, {demos.steps} steps, success {demos.success_rate:.2f}")
    eval_env.seed(eval_seed)
    _, scripted_success, _ = evaluate(load_policy(SCRIPTED, eval_env), eval_env, args.eval_episodes)
    print(f"scripted controller on the evaluation episodes: {scripted_success:.2f}")
    episodes = demonstrated_episodes(model)
    optimizer = th.optim.Adam(model.actor.parameters(), lr=args.lr)
    start, window_losses = time.time(), []
    for update in range(1, max(args.eval_at) + 1):
        model._bc_stats = []
        loss = model._behaviour_cloning_loss()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        window_losses.append(loss.item())
        if update in args.eval_at:
            eval_env.seed(eval_seed)  # the scripted controller's episodes
            _, success, _ = evaluate(model, eval_env, args.eval_episodes)
            print(
                f"updates {update} window loss {np.mean(window_losses[-200:]):.4f} carried-state loss "
                f"{carried_state_loss(model, episodes):.4f} success {success:.2f} ({time.time() - start:.0f} s)"
            )
    env.close()


if __name__ == "__main__":
    main()
