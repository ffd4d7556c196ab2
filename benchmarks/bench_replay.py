"""Replay cost: RD2's sequence replay against SB3's ReplayBuffer, time per batch and bytes per transition.

Both buffers hold 10^6 transitions with the assembly tasks' shapes (6-D observation and action). RD2's
``sample(64 windows of 16, n-step look-ahead 5)`` + ``update_priorities`` is timed against SB3's
``ReplayBuffer.sample(1024)`` (the same number of transitions as 64 windows of 16), interleaved, medians
(goal: ratio <= 2). Memory: every array each buffer holds (for RD2 also the window table, both priority
stores and the terminal observations), per stored transition, against the raw arrays (observation, action,
reward as float32, done and time-out as one byte each; goal <= 1.1x).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_replay.py
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from sb3_rd2.rd2.buffers import RecurrentPrioritizedReplayBuffer

OBS_DIM = ACTION_DIM = 6
OBS_SPACE = spaces.Box(-np.inf, np.inf, (OBS_DIM,), dtype=np.float32)
ACTION_SPACE = spaces.Box(-1, 1, (ACTION_DIM,), dtype=np.float32)


def fill_rd2(buffer: RecurrentPrioritizedReplayBuffer, episode_length: int, seed: int = 0) -> float:
    """Add 10^6 transitions step by step (episodes of ``episode_length``); return the seconds per add call."""
    rng = np.random.default_rng(seed)
    n_envs = buffer.n_envs
    obs = rng.normal(size=(buffer.buffer_size + 1, n_envs, OBS_DIM)).astype(np.float32)
    actions = rng.uniform(-1, 1, (buffer.buffer_size, n_envs, ACTION_DIM)).astype(np.float32)
    t = rng.integers(0, episode_length, n_envs)  # actors out of phase, as in practice
    start = time.perf_counter()
    for row in range(buffer.buffer_size):
        t += 1
        done = t >= episode_length
        infos = [{"TimeLimit.truncated": bool(d)} for d in done]
        buffer.add(obs[row], obs[row + 1], actions[row], -rng.random(n_envs), done, infos)
        t[done] = 0
    return (time.perf_counter() - start) / buffer.buffer_size


def fill_sb3(buffer: ReplayBuffer, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    buffer.observations[:] = rng.normal(size=buffer.observations.shape)
    buffer.next_observations[:] = rng.normal(size=buffer.next_observations.shape)
    buffer.actions[:] = rng.uniform(-1, 1, buffer.actions.shape)
    buffer.full = True


def array_bytes(value: object, depth: int = 3) -> int:
    """Bytes of the numpy arrays in ``value``: itself, its items, its attributes' objects, ``depth`` levels down."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if depth == 0 or isinstance(value, th.device):
        return 0
    if isinstance(value, (list, tuple)):
        return sum(array_bytes(item, depth - 1) for item in value)
    if hasattr(value, "__dict__"):
        return sum(array_bytes(item, depth - 1) for item in vars(value).values())
    return 0


def rd2_bytes(buffer: RecurrentPrioritizedReplayBuffer) -> int:
    """Every numpy array the buffer holds, directly or in its objects (window table and its tree, priorities,
    segmenters), and the terminal observations with ~100 B of dict entry and array header each."""
    total = 0
    for value in vars(buffer).values():
        if value is buffer.terminal_observations:
            total += sum(o.nbytes + 100 for o in value.values())
        else:
            total += array_bytes(value)
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1_000_000)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--episode-length", type=int, default=200)
    parser.add_argument("--blocks", type=int, default=7)
    parser.add_argument("--calls", type=int, default=50)
    args = parser.parse_args()

    rd2 = RecurrentPrioritizedReplayBuffer(
        args.size, OBS_SPACE, ACTION_SPACE, device="cpu", n_envs=args.n_envs, sequence_length=16, n_step=5
    )
    add_time = fill_rd2(rd2, args.episode_length)
    sb3 = ReplayBuffer(args.size, OBS_SPACE, ACTION_SPACE, device="cpu", n_envs=args.n_envs)
    fill_sb3(sb3)
    np.random.seed(0)  # noqa: NPY002 (both buffers sample from numpy's global state)
    td_errors = np.abs(np.random.normal(size=(64, 16)))  # noqa: NPY002

    rd2_times, sb3_times = [], []
    for _ in range(args.blocks):
        start = time.perf_counter()
        for _ in range(args.calls):
            batch = rd2.sample(64)
            rd2.update_priorities(batch, td_errors)
        rd2_times.append((time.perf_counter() - start) / args.calls)
        start = time.perf_counter()
        for _ in range(args.calls):
            sb3.sample(1024)
        sb3_times.append((time.perf_counter() - start) / args.calls)
    rd2_time, sb3_time = float(np.median(rd2_times)), float(np.median(sb3_times))

    stored = rd2.stored_transitions()
    raw = OBS_DIM * 4 + ACTION_DIM * 4 + 4 + 1 + 1
    sb3_bytes = sum(
        a.nbytes for a in (sb3.observations, sb3.next_observations, sb3.actions, sb3.rewards, sb3.dones, sb3.timeouts)
    )
    print(
        f"transitions stored {stored}, windows {rd2.n_windows} in {len(rd2.windows)} slots, "
        f"add() {add_time * 1e6:.1f} us per step of {args.n_envs} envs"
    )
    print(
        f"sample 64x16 + write-back {rd2_time * 1e3:.2f} ms vs SB3 ReplayBuffer.sample(1024) {sb3_time * 1e3:.2f} ms: "
        f"ratio {rd2_time / sb3_time:.2f}"
    )
    print(
        f"bytes per transition: RD2 buffer {rd2_bytes(rd2) / stored:.1f}, raw arrays {raw}, "
        f"SB3 ReplayBuffer {sb3_bytes / stored:.1f}; RD2/raw {rd2_bytes(rd2) / stored / raw:.2f}, "
        f"RD2/SB3 {rd2_bytes(rd2) / sb3_bytes:.2f}"
    )


if __name__ == "__main__":
    main()
