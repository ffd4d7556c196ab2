"""A rollout of a policy as a GIF (headless TinyRenderer) and its F/T trace as a plot.

Runs one deterministic episode of ``--model`` (a saved RD2 zip, or ``scripted``) on ``--env`` with ``--robot``
and writes ``<out>/<stem>.gif`` (every ``--frame-every``-th control step) and ``<out>/<stem>_ft.png`` (the six
wrench components in N / Nm, the distance ``d`` and the success threshold against time).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/rollout_media.py \\
        --model sb3_rd2/policies/rd2_peg_in_hole_L3.zip --env rd2_envs/PegInHole-L3-v0 --robot panda
"""

from __future__ import annotations

import argparse
import pathlib

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.assembly_env import CONTROL_HZ


def rollout(args: argparse.Namespace) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, dict]:
    """Frames, wrenches (T, 6), distances (T,) and the last info of one deterministic episode."""
    env = gym.make(args.env, robot=args.robot, render_mode="rgb_array", image_size=(args.width, args.height))
    from rd2_envs.scripted import run_episode
    from sb3_rd2.evaluation import PolicyController, load_policy

    env.reset(seed=args.seed)
    frames, wrenches, distances = [env.render()], [], []

    def record(step: int, action: np.ndarray, obs: np.ndarray, info: dict) -> None:
        wrenches.append(info["wrench"])
        distances.append(info["distance"])
        if (step + 1) % args.frame_every == 0:
            frames.append(env.render())

    info = run_episode(env, PolicyController(load_policy(args.model, env)), seed=args.seed, on_step=record)
    if len(wrenches) % args.frame_every:
        frames.append(env.render())  # the last step
    env.close()
    return frames, np.asarray(wrenches), np.asarray(distances), info


def plot_trace(wrenches: np.ndarray, distances: np.ndarray, eps: float, title: str, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(1, len(wrenches) + 1) / CONTROL_HZ
    figure, (forces, torques, distance) = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for i, name in enumerate("xyz"):
        forces.plot(t, wrenches[:, i], label=f"f{name}")
        torques.plot(t, wrenches[:, 3 + i], label=f"t{name}")
    forces.set(ylabel="force (N)", title=title)
    torques.set(ylabel="torque (Nm)")
    distance.plot(t, distances, color="black", label="d")
    distance.axhline(eps, color="tab:green", linestyle="--", label="success threshold")
    distance.set(xlabel="time (s)", ylabel="distance d")
    for axes in (forces, torques, distance):
        axes.legend(loc="upper right", fontsize=8)
        axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=100)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="sb3_rd2/policies/rd2_peg_in_hole_L3.zip", help="RD2 zip or 'scripted'")
    parser.add_argument("--env", default="rd2_envs/PegInHole-L3-v0")
    parser.add_argument("--robot", default="robotless", help="robotless, panda, ur10 or kr60")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frame-every", type=int, default=2, help="control steps per GIF frame")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parents[1] / "results")
    args = parser.parse_args()
    import imageio.v2 as imageio

    frames, wrenches, distances, info = rollout(args)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = f"{args.env.split('/')[-1].lower().replace('-v0', '').replace('-', '_')}_{args.robot}_rollout"
    imageio.mimsave(args.out / f"{stem}.gif", frames, duration=args.frame_every / CONTROL_HZ, loop=0)
    eps = gym.make(args.env).unwrapped.task.eps
    result = "success" if info["is_success"] else "no success"
    title = f"{args.env.split('/')[-1]} on {args.robot}: {result} after {len(wrenches)} steps"
    plot_trace(wrenches, distances, eps, title, args.out / f"{stem}_ft.png")
    print(f"{title}; wrote {args.out / (stem + '.gif')} ({len(frames)} frames) and {args.out / (stem + '_ft.png')}")


if __name__ == "__main__":
    main()
