"""Population Based Training (Jaderberg et al., 2017) on an Optuna study, asynchronous and fault tolerant.

The study is the population; a trial is one segment of one member, trained with fixed hyperparameters between
two ready points. Workers (``rd2 pbt worker``) lease queued segments through the storage, so they can run on
several machines against one PostgreSQL database and a shared checkpoint directory. See
:mod:`sb3_rd2.pbt.population` for the trial attributes and :mod:`sb3_rd2.pbt.space` for the mutable
hyperparameters of each algorithm.
"""

from sb3_rd2.pbt.coordinator import prepare_study, run_pbt
from sb3_rd2.pbt.population import PBTConfig
from sb3_rd2.pbt.space import SPACES, Choice, FloatRange, IntRange, explore, sample
from sb3_rd2.pbt.worker import run_worker

__all__ = [
    "SPACES",
    "Choice",
    "FloatRange",
    "IntRange",
    "PBTConfig",
    "explore",
    "prepare_study",
    "run_pbt",
    "run_worker",
    "sample",
]
