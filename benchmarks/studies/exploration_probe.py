"""How often does exploration alone assemble a level? The success rate of noise-driven episodes, per noise process.

An off-policy learner can only learn the force-guided search from the successes its actors stumble on. Before
learning starts (and while the actor's output is still near a constant) an actor's action is a constant plus
its exploration noise, so the rate at which such episodes succeed bounds how many successes a budget of env
steps puts in the replay. Each process here is ``clip(bias + scale * noise)`` with white Gaussian noise or
pink-noise-rl's coloured noise (beta 1 pink, 2 red: the spectrum of a random walk), the processes of
:mod:`sb3_rd2.common.exploration`. The "force loop" processes instead set the z speed from the observed contact
force, as the scripted controller's force loop does (``vz = -0.05 (target - fz)`` per N, plus the noise): a policy
that has learned only to hold a contact force, exploring with the same noise sideways.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/exploration_probe.py --env rd2_envs/PegInHole-L2-v0 \\
        --episodes 50 --jobs 2

prints one row per process: success rate [Wilson 95 %], successes per 10 000 env steps, mean steps per episode.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import pathlib
import sys

import numpy as np

#: (name, constant part of the action, noise scale, noise colour[, contact force held by a force loop on vz, N])
PROCESSES: list[tuple] = [
    ("white 0.3", (0, 0, 0, 0, 0, 0), 0.3, 0.0),
    ("white 0.3, press", (0, 0, -0.3, 0, 0, 0), 0.3, 0.0),
    ("white 1.0, press", (0, 0, -0.3, 0, 0, 0), 1.0, 0.0),
    ("pink 0.3, press", (0, 0, -0.3, 0, 0, 0), 0.3, 1.0),
    ("pink 0.6, press", (0, 0, -0.3, 0, 0, 0), 0.6, 1.0),
    ("red 0.3, press", (0, 0, -0.3, 0, 0, 0), 0.3, 2.0),
    ("red 0.6, press", (0, 0, -0.3, 0, 0, 0), 0.6, 2.0),
    ("white 0.3, force loop 10 N", (0, 0, 0, 0, 0, 0), 0.3, 0.0, 10.0),
    ("white 0.3, force loop 20 N", (0, 0, 0, 0, 0, 0), 0.3, 0.0, 20.0),
    ("white 0.1, force loop 10 N", (0, 0, 0, 0, 0, 0), 0.1, 0.0, 10.0),
    ("pink 0.3, force loop 10 N", (0, 0, 0, 0, 0, 0), 0.3, 1.0, 10.0),
]

#: speed fraction per N of force error of the force loop (the scripted controller's ``force_gain``)
FORCE_GAIN = 0.05


class NoisyForceLoop:
    """``clip(bias + noise)`` with, when ``force`` is given, vz from a force loop on the observed contact force."""

    def __init__(self, draws: np.ndarray, bias: np.ndarray, force: float | None) -> None:
        self.draws, self.bias, self.force, self.t = draws, bias, force, 0

    def reset(self) -> None:
        self.t = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        from rd2_envs.units import FORCE_SCALE

        action = self.bias + self.draws[min(self.t, len(self.draws) - 1)]
        if self.force is not None:
            action[2] += -FORCE_GAIN * (self.force - float(obs[2]) * FORCE_SCALE)
        self.t += 1
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def run_process(env_id: str, process: tuple, episodes: int, seed: int) -> dict:
    import gymnasium as gym
    import pink

    import rd2_envs
    from rd2_envs.scripted import run_episode

    rd2_envs.register_envs()
    name, bias, scale, color = process[:4]
    force = process[4] if len(process) > 4 else None
    env = gym.make(env_id)
    horizon = env.unwrapped.max_episode_steps
    rng = np.random.default_rng(seed)
    successes, steps, exits = 0, 0, 0
    for episode in range(episodes):
        if color > 0:
            noise = pink.ColoredNoiseProcess(beta=color, size=(6, horizon), rng=rng)
            draws = np.stack([noise.sample() for _ in range(horizon)])
        else:
            draws = rng.standard_normal((horizon, 6))
        controller = NoisyForceLoop(scale * draws, np.asarray(bias, dtype=np.float64), force)
        info = run_episode(env, controller, seed=seed * 100_000 + episode)
        successes += bool(info.get("is_success"))
        exits += bool(info.get("workspace_exit"))
        steps += info["steps"]
    env.close()
    return {"process": name, "episodes": episodes, "successes": successes, "steps": steps, "exits": exits}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=pathlib.Path, default=None, help="write the rows as JSON here")
    parser.add_argument("--processes", nargs="+", default=None, help="names of the processes to run (default all)")
    args = parser.parse_args()
    from sb3_rd2.common.stats import wilson_interval

    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        chosen = [p for p in PROCESSES if args.processes is None or p[0] in args.processes]
        futures = [pool.submit(run_process, args.env, p, args.episodes, args.seed) for p in chosen]
        rows = [f.result() for f in futures]
    print(f"{args.env}, {args.episodes} episodes per process (episode seeds {args.seed * 100_000}+)")
    print("| process | success [Wilson 95 %] | successes per 10k steps | mean steps | search-region exits |")
    print("|---|---|---|---|---|")
    for row in rows:
        low, high = wilson_interval(row["successes"], row["episodes"])
        rate = row["successes"] / row["episodes"]
        per_10k = 1e4 * row["successes"] / row["steps"]
        print(
            f"| {row['process']} | {rate:.2f} [{low:.2f}, {high:.2f}] | {per_10k:.1f} | {row['steps'] / row['episodes']:.0f} "
            f"| {row['exits']} |"
        )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"env": args.env, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
