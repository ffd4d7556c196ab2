"""Search the best open-loop policy of every level (constant actions, then piecewise-constant sequences by CEM).

A level counts as force-guided when the best open-loop policy found succeeds in at most 20 % of 100 fresh
episodes. Writes ``rd2_envs/open_loop_baselines.json`` (the plans ``rd2 evaluate open-loop`` plays) entry by
entry as each env finishes, and prints the table (also written to ``benchmarks/results/open_loop/table.md``).

    python benchmarks/open_loop_search.py --jobs 2                       # levels 2-5, then level 1, of both tasks
    python benchmarks/open_loop_search.py --envs rd2_envs/PegInHole-L2-v0 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


from rd2_envs import LEVELS, TASKS
from rd2_envs.assembly_env import DEFAULT_MAX_EPISODE_STEPS
from rd2_envs.open_loop import BASELINES_PATH, PlanEvaluator, search_constant, search_sequence

TABLE = Path(__file__).resolve().parent / "results" / "open_loop" / "table.md"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_ids = [f"rd2_envs/{name}-L{level}-v0" for level in (*LEVELS[1:], LEVELS[0]) for name in TASKS]
    parser.add_argument("--envs", nargs="+", default=default_ids, help="environment ids (default: levels 2-5, then 1, of both tasks)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--episodes", type=int, default=100, help="fresh episodes that score each winner")
    parser.add_argument("--seed", type=int, default=0, help="seed of the candidate draws")
    parser.add_argument("--out", type=Path, default=BASELINES_PATH, help="the JSON file of best plans")
    args = parser.parse_args()

    entries = json.loads(args.out.read_text()) if args.out.exists() else {}
    for env_id in args.envs:
        started = time.perf_counter()
        with PlanEvaluator(env_id, jobs=args.jobs) as evaluate:
            horizon = DEFAULT_MAX_EPISODE_STEPS
            constant, constant_score = search_constant(evaluate, horizon, seed=args.seed)
            sequence, sequence_score = search_sequence(evaluate, horizon, constant, seed=args.seed)
            # the winners are scored on the same fresh episodes (seeds 10000 on), never seen by the searches
            fresh = range(10_000, 10_000 + args.episodes)
            constant_final, sequence_final = evaluate([constant, sequence], fresh)
        best = constant if tuple(constant_final) >= tuple(sequence_final) else sequence
        entries[env_id] = {
            "best": best.to_json(),
            "constant": {**constant.to_json(), "success": constant_final[0], "mean_return": constant_final[1]},
            "sequence": {**sequence.to_json(), "success": sequence_final[0], "mean_return": sequence_final[1]},
            "episodes": args.episodes,
            "best_success": max(constant_final[0], sequence_final[0]),
            "seconds": round(time.perf_counter() - started, 1),
        }
        args.out.write_text(json.dumps(entries, indent=1, sort_keys=True) + "\n")
        print(
            f"{env_id}: constant {constant_final[0]:.2f} (search {constant_score[0]:.2f}), "
            f"sequence {sequence_final[0]:.2f} (search {sequence_score[0]:.2f}), {entries[env_id]['seconds']:.0f} s",
            flush=True,
        )
    lines = ["| env | best constant | best sequence (CEM) | episodes |", "|---|---|---|---|"]
    for env_id in sorted(entries):
        e = entries[env_id]
        lines.append(f"| {env_id} | {e['constant']['success']:.2f} | {e['sequence']['success']:.2f} | {e['episodes']} |")
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    TABLE.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
