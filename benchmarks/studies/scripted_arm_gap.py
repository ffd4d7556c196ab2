"""Where the scripted controller's search fails on the arms: the same episodes robotless and on an arm, by phase.

For every episode it records the controller's last phase (tare, approach, search, insert), the step it first
entered the insertion (the dead-reckoned drop below the first contact), how the episode ended (seated, search-region
exit, protective stop, horizon) and the piece's final lateral error and height above the seat, then tables the
failures by kind per mount:

- **never inserted**: the episode ended in the search (the entry was not found, or the drop was never detected);
- **inserted, not seated**: the drop was detected but the piece did not seat (a jam, or a false drop);
- **exit / stop**: the episode ended early.

It also measures the search's compass on each mount: at every search step where the controller slides by the
centre of pressure (the contact's torques over its normal force), the cosine between that slide direction and the
true direction from the piece to the hole (from the simulator), and how often the compass fires; over all its
firings, and over each episode's first 20 (the slide from the start, which decides most episodes).

Command: ``OMP_NUM_THREADS=1 python benchmarks/studies/scripted_arm_gap.py --robots robotless panda --episodes 20``
(episode seeds 10 000 on, as ``scripted_tare_arms.py``).
"""

from __future__ import annotations

import argparse
import collections
from typing import Any

import gymnasium as gym
import numpy as np

import rd2_envs  # noqa: F401  (registers the ids)
from rd2_envs.scripted import INSERT, SEARCH, ScriptedController, run_episode


def compass(env: Any, controller: ScriptedController) -> float | None:
    """Cosine of the controller's centre-of-pressure slide with the true direction to the hole; None where the
    controller would not slide by it (the same test as ``ScriptedController._search_step``)."""
    reading = controller._filtered
    if controller.phase != SEARCH or reading is None or reading[2] <= controller.contact_force:
        return None
    tau = reading[3:] - np.cross(np.asarray(controller.sensor_to_piece), reading[:3])
    cop = np.array([-tau[1], tau[0]]) / reading[2]
    if np.linalg.norm(cop) <= controller.cop_min:
        return None
    slide = np.asarray(controller.cop_sign) * cop / np.linalg.norm(cop)
    position, _ = env.unwrapped.piece_pose_task()
    to_hole = np.asarray(env.unwrapped.task.goal_position[:2]) - position[:2]
    distance = float(np.linalg.norm(to_hole))
    return None if distance < 1e-4 else float(slide @ to_hole / distance)


def episode_record(env: Any, controller: ScriptedController, seed: int) -> dict[str, Any]:
    """One episode's end, with the phase trace of the controller."""
    first_insert: list[int] = []
    cosines: list[float] = []
    search_steps = [0]

    def on_step(step: int, action: np.ndarray, obs: np.ndarray, info: dict) -> None:
        if controller.phase == INSERT and not first_insert:
            first_insert.append(step)
        if controller.phase == SEARCH:
            search_steps[0] += 1
            cosine = compass(env, controller)
            if cosine is not None:
                cosines.append(cosine)

    end = run_episode(env, controller, seed, on_step=on_step)
    if end.get("is_success"):
        kind = "seated"
    elif "workspace_exit" in end:
        kind = "exit"
    elif "protective_stop" in end:
        kind = "stop"
    elif first_insert:
        kind = "inserted, not seated"
    else:
        kind = "never inserted"
    lateral = np.asarray(end.get("lateral_error_mm", (np.nan, np.nan)), dtype=float)
    return {
        "kind": kind,
        "phase": controller.phase,
        "first_insert": first_insert[0] if first_insert else None,
        "steps": end["steps"],
        "lateral_mm": float(np.hypot(*lateral)),
        "height_mm": float(end.get("seating_depth_mm", np.nan)),
        "cosines": cosines,
        "search_steps": search_steps[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--robots", nargs="+", default=["robotless", "panda"])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=10_000, help="first episode seed")
    parser.add_argument("--verbose", action="store_true", help="one line per episode")
    args = parser.parse_args()
    kinds = ["seated", "never inserted", "inserted, not seated", "exit", "stop"]
    print(f"scripted controller on {args.env}, episode seeds {args.seed}-{args.seed + args.episodes - 1}")
    print(f"| mount | {' | '.join(kinds)} | mean first-insert step | final lateral error of failures (mm) | "
          "final height above seat of failures (mm) | compass: mean cosine to the hole | the same, first 20 firings | "
          "compass fires |")  # fmt: skip
    print("|---|" + "---|" * (len(kinds) + 6))
    for robot in args.robots:
        env = gym.make(args.env, robot=robot)
        controller = ScriptedController.for_env(env)
        records = [episode_record(env, controller, args.seed + i) for i in range(args.episodes)]
        env.close()
        if args.verbose:
            for i, r in enumerate(records):
                brief = {k: v for k, v in r.items() if k != "cosines"}
                print(f"  {robot} seed {args.seed + i}: {brief}, compass {np.mean(r['cosines']) if r['cosines'] else 0:.2f}")
        counts = collections.Counter(r["kind"] for r in records)
        inserts = [r["first_insert"] for r in records if r["first_insert"] is not None]
        failures = [r for r in records if r["kind"] != "seated"]
        lateral = np.median([r["lateral_mm"] for r in failures]) if failures else np.nan
        height = np.median([r["height_mm"] for r in failures]) if failures else np.nan
        cosines = [c for r in records for c in r["cosines"]]
        first = [c for r in records for c in r["cosines"][:20]]
        searching = sum(r["search_steps"] for r in records)
        print(
            f"| {robot} | {' | '.join(str(counts[k]) for k in kinds)} | "
            f"{np.mean(inserts) if inserts else float('nan'):.0f} | {lateral:.2f} (median) | {height:.2f} (median) | "
            f"{np.mean(cosines) if cosines else float('nan'):.2f} | {np.mean(first) if first else float('nan'):.2f} | "
            f"{len(cosines)} of {searching} search steps |",
            flush=True,
        )


if __name__ == "__main__":
    main()
