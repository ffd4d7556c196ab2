"""Does a trained RD2 actor fail because it runs its LSTM longer than it was trained to?

RD2 trains on windows of ``sequence_length`` (m) transitions unrolled from a zero state (the paper's choice), so
the actor only ever learned from contexts of 1..m readings; deployed, its state runs on over the whole episode
(400 steps). This study rolls the same actor out on the same episodes both ways, beside the open-loop plan and
the scripted controller:

- ``episode``: the deployed policy, one LSTM state from the reset on (``PolicyController``);
- ``window``: at every step the actor is unrolled from a zero state over the last m readings only, the contexts
  it was trained on.

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/window_inference.py MODEL.zip --episodes 40``
"""

from __future__ import annotations

import argparse
import collections

import gymnasium as gym
import numpy as np
import torch as th

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import run_episode
from sb3_rd2 import RD2
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.evaluation import PolicyController, load_policy, summarize_episodes


class WindowController:
    """The actor unrolled from a zero state over the last ``window`` observations at every step."""

    def __init__(self, model: RD2, window: int) -> None:
        self.model, self.window = model, window
        self.reset()

    def reset(self) -> None:
        self.history: collections.deque[np.ndarray] = collections.deque(maxlen=self.window)
        # the action executed before each reading of the history (zero at the reset), as the replay's windows hold
        self.previous: collections.deque[np.ndarray] = collections.deque(maxlen=self.window)
        self.last_action = np.zeros(self.model.action_space.shape, dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.history.append(obs)
        self.previous.append(self.last_action)
        with th.no_grad():
            x = th.as_tensor(np.asarray(self.history)[None], dtype=th.float32)
            previous = th.as_tensor(np.asarray(self.previous)[None], dtype=th.float32)
            actions, _ = self.model.actor(x, previous_actions=previous)
        self.last_action = actions[0, -1].numpy()
        return self.last_action


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--window", type=int, default=None, help="default: the model's sequence_length")
    args = parser.parse_args()
    model = RD2.load(args.model, device="cpu")
    window = args.window or model.sequence_length
    env = gym.make(args.env)
    controllers = {
        "episode": PolicyController(model.policy),
        f"window {window}": WindowController(model, window),
        "open-loop": PolicyController(load_policy("open-loop", env)),
        "scripted": PolicyController(load_policy("scripted", env)),
    }
    print(f"{args.model} on {args.env}, episode seeds {args.seed}-{args.seed + args.episodes - 1}")
    print("| actor state | success [Wilson 95 %] | mean return | search-region exits | mean length |")
    print("|---|---|---|---|---|")
    for name, controller in controllers.items():
        r = summarize_episodes([run_episode(env, controller, args.seed + i) for i in range(args.episodes)])
        low, high = wilson_interval(r["successes"], args.episodes)
        print(
            f"| {name} | {r['successes'] / args.episodes:.2f} [{low:.2f}, {high:.2f}] | {r['mean_return']:.1f} "
            f"| {r['workspace_exits']} | {r['mean_length']:.0f} |",
            flush=True,
        )
    env.close()


if __name__ == "__main__":
    main()
