"""Training successes per chunk of env steps, read from a run's monitor files (the counts RESULTS.md quotes).

Each training env of a lock-step run writes its own ``monitor/<i>.monitor.csv``, and the learner of an
asynchronous run one ``monitor/actor_<i>.monitor.csv`` per actor (``record_actor_episodes``; runs started before it
existed have none); the episodes of all files are merged in the order they ended (the monitor's wall-clock
column) and counted in chunks of ``--chunk`` env steps. A resumed run appends to
the same files with its clock restarted, so the clock is read per session: a row whose time is below the one
before it starts the next session.

    python benchmarks/studies/training_successes.py runs/ablation/PegInHole-L2-v04-ln-edge/rd2-curriculum-edge/seed_0
"""

from __future__ import annotations

import argparse
import csv
import pathlib


def episodes(run: pathlib.Path) -> list[tuple[int, float, int, bool]]:
    """``(session, end time, length, success)`` of every training episode of ``run``, in the order they ended."""
    rows = []
    for path in sorted((run / "monitor").glob("*.monitor.csv")):
        with path.open() as f:
            next(f)  # the monitor's JSON header line
            session, last = 0, -1.0
            for row in csv.DictReader(f):
                t = float(row["t"])
                session += t < last  # the clock restarted: a resumed session
                last = t
                rows.append((session, t, int(row["l"]), row.get("is_success", "False") in ("True", "1", "1.0")))
    if not rows:
        raise SystemExit(f"no monitor episodes under {run / 'monitor'}")
    return sorted(rows)


def chunks(rows: list[tuple[int, float, int, bool]], chunk: int) -> list[tuple[int, int, int, float]]:
    """``(chunk end step, successes, episodes, mean length)`` per ``chunk`` env steps."""
    out, steps, successes, count, length = [], 0, 0, 0, 0
    for *_, n, success in rows:
        steps += n
        successes += success
        count += 1
        length += n
        if steps >= (len(out) + 1) * chunk:
            out.append((steps, successes, count, length / count))
            successes = count = length = 0
    if count:
        out.append((steps, successes, count, length / count))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=pathlib.Path, help="run folders (each with a monitor/ folder)")
    parser.add_argument("--chunk", type=int, default=100_000, help="env steps per line")
    args = parser.parse_args()
    for run in args.runs:
        rows = episodes(run)
        total = sum(success for *_, success in rows)
        print(f"{run}: {total} successes in {len(rows)} episodes, {sum(row[2] for row in rows)} steps")
        for end, successes, count, length in chunks(rows, args.chunk):
            print(f"  to {end:>8} steps: {successes:>4} / {count:<5} episodes, mean length {length:.0f}")


if __name__ == "__main__":
    main()
