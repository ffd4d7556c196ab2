"""The one training entry used by ``rd2 train``, ``rd2 compare``, PBT segments and the zoo bridge.

A run is described by an algorithm name (see :mod:`sb3_rd2.algorithms`), an environment id and an rl-zoo style
hyperparameter entry (``zoo_configs/<algo>.yml``):

- :mod:`~sb3_rd2.training.entry` reads, checks and evaluates the entry;
- :mod:`~sb3_rd2.training.build` checks a whole run (:func:`prepare_run`, before anything is built, so that a
  comparison of many runs fails at once on bad input) and builds its envs and model;
- :mod:`~sb3_rd2.training.run_dir` is the run folder (:class:`RunDir`), the only module that knows its file names;
- :mod:`~sb3_rd2.training.runner` trains with periodic evaluation, atomic checkpoints and TensorBoard logs, and
  resumes from the last checkpoint when rerun (:func:`train`).
"""

from sb3_rd2.training.build import (
    RunSpec,
    build_callbacks,
    build_model,
    build_vec_env,
    check_entry,
    make_env_factory,
    prepare_run,
)
from sb3_rd2.training.entry import (
    RUN_KEYS,
    ZOO_CONFIG_DIR,
    check_env_id,
    check_hyperparams,
    class_entries,
    constructor_parameters,
    default_config_path,
    eval_expression,
    import_env_modules,
    model_kwargs,
    read_zoo_config,
)
from sb3_rd2.training.run_dir import RunDir, env_folder_name, read_evaluations, write_evaluations
from sb3_rd2.training.runner import evaluate, evaluation_seed, tensorboard_available, train

__all__ = [
    "RUN_KEYS",
    "ZOO_CONFIG_DIR",
    "RunDir",
    "RunSpec",
    "build_callbacks",
    "build_model",
    "build_vec_env",
    "check_entry",
    "check_env_id",
    "check_hyperparams",
    "class_entries",
    "constructor_parameters",
    "default_config_path",
    "env_folder_name",
    "eval_expression",
    "evaluate",
    "evaluation_seed",
    "import_env_modules",
    "make_env_factory",
    "model_kwargs",
    "prepare_run",
    "read_evaluations",
    "read_zoo_config",
    "tensorboard_available",
    "train",
    "write_evaluations",
]
