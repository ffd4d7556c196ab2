"""PBT's cost over plain training, measured in one run.

Trains a DDPG population on Pendulum-v1 with ``rd2 pbt`` (two worker processes) and, in the same run, the
same total steps with plain ``DDPG.learn`` of the same configuration (the zoo entry of ``zoo_configs/ddpg.yml`` with
the same overrides, built by :mod:`sb3_rd2.training.build` as the members are). Prints:

- the share of each segment spent inside ``learn`` (the rest: building or loading the model, checkpointing
  model and replay buffer, evaluation, storage traffic);
- the population's wall time against the peer: the same total steps of plain ``DDPG.learn`` in as many
  processes as workers, measured before and after the population (mean of the two).

Usage: ``python benchmarks/studies/pbt_overhead.py [--population 4] [--budget 3000] [--segment 500]``
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

DDPG_KWARGS = {"learning_starts": 100, "buffer_size": 20_000, "policy_kwargs": {"net_arch": [64, 64]}}


def plain_learn(steps: int) -> None:
    """The members' run without PBT: the same zoo entry and overrides, built by the same builder."""
    import torch

    from sb3_rd2.training import build_model, build_vec_env, prepare_run

    torch.set_num_threads(1)
    spec = prepare_run("ddpg", "Pendulum-v1", "unused", hyperparams=DDPG_KWARGS, total_timesteps=steps, tensorboard=False)
    env = build_vec_env(spec, spec.n_envs, seed=0, monitor_dir=None)
    build_model(spec, env).learn(steps)


def plain_wall_seconds(workers: int, steps_per_worker: int) -> float:
    """The peer: ``workers`` processes training plain DDPG on the same total steps, no PBT around them."""
    here = str(pathlib.Path(__file__).parent)
    code = f"import sys; sys.path.insert(0, {here!r}); import pbt_overhead; pbt_overhead.plain_learn({steps_per_worker})"
    started = time.perf_counter()
    processes = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(workers)]
    if any(process.wait() != 0 for process in processes):
        raise RuntimeError("a plain training process failed")
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget", type=int, default=3000, help="steps per member")
    parser.add_argument("--segment", type=int, default=500, help="steps per segment (ready_every=5 iterations)")
    args = parser.parse_args()

    import optuna

    with tempfile.TemporaryDirectory() as directory:
        url = f"sqlite:///{pathlib.Path(directory) / 'pbt.db'}"
        command = [
            sys.executable, "-m", "sb3_rd2.cli", "pbt", "--algo", "ddpg", "--env", "Pendulum-v1",
            "--population", str(args.population), "--workers", str(args.workers), "--storage", url, "--study", "bench",
            "--checkpoint-dir", str(pathlib.Path(directory) / "ck"), "--ready-every", "5",
            "--iteration-steps", str(args.segment // 5), "--budget", str(args.budget), "--eval-episodes", "2",
            "--algo-kwargs", json.dumps(DDPG_KWARGS),
        ]  # fmt: skip
        steps_per_worker = args.population * args.budget // args.workers
        plain_before = plain_wall_seconds(args.workers, steps_per_worker)
        started = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        pbt_wall = time.perf_counter() - started
        plain_after = plain_wall_seconds(args.workers, steps_per_worker)
        trials = optuna.load_study(study_name="bench", storage=url).get_trials()
        folders = [path for path in (pathlib.Path(directory) / "ck").rglob("trial_*") if path.is_dir()]
        kept_bytes = sum(path.stat().st_size for folder in folders for path in folder.iterdir())
    plain = (plain_before + plain_after) / 2

    learn = sum(trial.user_attrs["learn_seconds"] for trial in trials)
    segments = sum((trial.datetime_complete - trial.datetime_start).total_seconds() for trial in trials)
    exploits = sum(trial.user_attrs["exploited_from"] is not None for trial in trials)
    print(f"population {args.population}, workers {args.workers}, {args.budget} steps per member, {len(trials)} segments "
          f"of {args.segment} steps, {exploits} exploits")  # fmt: skip
    print(f"time inside learn / segment time: {learn / segments:.3f} ({learn:.1f} s of {segments:.1f} s)")
    print(f"plain DDPG, same total steps in {args.workers} processes: {plain:.1f} s", end=" ")
    print(f"(before {plain_before:.1f}, after {plain_after:.1f})")
    print(f"PBT wall / plain wall: {pbt_wall / plain:.2f} ({pbt_wall:.1f} s vs {plain:.1f} s)")
    print(f"segment checkpoints kept at the end: {len(folders)} of {len(trials)}, {kept_bytes / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
