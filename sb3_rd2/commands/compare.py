"""``rd2 compare``: learning curves of several algorithms and seeds on one environment, with 95 % bands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

HELP = "compare algorithms over seeds on one env: CSV, plot with 95 % bands, table of final success rates"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 compare``."""
    parser.add_argument("--env", required=True, help="environment id")
    parser.add_argument(
        "--algos", nargs="+", default=["rd2", "apex_ddpg", "ppo_lstm"],
        help="algorithms (rd2 apex_ddpg ppo_lstm ddpg); on an assembly env the baselines open-loop and scripted "
             "are added",
    )  # fmt: skip
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--timesteps", type=int, required=True, help="training budget per run (the same for all)")
    parser.add_argument("--out", default=None, help="output folder (default: runs/compare/<env id, / as _>)")
    parser.add_argument("--config-dir", default=None, help="folder of <algo>.yml zoo configs (default: zoo_configs/)")
    parser.add_argument("--eval-freq", type=int, default=None, help="timesteps between evaluations (default: budget/10)")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--n-envs", type=int, default=None, help="override the configs' number of actors")
    parser.add_argument("--vec-env", choices=["dummy", "subproc"], default="dummy")
    parser.add_argument("--jobs", type=int, default=None, help="parallel runs (default: CPU cores)")
    parser.add_argument("--hyperparams", type=_json_dict, default=None, metavar="JSON",
                        help='values over every learner\'s config entry, e.g. \'{"env_kwargs": {"sensor_bias": [0, 0]}}\' '
                             "(its env_kwargs also reach the baselines)")  # fmt: skip
    parser.add_argument("--variant", nargs=3, action="append", default=[], metavar=("LABEL", "ALGO", "JSON"),
                        help="one more learner: ALGO's config entry with the JSON values on top, named LABEL "
                             "(repeat for an ablation)")  # fmt: skip
    parser.add_argument("--trained-agent", default=None, metavar="PATH",
                        help="continue these saved models, one per run (a curriculum over levels): a path with the "
                             "fields {label}, {algo} and {seed}, e.g. runs/L3/{label}/seed_{seed}/model.zip")  # fmt: skip
    parser.add_argument("--no-baselines", action="store_true",
                        help="do not add the open-loop and scripted baselines on an assembly env")  # fmt: skip


def _json_dict(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON ({error}): {text!r}") from error
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 compare``: check every run first, then train the unfinished ones and write the outputs."""
    from sb3_rd2.compare import compare

    try:
        variants = [(label, algo, _json_dict(values)) for label, algo, values in args.variant]
    except argparse.ArgumentTypeError as error:
        print(f"rd2 compare: error: --variant: {error}", file=sys.stderr)
        return 2
    try:
        result = compare(
            args.env, args.algos, seeds=args.seeds, timesteps=args.timesteps, out_dir=args.out, jobs=args.jobs,
            config_dir=args.config_dir, eval_freq=args.eval_freq, n_eval_episodes=args.eval_episodes,
            n_envs=args.n_envs, vec_env=args.vec_env, baselines=not args.no_baselines, hyperparams=args.hyperparams,
            variants=variants, trained_agent=args.trained_agent,
        )  # fmt: skip
    except ValueError as error:
        print(f"rd2 compare: error: {error}", file=sys.stderr)
        return 2
    print(result["markdown"])
    print(f"rd2 compare: wrote {result['csv']}, {result['plot']}, {result['table']}")
    for run_dir, message in result["failures"]:
        print(f"rd2 compare: run {run_dir} failed: {message}", file=sys.stderr)
    return 1 if result["failures"] else 0
