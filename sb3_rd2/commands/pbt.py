"""``rd2 pbt``: Population Based Training of any registered algorithm on an Optuna storage.

``rd2 pbt --algo rd2 --env ID --population 8 --workers 2 --storage sqlite:///runs/pbt.db --checkpoint-dir runs/pbt
--ready-every 5 --budget STEPS`` creates the population (or resumes the study of that name) and trains it with
worker processes; ``rd2 pbt worker --storage URL --study NAME`` adds a worker from another process or machine.
"""

from __future__ import annotations

import argparse
import json
import re
import sys

HELP = "population based training of an algorithm on an Optuna storage (and `rd2 pbt worker`)"


def _json_object(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object, e.g. '{\"learning_starts\": 100}'")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 pbt`` and of ``rd2 pbt worker``."""
    from sb3_rd2.algorithms import ALGORITHMS

    parser.add_argument("--storage", default="sqlite:///runs/pbt.db", help="SQLAlchemy URL of the Optuna storage")
    parser.add_argument("--study", default=None, help="study name (default: pbt-<algo>-<env>)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), help="algorithm (required for a new study)")
    parser.add_argument("--env", dest="env_id", help="gymnasium env id (required for a new study)")
    parser.add_argument("--population", type=int, help="number of members, >= 2 (new study; default 8)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes started here (default 2)")
    parser.add_argument("--checkpoint-dir", help="directory for checkpoints and outputs (default runs/pbt)")
    parser.add_argument("--budget", type=int, help="environment steps per member (required for a new study)")
    parser.add_argument("--ready-every", type=int, help="iterations per segment, between ready points (default 5)")
    parser.add_argument("--iteration-steps", type=int, help="steps per iteration unless the space mutates it (500)")
    parser.add_argument("--quantile", type=float, help="bottom/top quantile, in (0, 0.5] (default 0.25)")
    parser.add_argument("--resample-probability", type=float, help="resample instead of perturb (default 0.25)")
    parser.add_argument("--copy-replay-buffer", action="store_true", default=None, help="exploit copies the buffer too")
    parser.add_argument("--space", help="hyperparameter space name (default: the algorithm's; see sb3_rd2.pbt.space)")
    parser.add_argument("--config", help="rl-zoo yml file whose entry builds every member (default zoo_configs/<algo>.yml)")
    parser.add_argument("--policy", help="policy alias (default: the entry's)")
    parser.add_argument("--algo-kwargs", type=_json_object, help="algorithm kwargs over the entry's, as a JSON object")
    parser.add_argument("--n-envs", type=int, help="environments per member (default: the entry's)")
    parser.add_argument("--eval-episodes", type=int, help="evaluation episodes per ready point (default 5)")
    parser.add_argument("--seed", type=int, help="base seed (default 0)")
    parser.add_argument("--device", help="torch device (default auto)")
    parser.add_argument("--heartbeat-interval", type=int, help="seconds between heartbeats (default 30)")
    parser.add_argument("--grace-period", type=int, help="seconds without heartbeat before a segment is re-queued")
    parser.add_argument("--max-retry", type=int, help="re-queue a lost segment at most this often (default 3)")
    sub = parser.add_subparsers(dest="pbt_command", metavar="{worker}", parser_class=type(parser))
    worker = sub.add_parser("worker", help="train queued segments of an existing study until it is finished")
    worker.add_argument("--storage", required=True, help="SQLAlchemy URL of the Optuna storage")
    worker.add_argument("--study", required=True, help="study name")


def _default_study_name(algo: str, env_id: str) -> str:
    return "pbt-" + re.sub(r"[^A-Za-z0-9_.-]+", "-", f"{algo}-{env_id}")


def run(args: argparse.Namespace) -> int:
    """Run ``rd2 pbt`` or ``rd2 pbt worker``."""
    try:
        if args.pbt_command == "worker":
            from sb3_rd2.pbt.worker import run_worker

            run_worker(args.storage, args.study)
            return 0
        from sb3_rd2.pbt.coordinator import run_pbt

        study = args.study
        if study is None:
            if not (args.algo and args.env_id):
                raise ValueError("give --study NAME to resume a study, or --algo and --env for a new one")
            study = _default_study_name(args.algo, args.env_id)
        fields = ("algo", "env_id", "population", "budget", "checkpoint_dir", "ready_every", "iteration_steps",
                  "quantile", "resample_probability", "copy_replay_buffer", "space", "config", "policy", "algo_kwargs",
                  "n_envs", "eval_episodes", "seed", "device", "heartbeat_interval", "grace_period", "max_retry")  # fmt: skip
        options = {name: getattr(args, name) for name in fields}
        if args.algo is not None:  # a new study gets the documented defaults; a resumed one keeps its own
            options["population"] = options["population"] or 8
            options["checkpoint_dir"] = options["checkpoint_dir"] or "runs/pbt"
        return run_pbt(args.storage, study, options, workers=args.workers)
    except (ValueError, TypeError, RuntimeError) as error:
        print(f"rd2 pbt: error: {error}", file=sys.stderr)
        return 2
