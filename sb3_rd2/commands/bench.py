"""``rd2 bench``: run the benchmark scripts of a source checkout (``benchmarks/*.py``) and show their figures."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HELP = "run the benchmarks in ./benchmarks (each prints its figures; RESULTS.md records them)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the arguments of ``rd2 bench``."""
    parser.add_argument("names", nargs="*", help="script names without .py: benchmarks or studies (default: all bench_*.py)")
    parser.add_argument("--dir", type=Path, default=Path("benchmarks"), help="folder holding the scripts")
    parser.add_argument("--list", action="store_true", help="list the benchmarks and exit")


def _available(folder: Path) -> dict[str, Path]:
    """The benchmarks (``bench_*.py``) and, by name only, the studies in ``studies/`` that produced RESULTS.md entries."""
    paths = [*sorted(folder.glob("*.py")), *sorted((folder / "studies").glob("*.py"))]
    return {path.stem: path for path in paths if not path.stem.startswith("_")}


def _scripts(folder: Path, names: list[str]) -> list[Path]:
    available = _available(folder)
    if not names:
        return [path for stem, path in available.items() if stem.startswith("bench_")]
    unknown = [name for name in names if name not in available]
    if unknown:
        raise SystemExit(f"rd2 bench: unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(available)}")
    return [available[name] for name in names]


def run(args: argparse.Namespace) -> int:
    """Run the chosen scripts one after the other (they time things: never in parallel)."""
    if not args.dir.is_dir():
        print(f"rd2 bench: no benchmark folder {args.dir} (run from a source checkout)", file=sys.stderr)
        return 2
    scripts = _scripts(args.dir, args.names)
    if args.list:
        print("\n".join(f"{stem}{'' if stem.startswith('bench_') else ' (study)'}" for stem in _available(args.dir)))
        return 0
    failed = []
    for script in scripts:
        print(f"== {script} ==", flush=True)
        if subprocess.call([sys.executable, str(script)]) != 0:
            failed.append(script.stem)
    if failed:
        print(f"rd2 bench: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
