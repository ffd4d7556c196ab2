"""How much the critic says one step's action matters: Q along each action component at a deployed policy's state.

Runs the saved RD2 policy deterministically for ``--steps`` control steps from each episode seed, takes the last
``sequence_length`` observations as the critic's window, and evaluates the first critic at the last step with one
action component swept over [-1, 1] (the others at the actor's action). Prints per component the spread of Q over
the sweep (max - min) and where it peaks, per episode and on average. One control step lasts 0.04 s: it moves the
piece at most 0.8 mm and 2 deg, which changes the distance ``d`` (reward ``-d`` per step) by at most about 0.08 +
0.2 for as long as the move is not undone, so a spread of tens says the critic's action gradient is not the
action's effect.

    OMP_NUM_THREADS=1 python benchmarks/studies/critic_action_profile.py runs/.../model.zip --episodes 5
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
import torch as th

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2

COMPONENTS = ("vx", "vy", "vz", "wx", "wy", "wz")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--env-kwargs", default="{}", help="e.g. '{\"critic_state\": true}' for an asymmetric model")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--points", type=int, default=9)
    args = parser.parse_args()
    th.set_num_threads(1)
    model = RD2.load(args.model, device="cpu")
    env = gym.make(args.env, **json.loads(args.env_kwargs))
    if env.observation_space.shape != model.observation_space.shape:
        parser.error(f"the model reads observations of shape {model.observation_space.shape}: pass --env-kwargs")
    critic = model.critic.critics[0] if hasattr(model.critic, "critics") else model.critic
    grid = np.linspace(-1.0, 1.0, args.points)
    m = model.sequence_length
    spreads, peaks = [], []
    np.set_printoptions(precision=2, suppress=True)
    for seed in range(args.episodes):
        obs, _ = env.reset(seed=seed)
        window, actions, state, start = [obs], [], None, np.ones(1, bool)
        for _ in range(args.steps):
            action, state = model.predict(obs[None], state=state, episode_start=start)
            start[:] = False
            obs, _, terminated, truncated, _ = env.step(action[0])
            window.append(obs)
            actions.append(model.policy.scale_action(action[0]))
            if terminated or truncated:
                break
        observations = th.as_tensor(np.array(window[-m:]), dtype=th.float32)[None]
        previous = th.as_tensor(np.array([np.zeros(6), *actions][-m:]), dtype=th.float32)[None]
        with th.no_grad():
            pi, _ = model.actor(observations, previous_actions=previous)
            spread, peak = [], []
            for dim in range(6):
                q = []
                for value in grid:
                    swept = pi.clone()
                    swept[0, -1, dim] = float(value)
                    q.append(critic(observations, swept, previous_actions=previous)[0][0, -1, 0].item())
                spread.append(max(q) - min(q))
                peak.append(grid[int(np.argmax(q))])
        spreads.append(spread)
        peaks.append(peak)
        print(f"episode seed {seed} (step {len(actions)}): actor {pi[0, -1].numpy()}")
        print(
            "  Q spread "
            + "  ".join(f"{c} {s:6.1f} (peak {p:+.2f})" for c, s, p in zip(COMPONENTS, spread, peak, strict=True))
        )
    mean = np.mean(spreads, axis=0)
    at_bound = np.mean(np.abs(peaks) == 1.0, axis=0)
    print("mean Q spread over the sweep: " + "  ".join(f"{c} {s:.1f}" for c, s in zip(COMPONENTS, mean, strict=True)))
    print("peak at a bound of the box:   " + "  ".join(f"{c} {b:.2f}" for c, b in zip(COMPONENTS, at_bound, strict=True)))


if __name__ == "__main__":
    main()
