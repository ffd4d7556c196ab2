"""The hyperparameter ranges of the package: what Population Based Training mutates and explores, and what the
rl-zoo samplers search (``rd2 zoo train --optimize``).

:data:`SPACES` holds the mutable hyperparameters per algorithm for PBT; :data:`SEARCH_SPACES` the zoo's Optuna
search spaces, with the same :class:`Dimension` types and ``suggest``. The names are the algorithms' constructor
arguments, except :data:`PBT_KEYS`, which PBT itself uses, and ``one_minus_gamma`` (``gamma`` searched on a log
scale, as rl_zoo3 does; :func:`sb3_rd2.zoo.convert_params`).

RD2's entries follow the paper's appendix (table "hyper-parameters fine-tuned in RD2 using PBT"):

=============================  =================================  ==========================================
paper                          ``rd2_paper`` (as published)       ``rd2`` (default, CPU budgets ~1e5 steps)
=============================  =================================  ==========================================
number of batches              ``gradient_steps`` 20..120          ``gradient_steps`` 1..6 (paper / 20)
sequence length                ``sequence_length`` 16/32/64/128    ``sequence_length`` 8/16/32/64 (paper / 2)
target network update freq.    ``target_update_interval`` 25k..100k ``target_update_interval`` 250..1000 (/ 100)
n-step                         ``n_step`` 3..8                     ``n_step`` 2..6 (kept below the shortest m)
minimal iteration time         ``iteration_steps`` 3000..6000      ``iteration_steps`` 300..600
=============================  =================================  ==========================================

``rd2_soft_targets`` is the ``rd2`` space without the target update: the zoo entry's soft updates (``tau``) stay,
as independent seeds of the same entry train them, so that a population and the seeds differ in the mutation alone.

The paper trained for about 10^7 steps on 8 GPU learners; the ``rd2`` scale keeps the ratios (updates per
step, target updates per run, windows per episode of a few hundred steps) for runs of about 10^5 steps on a
CPU. "Minimal iteration time" (30..60 s, Ray's ``min_iter_time_s``) sets how long a member trains between two
ready points; steps replace seconds here, at a nominal 100 environment steps per second, so that members on a
shared, noisy machine are compared after the same amount of experience.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

#: Hyperparameters that PBT consumes itself rather than passing to the algorithm.
PBT_KEYS = frozenset({"iteration_steps"})

#: The perturbation factors of Jaderberg et al. (2017), used by the paper.
PERTURB_FACTORS = (0.8, 1.2)


class Dimension(Protocol):
    """One mutable hyperparameter: how to sample it, perturb it and declare it to Optuna."""

    def sample(self, rng: np.random.Generator) -> Any: ...

    def perturb(self, value: Any, rng: np.random.Generator) -> Any: ...

    def suggest(self, trial: Any, name: str) -> Any: ...


@dataclasses.dataclass(frozen=True)
class IntRange:
    """An integer in ``[low, high]``; perturbed by x0.8 / x1.2, rounded, clipped to the bounds.

    :param low: smallest value
    :param high: largest value
    :param log: sample on a log scale
    """

    low: int
    high: int
    log: bool = False

    def __post_init__(self) -> None:
        if self.low > self.high or (self.log and self.low < 1):
            raise ValueError(f"IntRange needs low <= high (and low >= 1 on a log scale), got {self.low}..{self.high}")

    def sample(self, rng: np.random.Generator) -> int:
        if self.log:
            return int(np.clip(round(math.exp(rng.uniform(math.log(self.low), math.log(self.high)))), self.low, self.high))
        return int(rng.integers(self.low, self.high + 1))

    def perturb(self, value: int, rng: np.random.Generator) -> int:
        factor = rng.choice(PERTURB_FACTORS)
        moved = round(value * factor)
        if moved == value:  # 1 and 2 round back to themselves: a step of one in the factor's direction
            moved = value + (1 if factor > 1 else -1)
        return int(np.clip(moved, self.low, self.high))

    def suggest(self, trial: Any, name: str) -> int:
        """Declare the value to an Optuna trial (an enqueued trial returns its fixed value)."""
        return trial.suggest_int(name, self.low, self.high, log=self.log)


@dataclasses.dataclass(frozen=True)
class FloatRange:
    """A float in ``[low, high]``; perturbed by x0.8 / x1.2, clipped to the bounds.

    :param low: smallest value
    :param high: largest value
    :param log: sample on a log scale (learning rates)
    """

    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        if self.low > self.high or (self.log and self.low <= 0):
            raise ValueError(f"FloatRange needs low <= high (and low > 0 on a log scale), got {self.low}..{self.high}")

    def sample(self, rng: np.random.Generator) -> float:
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))

    def perturb(self, value: float, rng: np.random.Generator) -> float:
        return float(np.clip(value * rng.choice(PERTURB_FACTORS), self.low, self.high))

    def suggest(self, trial: Any, name: str) -> float:
        """Declare the value to an Optuna trial (an enqueued trial returns its fixed value)."""
        return trial.suggest_float(name, self.low, self.high, log=self.log)


@dataclasses.dataclass(frozen=True)
class Choice:
    """One of an ordered list of values; perturbed by moving to a neighbour in the list.

    At either end the only neighbour is taken, so a perturbation always changes the value (with two or more
    values).

    :param values: the ordered choices
    """

    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        if len(self.values) < 1 or len(set(self.values)) != len(self.values):
            raise ValueError(f"Choice needs distinct values, got {self.values}")

    def sample(self, rng: np.random.Generator) -> Any:
        return self.values[int(rng.integers(len(self.values)))]

    def perturb(self, value: Any, rng: np.random.Generator) -> Any:
        if len(self.values) == 1:
            return self.values[0]
        index = self.values.index(value)
        step = int(rng.choice((-1, 1)))
        if not 0 <= index + step < len(self.values):
            step = -step
        return self.values[index + step]

    def suggest(self, trial: Any, name: str) -> Any:
        """Declare the value to an Optuna trial (an enqueued trial returns its fixed value)."""
        return trial.suggest_categorical(name, list(self.values))


Space = Mapping[str, Dimension]

_RD2_PAPER: dict[str, Dimension] = {
    "gradient_steps": IntRange(20, 120),
    "sequence_length": Choice((16, 32, 64, 128)),
    "target_update_interval": Choice((25_000, 50_000, 75_000, 100_000)),
    "n_step": IntRange(3, 8),
    "iteration_steps": Choice((3000, 4000, 5000, 6000)),
}

_RD2: dict[str, Dimension] = {
    "gradient_steps": IntRange(1, 6),
    "sequence_length": Choice((8, 16, 32, 64)),
    "target_update_interval": Choice((250, 500, 750, 1000)),
    "n_step": IntRange(2, 6),
    "iteration_steps": Choice((300, 400, 500, 600)),
}

#: The mutable hyperparameters per space name; a space named like an algorithm is that algorithm's default.
SPACES: dict[str, Space] = {
    "rd2": _RD2,
    "rd2_paper": _RD2_PAPER,
    "rd2_soft_targets": {key: value for key, value in _RD2.items() if key != "target_update_interval"},
    # Ape-X DDPG is RD2 without recurrence: the same knobs, no sequence length.
    "apex_ddpg": {key: value for key, value in _RD2.items() if key != "sequence_length"},
    "ddpg": {
        "learning_rate": FloatRange(1e-4, 3e-3, log=True),
        "tau": FloatRange(1e-3, 5e-2, log=True),
        "batch_size": Choice((32, 64, 128, 256)),
        "gradient_steps": IntRange(1, 3),
    },
    "ppo_lstm": {
        "learning_rate": FloatRange(1e-4, 3e-3, log=True),
        "ent_coef": FloatRange(0.0, 0.01),
        "gae_lambda": Choice((0.9, 0.95, 0.98, 0.99)),
        "clip_range": Choice((0.1, 0.2, 0.3)),
        "n_epochs": IntRange(3, 10),
    },
}


_OFF_POLICY_SEARCH: dict[str, Dimension] = {
    "learning_rate": FloatRange(1e-5, 1e-3, log=True),
    "one_minus_gamma": FloatRange(1e-3, 0.05, log=True),
    "train_freq": IntRange(1, 8),
    "tau": FloatRange(1e-3, 0.05, log=True),
    "n_step": IntRange(3, 8),  # the paper's appendix
}

#: The rl-zoo hyperparameter search spaces (``sb3_rd2.zoo``'s samplers): the off-policy part RD2 and Ape-X DDPG
#: share, plus RD2's sequence lengths (the paper's) and batch sizes in windows, and Ape-X's in transitions.
SEARCH_SPACES: dict[str, Space] = {
    "rd2": {
        **_OFF_POLICY_SEARCH,
        "sequence_length": Choice((16, 32, 64, 128)),
        "batch_size": Choice((16, 32, 64, 128)),
    },
    "apex_ddpg": {**_OFF_POLICY_SEARCH, "batch_size": Choice((64, 128, 256, 512))},
}


#: Fixed keyword arguments a space relies on (``--algo-kwargs`` overrides them). RD2 and Ape-X DDPG count
#: ``target_update_interval`` in gradient steps; the paper's interval means hard target copies, so ``tau = 1``.
SPACE_DEFAULTS: dict[str, dict[str, Any]] = {
    "rd2": {"tau": 1.0},
    "rd2_paper": {"tau": 1.0},
    "apex_ddpg": {"tau": 1.0},
}


def get_space(name: str) -> Space:
    """Return the space registered under ``name``.

    :param name: one of :data:`SPACES`
    :raises ValueError: for an unknown name
    """
    try:
        return SPACES[name]
    except KeyError:
        raise ValueError(f"unknown hyperparameter space {name!r}; known spaces: {', '.join(sorted(SPACES))}") from None


def sample(space: Space, rng: np.random.Generator) -> dict[str, Any]:
    """Draw every hyperparameter of ``space`` from its original distribution (the initial population)."""
    return {name: dimension.sample(rng) for name, dimension in space.items()}


def explore(
    params: Mapping[str, Any], space: Space, rng: np.random.Generator, resample_probability: float = 0.25
) -> dict[str, Any]:
    """Jaderberg et al.'s *explore* step: perturb each hyperparameter, or resample it with some probability.

    Each value independently is resampled from its original distribution with probability
    ``resample_probability``, otherwise perturbed (x0.8 / x1.2 for numbers, a neighbour for choices), always
    within its bounds.

    :param params: the hyperparameters copied from the better member
    :param space: their dimensions
    :param rng: the random generator (seed it for a reproducible decision)
    :param resample_probability: probability of resampling instead of perturbing, in [0, 1]
    :return: the new hyperparameters (same keys)
    """
    if not 0.0 <= resample_probability <= 1.0:
        raise ValueError(f"resample_probability must be in [0, 1], got {resample_probability}")
    missing = sorted(set(space) - set(params))
    if missing:
        raise ValueError(f"params lack the hyperparameter(s) {', '.join(missing)} of the space")
    explored = dict(params)
    for name, dimension in space.items():
        if rng.random() < resample_probability:
            explored[name] = dimension.sample(rng)
        else:
            explored[name] = dimension.perturb(params[name], rng)
    return explored
