"""``rd2 train``: train one algorithm on one environment from a zoo config, with evaluation and checkpoints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

HELP = "train an algorithm on an environment (zoo config, periodic evaluation, checkpoints, resume)"


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``["learning_rate:1e-4", "n_step:5"]`` -> ``{"learning_rate": 1e-4, "n_step": 5}`` (values read as YAML)."""
    import yaml

    overrides: dict[str, Any] = {}
    for item in items or []:
        key, separator, value = item.partition(":")
        if not separator or not key:
            raise ValueError(f"--hyperparams expects key:value items, got {item!r}")
        overrides[key] = yaml.safe_load(value)
    return overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 train``."""
    parser.add_argument("--algo", required=True, help="algorithm: rd2, apex_ddpg, ppo_lstm, ddpg")
    parser.add_argument("--env", required=True, help="environment id, e.g. rd2_envs/PegInHole-L1-v0")
    parser.add_argument("--config", default=None, help="rl-zoo yml file (default: zoo_configs/<algo>.yml)")
    parser.add_argument("--timesteps", type=int, default=None, help="training budget (default: n_timesteps of the config)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=None, help="number of actors (default: n_envs of the config)")
    parser.add_argument("--vec-env", choices=["dummy", "subproc"], default="dummy", help="subproc: one process per actor")
    parser.add_argument("--eval-freq", type=int, default=10_000, help="timesteps between evaluations and checkpoints")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--run-dir", default=None, help="output folder (default: runs/train/<algo>/<env id, / as _>/seed_<seed>)"
    )
    parser.add_argument("--hyperparams", nargs="+", default=None, metavar="KEY:VALUE", help="override config values")
    parser.add_argument(
        "-i", "--trained-agent", default=None, metavar="MODEL",
        help="continue training this saved model (its networks, and the replay buffer and VecNormalize statistics "
        "beside it) on --env with the config's hyperparameters, counting steps from 0: e.g. a level-3 policy on "
        "level 4",
    )  # fmt: skip
    parser.add_argument("--progress-bar", action="store_true")
    parser.add_argument("--no-tensorboard", action="store_true")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("-v", "--verbose", type=int, default=1)


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 train``: check everything first, then train (resuming a run directory that has a checkpoint)."""
    from sb3_rd2.training import RunDir, env_folder_name, prepare_run, tensorboard_available, train

    run_dir = args.run_dir or Path("runs") / "train" / args.algo / env_folder_name(args.env) / f"seed_{args.seed}"
    try:
        spec = prepare_run(
            args.algo, args.env, run_dir, config=args.config, hyperparams=parse_overrides(args.hyperparams),
            seed=args.seed, total_timesteps=args.timesteps, n_envs=args.n_envs, eval_freq=args.eval_freq,
            n_eval_episodes=args.eval_episodes, vec_env=args.vec_env, tensorboard=not args.no_tensorboard,
            progress_bar=args.progress_bar, verbose=args.verbose, device=args.device, trained_agent=args.trained_agent,
        )  # fmt: skip
    except ValueError as error:
        print(f"rd2 train: error: {error}", file=sys.stderr)
        return 2
    run = RunDir(spec.run_dir)
    if spec.tensorboard and not tensorboard_available():
        print("rd2 train: the tensorboard package is not installed; no TensorBoard logs (pip install tensorboard)")
    if run.is_finished():
        print(f"rd2 train: {run.path} is already finished (remove {run.done.name} to train again)")
    try:
        model_path = train(spec)
    except ValueError as error:
        print(f"rd2 train: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        step = f"step {run.checkpoint_step()}" if run.has_checkpoint() else "the start"
        print(f"rd2 train: interrupted; the same command resumes {run.path} from {step}", file=sys.stderr)
        return 130
    rows = run.read_evaluations()
    last = rows[-1] if rows else {}
    print(
        f"rd2 train: {spec.algo} on {spec.env_id}, {int(last.get('timesteps', 0))} timesteps; final evaluation: "
        f"mean return {last.get('mean_return', float('nan')):.2f}, success rate {last.get('success_rate', float('nan')):.2f}"
    )
    print(f"rd2 train: model {model_path}, evaluations {run.evaluations}")
    return 0
