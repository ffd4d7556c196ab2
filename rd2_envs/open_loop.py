"""Open-loop baselines: policies that never read the F/T sensor, and the searches that find the best of them.

A level is force-guided only if no open-loop policy solves it. Two families are searched, both on fixed episode
seeds (every candidate sees the same starts, so candidates are compared on equal draws):

- **constant actions**: one twist held for the whole episode (:func:`search_constant`: random candidates over the
  action box plus the obvious structured ones, the best few re-evaluated on more episodes);
- **piecewise-constant sequences**: ``segments`` twists, each held for an equal share of the horizon
  (:func:`search_sequence`: the cross-entropy method, started from the best constant action).

:class:`OpenLoopPolicy` plays either behind SB3's ``predict`` interface, indexed by the step in the episode.
``rd2_envs/open_loop_baselines.json`` holds the best found per environment id (written by
``benchmarks/studies/open_loop_search.py``); :func:`best_open_loop` reads it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rd2_envs.scripted import run_episode

#: the shipped search results, one entry per environment id
BASELINES_PATH = Path(__file__).with_name("open_loop_baselines.json")


@dataclass(frozen=True)
class OpenLoopPlan:
    """A piecewise-constant action sequence: ``actions[k]`` is held for steps ``k * segment_steps`` onwards.

    :param actions: ``(segments, 6)`` twists in the action box; one row is a constant action.
    :param segment_steps: control steps per segment; the last segment is held to the end of the episode.
    """

    actions: np.ndarray
    segment_steps: int

    def action(self, step: int) -> np.ndarray:
        """The action at ``step`` (0-based) of the episode."""
        index = min(step // self.segment_steps, len(self.actions) - 1)
        return self.actions[index]

    def to_json(self) -> dict[str, Any]:
        return {"actions": np.round(self.actions, 4).tolist(), "segment_steps": self.segment_steps}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> OpenLoopPlan:
        actions = np.clip(np.asarray(data["actions"], dtype=np.float32).reshape(-1, 6), -1.0, 1.0)
        return cls(actions, int(data["segment_steps"]))


class OpenLoopPolicy:
    """An :class:`OpenLoopPlan` behind SB3's recurrent ``predict``: the observation is ignored, the step counts.

    :param plan: the sequence to play.
    """

    def __init__(self, plan: OpenLoopPlan) -> None:
        self.plan = plan
        self._steps = np.zeros(0, dtype=np.int64)

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Actions for a batch ``(n, 6)`` (or one ``(6,)``); each env's step counter restarts at ``episode_start``."""
        obs = np.asarray(observation)
        n = 1 if obs.ndim == 1 else len(obs)
        if len(self._steps) != n:
            self._steps = np.zeros(n, dtype=np.int64)
        if episode_start is not None:
            self._steps[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0
        actions = np.stack([self.plan.action(int(t)) for t in self._steps]).astype(np.float32)
        self._steps += 1
        return (actions[0] if obs.ndim == 1 else actions), state


def best_open_loop(env_id: str, path: str | Path = BASELINES_PATH) -> OpenLoopPlan:
    """The best open-loop plan found for ``env_id`` by ``benchmarks/studies/open_loop_search.py``.

    :raises ValueError: when the file has no entry for ``env_id`` (the message lists those it has).
    """
    entries = json.loads(Path(path).read_text()) if Path(path).exists() else {}
    key = env_id.split(":")[-1]
    if key not in entries:
        raise ValueError(f"no open-loop baseline for env id {env_id!r}; searched ids: {sorted(entries)}")
    return OpenLoopPlan.from_json(entries[key]["best"])


class PlanController:
    """A plan in :func:`rd2_envs.scripted.run_episode`'s controller interface: the step counts, ``obs`` is unused."""

    def __init__(self, plan: OpenLoopPlan) -> None:
        self.plan, self._step = plan, 0

    def reset(self) -> None:
        self._step = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self._step += 1
        return self.plan.action(self._step - 1)


def rollout(env: Any, plan: OpenLoopPlan, seed: int) -> tuple[bool, float]:
    """One seeded episode of ``plan`` in ``env``: ``(success, return)``."""
    result = run_episode(env, PlanController(plan), seed=seed)
    return bool(result.get("is_success", False)), float(result["return"])


#: scores plans on episode seeds: ``(len(plans), 2)``, success rate and mean return of each
Evaluator = Callable[[Sequence[OpenLoopPlan], Sequence[int]], np.ndarray]


def _rank(scores: np.ndarray) -> np.ndarray:
    """Indices best first: success rate, then mean return."""
    return np.lexsort((-scores[:, 1], -scores[:, 0]))


def structured_constants() -> list[np.ndarray]:
    """The constant actions a person would try first: straight down, and down with each diagonal push."""
    candidates = [np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])]
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for push in (0.2, 0.5):
                for down in (-0.2, -1.0):
                    candidates.append(np.array([sx * push, sy * push, down, 0.0, 0.0, 0.0]))
    return candidates


