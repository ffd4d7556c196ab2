"""Does RD2's critic learn how the action changes the return? A probe on a fixed random-action replay.

Collects ``--steps`` transitions of uniformly random actions on ``--env`` (RD2's warm-up, no learning), then fits
the critic (and the actor) for ``--updates`` gradient steps and prints, every ``--every`` updates, the mean Q, the
mean action gradient dQ/da over a sampled batch, and the actor's mean action. On LapJoint-L1 only moving down
(-z) shortens the distance to first order, so a critic that learned the task shows a clearly negative dQ/da_z.

    OMP_NUM_THREADS=1 python benchmarks/studies/critic_probe.py --critic-action-input lstm
    OMP_NUM_THREADS=1 python benchmarks/studies/critic_probe.py --critic-action-input head
"""

from __future__ import annotations

import argparse

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2


def action_gradient(model: RD2, batch_size: int = 64) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean Q, mean dQ/da (per action dimension) at the actions taken, and the actor's mean action."""
    batch = model.replay_buffer.sample(batch_size, beta=model.is_beta)
    m = batch.mask.shape[1]
    observations = batch.observations[:, :m]
    actions = batch.actions.clone().requires_grad_(True)
    previous = batch.previous_actions[:, :m]
    q, _ = model.critic(observations, actions, previous_actions=previous)
    q.sum().backward()
    mask = batch.mask[..., None]
    gradient = (actions.grad * mask).sum((0, 1)) / batch.mask.sum()
    with th.no_grad():
        pi, _ = model.actor(observations, previous_actions=previous)
    return q.mean().item(), gradient.numpy(), pi.mean((0, 1)).numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/LapJoint-L1-v0")
    parser.add_argument("--critic-action-input", default="lstm", choices=["lstm", "head"])
    parser.add_argument("--steps", type=int, default=3000, help="random-action transitions collected")
    parser.add_argument("--updates", type=int, default=1200)
    parser.add_argument("--every", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    th.set_num_threads(1)

    policy_kwargs = dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], critic_action_input=args.critic_action_input)
    env = make_vec_env(args.env, n_envs=2, seed=args.seed)
    model = RD2(
        "LSTMPolicy", env, learning_starts=args.steps, sequence_length=32, learning_rate=1e-3, policy_kwargs=policy_kwargs
    )
    model.set_random_seed(args.seed)
    model.learn(args.steps)  # warm-up only: random actions, no gradient step
    np.set_printoptions(precision=3, suppress=True)
    print(f"{args.env}, critic_action_input={args.critic_action_input}, {args.steps} random-action steps")
    for done in range(0, args.updates + 1, args.every):
        if done:
            model.train(gradient_steps=args.every, batch_size=32)
        q, gradient, pi = action_gradient(model)
        print(f"updates {done:5d}  Q {q:8.2f}  dQ/da {gradient}  actor {pi}", flush=True)


if __name__ == "__main__":
    main()
