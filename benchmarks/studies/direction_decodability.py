"""Is the way to the hole in the reading at all? A supervised probe on the windows a critic is trained on.

The force reflex without the search (:class:`rd2_envs.scripted.ScriptedController` with ``search=False``) holds
the peg at 15 N where it landed, from ``--starts`` level starts. Every window of ``--window`` observations from
step ``--from-step`` on is labelled with the unit vector from the peg to the hole's axis (what a critic would
have to infer to want the right slide). A small network (an MLP on the flattened window, or an LSTM over it)
is fitted on the windows of 80 % of the starts and tested on the rest; the figure is the mean cosine between its
prediction and the truth on the test starts (1: the reading gives the way; 0: it does not). Run once with the
env's sensor offset and once without it (``--tared``).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/direction_decodability.py --env rd2_envs/PegInHole-L2-v0
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/direction_decodability.py --tared
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch as th
from critic_direction import trace_to_hole  # this folder: the script's own (run it as a script)

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import FORCE_REFLEX


def collect(env_id: str, starts: int, steps: int, window: int, from_step: int, tared: bool) -> tuple:
    env = gym.make(env_id, max_episode_steps=steps, **({"sensor_bias": (0.0, 0.0)} if tared else {}))
    controller = env.unwrapped.scripted_controller(**FORCE_REFLEX)
    windows, labels, groups = [], [], []
    for seed in range(starts):
        observations, _actions, towards = trace_to_hole(env, controller, seed)
        for t in range(max(from_step, window - 1), len(towards)):
            direction = towards[t]
            windows.append(np.array(observations[t - window + 1 : t + 1]))
            labels.append(direction / max(np.linalg.norm(direction), 1e-9))
            groups.append(seed)
    env.close()
    return np.array(windows, np.float32), np.array(labels, np.float32), np.array(groups)


def fit(kind: str, x: np.ndarray, y: np.ndarray, train: np.ndarray, epochs: int, seed: int) -> th.nn.Module:
    th.manual_seed(seed)
    steps, features = x.shape[1:]
    if kind == "mlp":
        net: th.nn.Module = th.nn.Sequential(
            th.nn.Flatten(), th.nn.Linear(steps * features, 128), th.nn.ReLU(), th.nn.Linear(128, 2)
        )
    else:
        net = LSTMHead(features)
    optimiser = th.optim.Adam(net.parameters(), lr=1e-3)
    xs, ys = th.as_tensor(x[train]), th.as_tensor(y[train])
    # the torques that carry the centre of pressure are a few hundredths of the observation's range
    scale = xs.reshape(-1, features).std(0).clamp_min(1e-6)
    net.scale = scale  # type: ignore[assignment]
    for _ in range(epochs):
        order = th.randperm(len(xs))
        for i in range(0, len(xs), 256):
            batch = order[i : i + 256]
            loss = -th.nn.functional.cosine_similarity(net(xs[batch] / scale), ys[batch]).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return net


class LSTMHead(th.nn.Module):
    def __init__(self, features: int) -> None:
        super().__init__()
        self.lstm = th.nn.LSTM(features, 64, batch_first=True)
        self.out = th.nn.Linear(64, 2)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.out(self.lstm(x)[0][:, -1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--starts", type=int, default=200)
    parser.add_argument("--steps", type=int, default=80, help="steps per start")
    parser.add_argument("--window", type=int, default=16, help="observations per window (RD2's sequence_length)")
    parser.add_argument("--from-step", type=int, default=20)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--tared", action="store_true", help="the sensor without its per-episode offset")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    x, y, groups = collect(args.env, args.starts, args.steps, args.window, args.from_step, args.tared)
    train = groups < int(0.8 * args.starts)
    sensor = "tared sensor" if args.tared else "sensor with its per-episode offset"
    print(f"{args.env}, {sensor}: {args.starts} starts held at 15 N, {len(x)} windows of {args.window} steps")
    for kind in ("mlp", "lstm"):
        net = fit(kind, x, y, train, args.epochs, args.seed)
        with th.no_grad():
            predictions = net(th.as_tensor(x) / net.scale)
            cosine = th.nn.functional.cosine_similarity(predictions, th.as_tensor(y)).numpy()
        print(f"{kind}: mean cosine with the way to the hole, train starts {cosine[train].mean():+.2f}, "
              f"test starts {cosine[~train].mean():+.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