def search_constant(
    evaluate: Evaluator,
    horizon: int,
    candidates: int = 8,
    episodes: int = 4,
    finalists: int = 3,
    final_episodes: int = 12,
    seed: int = 0,
) -> tuple[OpenLoopPlan, np.ndarray]:
    """The best constant action: ``candidates`` random ones plus :func:`structured_constants`, the best
    ``finalists`` re-scored on ``final_episodes`` episodes. Returns the plan and its final score.

    :param evaluate: scores plans on episode seeds (:class:`PlanEvaluator`).
    :param horizon: the env's episode length (one segment spans it).
    """
    rng = np.random.default_rng(seed)
    actions = [*structured_constants(), *rng.uniform(-1.0, 1.0, (candidates, 6))]
    plans = [OpenLoopPlan(np.asarray(a, dtype=np.float32)[None], horizon) for a in actions]
    first = evaluate(plans, range(episodes))
    best = [plans[i] for i in _rank(first)[:finalists]]
    final = evaluate(best, range(1000, 1000 + final_episodes))
    winner = int(_rank(final)[0])
    return best[winner], final[winner]


def search_sequence(
    evaluate: Evaluator,
    horizon: int,
    start: OpenLoopPlan,
    segments: int = 8,
    population: int = 8,
    elites: int = 3,
    iterations: int = 3,
    episodes: int = 4,
    final_episodes: int = 12,
    seed: int = 0,
) -> tuple[OpenLoopPlan, np.ndarray]:
    """The cross-entropy method over ``segments`` piecewise-constant twists, started around ``start``.

    Each iteration samples ``population`` sequences from a diagonal Gaussian (clipped to the action box), scores
    them on the same ``episodes`` seeds, and refits the Gaussian to the ``elites`` best. The best sequence seen is
    re-scored on ``final_episodes`` fresh episodes. Returns the plan and its final score.
    """
    rng = np.random.default_rng(seed)
    segment_steps = max(1, math.ceil(horizon / segments))
    mean = np.repeat(start.actions[:1], segments, axis=0).astype(np.float64)
    std = np.full_like(mean, 0.6)
    best_plan, best_score = OpenLoopPlan(mean.astype(np.float32), segment_steps), np.array([-1.0, -math.inf])
    for iteration in range(iterations):
        samples = np.clip(rng.normal(mean, std, (population, *mean.shape)), -1.0, 1.0)
        samples[0] = mean  # the current mean is always a candidate
        plans = [OpenLoopPlan(s.astype(np.float32), segment_steps) for s in samples]
        scores = evaluate(plans, range(100 * (iteration + 1), 100 * (iteration + 1) + episodes))
        order = _rank(scores)
        if tuple(scores[order[0]]) > tuple(best_score):
            best_plan, best_score = plans[order[0]], scores[order[0]]
        elite = samples[order[:elites]]
        mean, std = elite.mean(axis=0), np.maximum(elite.std(axis=0), 0.05)
    final = evaluate([best_plan], range(2000, 2000 + final_episodes))
    return best_plan, final[0]


#: a worker's envs, kept between chunks: building one costs more than a rollout
_ENVS: dict[str, Any] = {}


def _evaluate_chunk(args: tuple[str, dict[str, Any], list[dict[str, Any]], list[int]]) -> list[tuple[float, float]]:
    """``(success rate, mean return)`` of each plan over the seeds, in this process's env for the id and kwargs."""
    import gymnasium as gym

    import rd2_envs  # noqa: F401  (registers the ids)

    env_id, env_kwargs, plans, seeds = args
    key = json.dumps([env_id, env_kwargs], sort_keys=True)
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **env_kwargs)
    env = _ENVS[key]
    results = []
    for data in plans:
        plan = OpenLoopPlan.from_json(data)
        outcomes = [rollout(env, plan, s) for s in seeds]
        results.append((float(np.mean([o[0] for o in outcomes])), float(np.mean([o[1] for o in outcomes]))))
    return results


class PlanEvaluator:
    """An :data:`Evaluator` that rolls plans out in ``env_id``, split over ``jobs`` worker processes that live
    as long as it does (use it as a context manager, or call :meth:`close`).

    :param env_id: a registered environment id.
    :param env_kwargs: keyword arguments of ``gym.make``.
    :param jobs: worker processes (1: roll out in this process).
    """

    def __init__(self, env_id: str, env_kwargs: dict[str, Any] | None = None, jobs: int = 1) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.env_id, self.env_kwargs, self.jobs = env_id, dict(env_kwargs or {}), jobs
        self._pool: Any = None
        if jobs > 1:
            import multiprocessing

            self._pool = multiprocessing.get_context("spawn").Pool(jobs)

    def __call__(self, plans: Sequence[OpenLoopPlan], seeds: Sequence[int]) -> np.ndarray:
        data, seeds = [p.to_json() for p in plans], list(seeds)
        if self._pool is None:
            return np.array(_evaluate_chunk((self.env_id, self.env_kwargs, data, seeds))).reshape(-1, 2)
        # one chunk per (plan, half of the seeds): both workers stay busy even for a single plan
        halves = [seeds[i :: self.jobs] for i in range(self.jobs)]
        chunks = [(self.env_id, self.env_kwargs, [d], h) for d in data for h in halves if h]
        parts = self._pool.map(_evaluate_chunk, chunks)
        weights = [len(h) for h in halves if h]
        out = np.zeros((len(plans), 2))
        for i in range(len(plans)):
            rows = np.array([parts[i * len(weights) + k][0] for k in range(len(weights))])
            out[i] = np.average(rows, axis=0, weights=weights)
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> PlanEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "BASELINES_PATH",
    "OpenLoopPlan",
    "OpenLoopPolicy",
    "PlanController",
    "PlanEvaluator",
    "best_open_loop",
    "rollout",
    "search_constant",
    "search_sequence",
    "structured_constants",
]
