"""Search the best open-loop policy of every level (constant actions, then piecewise-constant sequences by CEM).

A level counts as force-guided when the best open-loop policy found succeeds in at most 20 % of 100 fresh
episodes. Writes ``rd2_envs/open_loop_baselines.json`` (the plans ``rd2 evaluate open-loop`` plays) entry by
entry as each env finishes, and prints the table (also written to ``benchmarks/results/open_loop/table.md``).

    python benchmarks/studies/open_loop_search.py --jobs 2                       # levels 2-5, then level 1, of both tasks
    python benchmarks/studies/open_loop_search.py --envs rd2_envs/PegInHole-L2-v0 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rd2_envs import LEVELS, TASKS
from rd2_envs.assembly_env import DEFAULT_MAX_EPISODE_STEPS
from rd2_envs.open_loop import (
    BASELINES_PATH,
    OpenLoopPlan,
    PlanEvaluator,
    search_constant,
    search_sequence,
    structured_constants,
)

TABLE = Path(__file__).resolve().parents[1] / "results" / "open_loop" / "table.md"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_ids = [f"rd2_envs/{name}-L{level}-v0" for level in (*LEVELS[1:], LEVELS[0]) for name in TASKS]
    parser.add_argument(
        "--envs", nargs="+", default=default_ids, help="environment ids (default: levels 2-5, then 1, of both tasks)"
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--episodes", type=int, default=100, help="fresh episodes that score the winner")
    parser.add_argument("--skip-done", action="store_true", help="skip the ids the JSON file already has")
    parser.add_argument("--seed", type=int, default=0, help="seed of the candidate draws")
    parser.add_argument("--out", type=Path, default=BASELINES_PATH, help="the JSON file of best plans")
    args = parser.parse_args()

    entries = json.loads(args.out.read_text()) if args.out.exists() else {}
    for env_id in args.envs:
        if args.skip_done and env_id in entries:
            continue
        started = time.perf_counter()
        horizon = DEFAULT_MAX_EPISODE_STEPS
        # the winners are scored on fresh episodes (seeds 10000 on) that no search saw
        fresh = range(10_000, 10_000 + args.episodes)
        with PlanEvaluator(env_id, jobs=args.jobs) as evaluate:
            if env_id.endswith("-L1-v0"):
                # the open-loop level: straight down assembles it, there is nothing to search for
                constant = sequence = OpenLoopPlan(structured_constants()[0][None].astype(np.float32), horizon)
                constant_score = sequence_score = evaluate([constant], fresh)[0]
                best, best_score = constant, constant_score
            else:
                constant, constant_score = search_constant(evaluate, horizon, seed=args.seed)
                sequence, sequence_score = search_sequence(evaluate, horizon, constant, seed=args.seed)
                best = constant if tuple(constant_score) >= tuple(sequence_score) else sequence
                best_score = evaluate([best], fresh)[0]
        entries[env_id] = {
            "best": best.to_json(),
            "constant": {**constant.to_json(), "search_success": constant_score[0]},
            "sequence": {**sequence.to_json(), "search_success": sequence_score[0]},
            "episodes": args.episodes,
            "best_success": best_score[0],
            "best_mean_return": best_score[1],
            "seconds": round(time.perf_counter() - started, 1),
        }
        args.out.write_text(json.dumps(entries, indent=1, sort_keys=True) + "\n")
        print(
            f"{env_id}: best open-loop {best_score[0]:.2f} over {args.episodes} fresh episodes "
            f"(search: constant {constant_score[0]:.2f}, sequence {sequence_score[0]:.2f}), "
            f"{entries[env_id]['seconds']:.0f} s",
            flush=True,
        )
    lines = [
        "| env | best open-loop (fresh episodes) | its kind | search: best constant | search: best sequence (CEM) |",
        "|---|---|---|---|---|",
    ]
    for env_id in sorted(entries):
        e = entries[env_id]
        kind = "constant" if len(e["best"]["actions"]) == 1 else f"{len(e['best']['actions'])} segments"
        searched = [e[k].get("search_success", e[k].get("success", float("nan"))) for k in ("constant", "sequence")]
        lines.append(
            f"| {env_id} | {e['best_success']:.2f} ({e['episodes']}) | {kind} | {searched[0]:.2f} | {searched[1]:.2f} |"
        )
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    TABLE.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
