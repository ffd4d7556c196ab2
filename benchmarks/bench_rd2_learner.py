"""Learner overhead: one RD2 gradient step against the bare forward/backward/optimiser steps of the same nets.

The bare step runs the same four networks on tensors of the same shapes, prepared once, with the same losses,
optimiser steps and soft target update: what any implementation must pay. RD2's step adds sampling the windows
from the sum tree, gathering them, n-step returns, importance weights and the priority write-back. Blocks of
both are interleaved and the medians compared (goal: ratio <= 1.3). One thread, as on a 2-core CI machine.
With ``--burn-in K`` both also unroll every network over K steps before the windows without gradients (the bare
step over full-length prefixes, without packing) and start the windows from those states.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_rd2_learner.py
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_rd2_learner.py --units 64 --burn-in 0 32
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch as th
from stable_baselines3.common.utils import polyak_update

from sb3_rd2 import RD2


def filled_model(units: int, batch_size: int, sequence_length: int, n_step: int, burn_in: int = 0) -> RD2:
    model = RD2(
        "LSTMPolicy",
        "Pendulum-v1",
        learning_starts=10**9,  # random actions only: this fills the buffer, it does not train
        batch_size=batch_size,
        sequence_length=sequence_length,
        n_step=n_step,
        burn_in=burn_in,
        buffer_size=20_000,
        policy_kwargs=dict(net_arch=[units], lstm_hidden_size=units),
        seed=0,
    )
    model.learn(4000)
    return model


def bare_step(model: RD2, tensors: dict[str, th.Tensor]) -> None:
    obs, actions, returns, discounts, index, weights, mask = (
        tensors[k] for k in ("obs", "actions", "returns", "discounts", "index", "weights", "mask")
    )
    m = actions.shape[1]
    states = [None] * 4  # actor, actor target, critic, critic target
    if "prefix_obs" in tensors:
        with th.no_grad():
            prefix_obs, prefix_actions = tensors["prefix_obs"], tensors["prefix_actions"]
            states = [net(prefix_obs)[1] for net in (model.actor, model.actor_target)]
            states += [net(prefix_obs, prefix_actions)[1] for net in (model.critic, model.critic_target)]
    with th.no_grad():
        next_q, _ = model.critic_target(obs, model.actor_target(obs, states[1])[0], states[3])
        target = returns + discounts * next_q.squeeze(-1).gather(1, index)
    q, _ = model.critic(obs[:, :m], actions, states[2])
    loss = (weights * (target - q.squeeze(-1)) ** 2).sum() / mask.sum()
    model.critic.optimizer.zero_grad()
    loss.backward()
    model.critic.optimizer.step()
    q_pi, _ = model.critic(obs[:, :m], model.actor(obs[:, :m], states[0])[0], states[2])
    actor_loss = -(q_pi.squeeze(-1) * mask).sum() / mask.sum()
    model.actor.optimizer.zero_grad()
    actor_loss.backward()
    model.actor.optimizer.step()
    polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
    polyak_update(model.actor.parameters(), model.actor_target.parameters(), model.tau)


def measure(
    units: int, batch_size: int, sequence_length: int, n_step: int, blocks: int, steps: int, burn_in: int = 0
) -> tuple[float, float]:
    model = filled_model(units, batch_size, sequence_length, n_step, burn_in)
    batch = model.replay_buffer.sample(batch_size)
    tensors = dict(
        obs=th.randn_like(batch.observations),
        actions=th.rand_like(batch.actions) * 2 - 1,
        returns=th.randn_like(batch.returns),
        discounts=th.full_like(batch.discounts, 0.9),
        index=batch.bootstrap_index.clone(),
        weights=th.rand_like(batch.weights),
        mask=th.ones_like(batch.mask),
    )
    if burn_in:
        tensors["prefix_obs"] = th.randn_like(batch.burn_in.observations)
        tensors["prefix_actions"] = th.rand_like(batch.burn_in.actions) * 2 - 1
    model.policy.set_training_mode(True)
    rd2_times, bare_times = [], []
    for _ in range(blocks):
        start = time.perf_counter()
        model.train(steps, batch_size)
        rd2_times.append((time.perf_counter() - start) / steps)
        start = time.perf_counter()
        for _ in range(steps):
            bare_step(model, tensors)
        bare_times.append((time.perf_counter() - start) / steps)
    return float(np.median(rd2_times)), float(np.median(bare_times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--sequence-length", type=int, default=16)
    parser.add_argument("--n-step", type=int, default=5)
    parser.add_argument("--burn-in", type=int, nargs="+", default=[0], help="burn-in lengths K to measure")
    parser.add_argument("--blocks", type=int, default=7)
    parser.add_argument("--steps", type=int, default=10)
    args = parser.parse_args()
    th.set_num_threads(1)
    for units in args.units:
        for burn_in in args.burn_in:
            rd2, bare = measure(units, args.batch_size, args.sequence_length, args.n_step, args.blocks, args.steps, burn_in)
            print(
                f"units {units} B={args.batch_size} m={args.sequence_length} n={args.n_step} K={burn_in}: "
                f"RD2 step {rd2 * 1e3:.2f} ms, bare nets {bare * 1e3:.2f} ms, ratio {rd2 / bare:.3f}"
            )


if __name__ == "__main__":
    main()
