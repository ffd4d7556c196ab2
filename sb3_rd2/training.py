"""The one training entry used by ``rd2 train`` and ``rd2 compare``.

A run is described by an algorithm name (see :mod:`sb3_rd2.algorithms`), an environment id and an rl-zoo style
hyperparameter entry (``zoo_configs/<algo>.yml``). :func:`prepare_run` checks all of it (unknown algorithm,
unknown env id, unreadable config, unknown keys) before anything is built, so that a comparison of many runs fails
at once on bad input; :func:`train` then trains with periodic evaluation, writes ``evaluations.csv``, atomic
checkpoints and TensorBoard logs into the run directory, and resumes from the last checkpoint when rerun.

Run directory layout::

    run_dir/
        hyperparams.yml    the entry actually used (after overrides)
        evaluations.csv    timesteps, mean_return, std_return, success_rate, n_episodes (one row per evaluation)
        checkpoint/        the latest checkpoint (model, replay buffer, VecNormalize statistics)
        model.zip          the final model
        vecnormalize.pkl   the final normalisation statistics (when ``normalize`` is set)
        tb/                TensorBoard logs
        done.json          written last: the run is finished
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import importlib
import inspect
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from sb3_rd2.algorithms import get_algorithm

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

#: Where the shipped zoo configs live (one yml per algorithm): ``sb3_rd2/configs`` is a link to the top-level
#: ``zoo_configs`` (rl-zoo's layout), so that a wheel carries the files as package data.
ZOO_CONFIG_DIR = Path(__file__).resolve().parent / "configs"

#: rl-zoo keys that describe the run rather than the algorithm; every other key goes to the constructor.
RUN_KEYS = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "monitor_kwargs", "noise_type", "noise_std",
     "env_wrapper", "vec_env_wrapper", "frame_stack", "callback"}
)  # fmt: skip
#: The algorithms' keyword arguments that the run itself sets.
MANAGED_KEYS = frozenset({"env", "seed", "tensorboard_log", "verbose", "_init_setup_model"})
#: Environment modules whose import registers ids used by the shipped configs.
ENV_MODULES = ("rd2_envs", "sb3_rd2.envs")

CHECKPOINT_DIR = "checkpoint"
VEC_NORMALIZE_FILE = "vecnormalize.pkl"
EVAL_COLUMNS = ("timesteps", "mean_return", "std_return", "success_rate", "n_episodes")


def default_config_path(algo: str) -> Path:
    """Return the shipped zoo config of ``algo`` (``zoo_configs/<algo>.yml``)."""
    return ZOO_CONFIG_DIR / f"{algo}.yml"


def read_zoo_config(path: str | Path, env_id: str) -> dict[str, Any]:
    """Read the entry for ``env_id`` (else ``default``) from an rl-zoo yml file.

    :param path: the yml file
    :param env_id: the environment id (the entry's key)
    :raises ValueError: for a missing or unreadable file, a file that is not a mapping, or no matching entry
    """
    path = Path(path)
    try:
        entries = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read zoo config {str(path)!r}: {error}") from error
    if not isinstance(entries, dict):
        raise ValueError(f"zoo config {str(path)!r} must map env ids to hyperparameters, got {type(entries).__name__}")
    entry = entries.get(env_id, entries.get("default"))
    if entry is None:
        raise ValueError(f"zoo config {str(path)!r} has no entry for {env_id!r} and no 'default' entry")
    if not isinstance(entry, dict):
        raise ValueError(f"entry {env_id!r} of zoo config {str(path)!r} must be a mapping, got {type(entry).__name__}")
    return dict(entry)


def constructor_parameters(algo_class: type) -> set[str]:
    """Keyword arguments accepted by an algorithm's constructor (``**kwargs`` excluded)."""
    parameters = inspect.signature(algo_class).parameters
    return {
        name
        for name, parameter in parameters.items()
        if parameter.kind not in (inspect.Parameter.VAR_KEYWORD, inspect.Parameter.VAR_POSITIONAL)
    }


def check_hyperparams(algo: str, algo_class: type, hyperparams: dict[str, Any], source: str) -> None:
    """Raise a ``ValueError`` naming every key the algorithm and the run do not know.

    :param algo: the algorithm's registered name (for the message)
    :param algo_class: its class
    :param hyperparams: one zoo entry
    :param source: where the entry came from (for the message)
    """
    accepted = constructor_parameters(algo_class) - MANAGED_KEYS
    unknown = sorted(set(hyperparams) - accepted - RUN_KEYS)
    if unknown:
        hints = [f"{key!r} (did you mean {difflib.get_close_matches(key, accepted | RUN_KEYS, n=1)}?)" for key in unknown]
        raise ValueError(
            f"{source}: unknown hyperparameter(s) for {algo}: {', '.join(hints)}; "
            f"{algo} accepts {', '.join(sorted(accepted))} and the run keys {', '.join(sorted(RUN_KEYS))}"
        )
    if "policy" not in hyperparams:
        raise ValueError(f"{source}: the entry has no 'policy'")


def import_env_modules() -> None:
    """Import the modules that register this package's environment ids (those that exist)."""
    for name in ENV_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name != name:
                raise


def check_env_id(env_id: str) -> None:
    """Raise a ``ValueError`` for an id gymnasium does not know, with the closest known id."""
    import gymnasium as gym

    import_env_modules()
    if env_id not in gym.registry:
        close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
        raise ValueError(f"unknown env id {env_id!r}" + (f"; did you mean {', '.join(close)}?" if close else ""))


@dataclasses.dataclass
class RunSpec:
    """A checked run: everything :func:`train` needs, validated by :func:`prepare_run`."""

    algo: str
    env_id: str
    run_dir: Path
    hyperparams: dict[str, Any]
    seed: int
    total_timesteps: int
    eval_freq: int
    n_eval_episodes: int
    vec_env: str
    tensorboard: bool
    progress_bar: bool
    verbose: int
    device: str


def prepare_run(
    algo: str,
    env_id: str,
    run_dir: str | Path,
    config: str | Path | None = None,
    hyperparams: dict[str, Any] | None = None,
    seed: int = 0,
    total_timesteps: int | None = None,
    n_envs: int | None = None,
    eval_freq: int = 10_000,
    n_eval_episodes: int = 10,
    vec_env: str = "dummy",
    tensorboard: bool = True,
    progress_bar: bool = False,
    verbose: int = 0,
    device: str = "cpu",
) -> RunSpec:
    """Check a run's inputs and return its :class:`RunSpec`; nothing is trained or built.

    :param algo: a name of :data:`sb3_rd2.algorithms.ALGORITHMS`
    :param env_id: a gymnasium id (this package's ids are registered on import)
    :param run_dir: where the run writes its files
    :param config: an rl-zoo yml file; default ``zoo_configs/<algo>.yml``
    :param hyperparams: values that override the config entry
    :param seed: seed of the model and of the environments
    :param total_timesteps: training budget; default the entry's ``n_timesteps``
    :param n_envs: number of training envs (actors); default the entry's ``n_envs`` or 1
    :param eval_freq: evaluate (and checkpoint) every this many timesteps, summed over envs
    :param n_eval_episodes: episodes per evaluation
    :param vec_env: ``"dummy"`` or ``"subproc"`` (one process per actor)
    :param tensorboard: write TensorBoard logs to ``run_dir/tb`` (when the tensorboard package is installed)
    :param progress_bar: show SB3's progress bar
    :param verbose: verbosity of the algorithm
    :param device: torch device
    :raises ValueError: for any bad input, before anything is built
    """
    algo_class = get_algorithm(algo)
    if vec_env not in ("dummy", "subproc"):
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {vec_env!r}")
    for name, value in (("eval_freq", eval_freq), ("n_eval_episodes", n_eval_episodes)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    check_env_id(env_id)
    config_path = Path(config) if config is not None else default_config_path(algo)
    if config is None and not config_path.exists():
        raise ValueError(f"no shipped zoo config for {algo} at {config_path}; pass a config file")
    entry = read_zoo_config(config_path, env_id)
    entry.update(hyperparams or {})
    if n_envs is not None:
        entry["n_envs"] = n_envs
    check_hyperparams(algo, algo_class, entry, f"{config_path} [{env_id}]")
    check_values(entry, f"{config_path} [{env_id}]")
    budget = total_timesteps if total_timesteps is not None else entry.get("n_timesteps")
    if not isinstance(budget, (int, float)) or budget < 1:
        raise ValueError(f"total_timesteps must be a positive number (or n_timesteps in the config), got {budget!r}")
    return RunSpec(
        algo=algo,
        env_id=env_id,
        run_dir=Path(run_dir),
        hyperparams=entry,
        seed=seed,
        total_timesteps=int(budget),
        eval_freq=eval_freq,
        n_eval_episodes=n_eval_episodes,
        vec_env=vec_env,
        tensorboard=tensorboard,
        progress_bar=progress_bar,
        verbose=verbose,
        device=device,
    )


#: noise_type values (rl-zoo's names) and the SB3 noises they make
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def check_values(entry: dict[str, Any], source: str) -> None:
    """Raise a ``ValueError`` for a value that could only fail later, when the run is built.

    Python expressions (``policy_kwargs`` ...) are evaluated, wrapper classes imported, ``noise_type`` checked.
    """
    for key in ("policy_kwargs", "replay_buffer_kwargs", "monitor_kwargs", "normalize"):
        if isinstance(entry.get(key), str):
            try:
                eval_expression(entry[key])
            except Exception as error:
                raise ValueError(f"{source}: {key} {entry[key]!r} is not a valid expression: {error}") from error
    for key in ("env_wrapper", "vec_env_wrapper", "callback"):
        try:
            class_entries(entry.get(key), key)
        except ValueError as error:
            raise ValueError(f"{source}: {key}: {error}") from error
    if entry.get("noise_type") is not None and entry["noise_type"] not in NOISE_TYPES:
        raise ValueError(f"{source}: noise_type must be one of {', '.join(NOISE_TYPES)}, got {entry['noise_type']!r}")


# --- building ---------------------------------------------------------------------------------------------------


def eval_expression(value: Any) -> Any:
    """rl-zoo writes policy_kwargs and similar as Python expressions in strings (``"dict(net_arch=[64])"``)."""
    if not isinstance(value, str):
        return value
    from torch import nn

    return eval(value, {"nn": nn, "dict": dict, "list": list, "tuple": tuple})


def _class_by_name(path: str) -> Callable[..., Any]:
    module_name, _, attribute = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError, ValueError) as error:
        raise ValueError(f"cannot import {path!r}: {error}") from error


def class_entries(value: Any, key: str) -> list[tuple[Callable[..., Any], dict[str, Any]]]:
    """Import rl-zoo's class-list values (``env_wrapper``, ``callback``): a class path, a ``{path: kwargs}``
    mapping, or a list of those; returns ``(class, kwargs)`` pairs.

    :raises ValueError: for another form or a class that cannot be imported
    """
    if value is None:
        return []
    entries: list[tuple[Callable[..., Any], dict[str, Any]]] = []
    for item in value if isinstance(value, list) else [value]:
        if isinstance(item, str):
            entries.append((_class_by_name(item), {}))
        elif isinstance(item, dict) and len(item) == 1:
            (path, kwargs), *_ = item.items()
            entries.append((_class_by_name(path), dict(kwargs or {})))
        else:
            raise ValueError(f"{key} entries must be a class path or {{path: kwargs}}, got {item!r}")
    return entries


def _wrapper_chain(spec: Any, key: str = "env_wrapper") -> Callable[[gym.Env], gym.Env] | None:
    """Build rl-zoo's ``env_wrapper`` (or ``vec_env_wrapper``) value as one function applying the wrappers in order."""
    wrappers = class_entries(spec, key)
    if not wrappers:
        return None

    def wrap(env: gym.Env) -> gym.Env:
        for wrapper, kwargs in wrappers:
            env = wrapper(env, **kwargs)
        return env

    return wrap


def _normalize_kwargs(value: Any, gamma: float | None) -> dict[str, Any] | None:
    """rl-zoo's ``normalize``: ``True``, a dict of VecNormalize kwargs, or such a dict as a string."""
    if value is None or value is False:
        return None
    kwargs = {} if value is True else dict(eval_expression(value))
    if gamma is not None:
        kwargs.setdefault("gamma", gamma)
    return kwargs


def _default_monitor_kwargs(env_id: str) -> dict[str, Any]:
    # The assembly envs report ``is_success``; keeping it in the monitor files makes it plottable.
    return {"info_keywords": ("is_success",)} if env_id.startswith("rd2_envs/") else {}


def make_env_factory(env_id: str, env_kwargs: dict[str, Any], wrapper: Callable | None) -> Callable[..., gym.Env]:
    """A picklable-by-cloudpickle factory that also registers the ids inside a fresh subprocess."""

    def make(**kwargs: Any) -> gym.Env:
        import gymnasium as gym

        import_env_modules()
        env = gym.make(env_id, **{**env_kwargs, **kwargs})
        return wrapper(env) if wrapper is not None else env

    return make


def build_vec_env(spec: RunSpec, n_envs: int, seed: int, monitor_dir: str | None, eval_env: bool = False) -> VecEnv:
    """Make the (training or evaluation) VecEnv of a run with the entry's wrappers and normalisation."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecFrameStack, VecNormalize

    entry = spec.hyperparams
    factory = make_env_factory(spec.env_id, dict(entry.get("env_kwargs") or {}), _wrapper_chain(entry.get("env_wrapper")))
    monitor_kwargs = eval_expression(entry.get("monitor_kwargs")) or _default_monitor_kwargs(spec.env_id)
    vec_env_cls = SubprocVecEnv if spec.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
    env = make_vec_env(
        factory, n_envs=n_envs, seed=seed, monitor_dir=monitor_dir, vec_env_cls=vec_env_cls, monitor_kwargs=monitor_kwargs
    )
    vec_wrapper = _wrapper_chain(entry.get("vec_env_wrapper"), "vec_env_wrapper")
    if vec_wrapper is not None:
        env = vec_wrapper(env)  # type: ignore[arg-type,assignment]
    if entry.get("frame_stack"):
        env = VecFrameStack(env, n_stack=int(entry["frame_stack"]))
    normalize = _normalize_kwargs(entry.get("normalize"), entry.get("gamma"))
    if normalize is not None:
        if eval_env:  # evaluation reports true returns; statistics are copied from training by EvalCallback
            normalize.update(training=False, norm_reward=False)
        env = VecNormalize(env, **normalize)
    return env


def model_kwargs(spec: RunSpec, n_actions: int) -> dict[str, Any]:
    """The entry's values in the form the algorithm's constructor takes (rl-zoo's conventions)."""
    import numpy as np
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
    from stable_baselines3.common.utils import LinearSchedule

    kwargs = {key: value for key, value in spec.hyperparams.items() if key not in RUN_KEYS or key == "policy"}
    for key in ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs"):
        if key in kwargs:
            kwargs[key] = eval_expression(kwargs[key])
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = LinearSchedule(float(kwargs[key][4:]), 0.0, 1.0)
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise_type = spec.hyperparams.get("noise_type")
    if noise_type is not None:
        sigma = float(spec.hyperparams.get("noise_std", 0.1)) * np.ones(n_actions)
        noises = dict(zip(NOISE_TYPES, (NormalActionNoise, OrnsteinUhlenbeckActionNoise), strict=True))
        kwargs["action_noise"] = noises[noise_type](mean=np.zeros(n_actions), sigma=sigma)
    return kwargs


# --- evaluation log ---------------------------------------------------------------------------------------------


def read_evaluations(path: str | Path) -> list[dict[str, float]]:
    """Rows of an ``evaluations.csv`` as floats (``success_rate`` is NaN for envs without ``is_success``)."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as file:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(file)]


def write_evaluations(path: str | Path, rows: list[dict[str, float]]) -> None:
    """Write ``rows`` to ``path`` atomically (a resumed run rewrites the log up to its checkpoint)."""
    from sb3_rd2.common.checkpoint import atomic_write

    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=EVAL_COLUMNS)
    writer.writeheader()
    writer.writerows({**row, "timesteps": int(row["timesteps"]), "n_episodes": int(row["n_episodes"])} for row in rows)
    atomic_write(path, lambda file: file.write(text.getvalue().encode()))


def _evaluation_row(timesteps: int, returns: list[float], successes: list[bool], n_episodes: int) -> dict[str, float]:
    import numpy as np

    return {
        "timesteps": timesteps,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "success_rate": float(np.mean(successes)) if successes else float("nan"),
        "n_episodes": n_episodes,
    }


def evaluate(
    model: Any, eval_env: VecEnv, n_episodes: int, deterministic: bool = True, timesteps: int | None = None
) -> dict[str, float]:
    """Evaluate ``model`` for ``n_episodes``; recurrent models get their state threaded by SB3's ``evaluate_policy``.

    :param model: an SB3 model, or anything with ``predict(obs, state, episode_start, deterministic)``
    :param eval_env: the evaluation VecEnv (its VecNormalize statistics are synchronised from the model's env)
    :param n_episodes: number of episodes
    :param deterministic: deterministic actions
    :param timesteps: the row's ``timesteps``; default the model's ``num_timesteps``
    :return: an ``evaluations.csv`` row
    """
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import sync_envs_normalization

    if hasattr(model, "get_vec_normalize_env") and model.get_vec_normalize_env() is not None:
        sync_envs_normalization(model.get_env(), eval_env)
    successes: list[bool] = []

    def record_success(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
        if locals_["done"] and locals_["info"].get("is_success") is not None:
            successes.append(bool(locals_["info"]["is_success"]))

    returns, _ = evaluate_policy(
        model, eval_env, n_eval_episodes=n_episodes, deterministic=deterministic, return_episode_rewards=True,
        callback=record_success, warn=False,
    )  # fmt: skip
    steps = model.num_timesteps if timesteps is None else timesteps
    return _evaluation_row(steps, list(returns), successes, n_episodes)  # type: ignore[arg-type]


def _evaluation_callback_class() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    class PeriodicEvaluation(BaseCallback):
        """Every ``eval_freq`` timesteps: evaluate, append a row to ``evaluations.csv``, log ``eval/*``, checkpoint.

        Unlike SB3's ``EvalCallback`` the log survives a resume, and the checkpoint is taken at the evaluated step,
        so a resumed run continues the same curve.
        """

        def __init__(self, eval_env: VecEnv, spec: RunSpec, on_evaluated: Callable[[], None]) -> None:
            super().__init__(verbose=spec.verbose)
            self.eval_env = eval_env
            self.spec = spec
            self.on_evaluated = on_evaluated
            self.next_eval = 0

        def _on_training_start(self) -> None:
            self.next_eval = (self.num_timesteps // self.spec.eval_freq + 1) * self.spec.eval_freq

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval += self.spec.eval_freq
                row = evaluate(self.model, self.eval_env, self.spec.n_eval_episodes)
                append_evaluation(self.spec.run_dir / "evaluations.csv", row)
                self.logger.record("eval/mean_reward", row["mean_return"])
                if row["success_rate"] == row["success_rate"]:  # not NaN
                    self.logger.record("eval/success_rate", row["success_rate"])
                self.on_evaluated()
            return True

    return PeriodicEvaluation


def append_evaluation(path: Path, row: dict[str, float]) -> None:
    """Append one evaluation row (atomically rewrites the small log)."""
    write_evaluations(path, [*read_evaluations(path), row])


# --- the run ----------------------------------------------------------------------------------------------------


def tensorboard_available() -> bool:
    """Whether SB3's logger can write TensorBoard logs (it looked for ``tensorboard`` when it was imported)."""
    from stable_baselines3.common import logger

    return logger.SummaryWriter is not None


def is_finished(run_dir: str | Path) -> bool:
    """Whether the run in ``run_dir`` completed (``done.json`` is written last)."""
    return (Path(run_dir) / "done.json").exists()


def train(spec: RunSpec) -> Path:
    """Train the run described by ``spec``, resuming from its checkpoint when there is one.

    :return: the path of the final model (``run_dir/model.zip``); a finished run is not trained again
    """
    run_dir = spec.run_dir
    if is_finished(run_dir):
        return run_dir / "model.zip"
    run_dir.mkdir(parents=True, exist_ok=True)
    n_envs = int(spec.hyperparams.get("n_envs", 1))
    env = build_vec_env(spec, n_envs, spec.seed, monitor_dir=str(run_dir / "monitor"))
    eval_env = build_vec_env(spec, 1, spec.seed + 10_000, monitor_dir=None, eval_env=True)
    try:
        model, resumed = _load_or_create(spec, env)
        (run_dir / "hyperparams.yml").write_text(yaml.safe_dump(spec.hyperparams, sort_keys=True))
        evaluation = _evaluation_callback_class()(eval_env, spec, on_evaluated=lambda: save_run_checkpoint(model, run_dir))
        extra = [cls(**kwargs) for cls, kwargs in class_entries(spec.hyperparams.get("callback"), "callback")]
        remaining = spec.total_timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(
                remaining, callback=[*extra, evaluation], reset_num_timesteps=not resumed, progress_bar=spec.progress_bar,
                tb_log_name="run",
            )  # fmt: skip
        rows = read_evaluations(run_dir / "evaluations.csv")
        if not rows or rows[-1]["timesteps"] < model.num_timesteps:
            append_evaluation(run_dir / "evaluations.csv", evaluate(model, eval_env, spec.n_eval_episodes))
        _save_final(model, run_dir)
    finally:
        env.close()
        eval_env.close()
    done = {"algo": spec.algo, "env_id": spec.env_id, "seed": spec.seed, "timesteps": int(model.num_timesteps)}
    (run_dir / "done.json").write_text(json.dumps(done))
    return run_dir / "model.zip"


def _load_or_create(spec: RunSpec, env: VecEnv) -> tuple[BaseAlgorithm, bool]:
    """The checkpointed model (the evaluation log cut back to it), else a new one."""
    algo_class = get_algorithm(spec.algo)
    tensorboard_log = str(spec.run_dir / "tb") if spec.tensorboard and tensorboard_available() else None
    model = load_run_checkpoint(spec.run_dir, algo_class, env, device=spec.device)
    if model is not None:
        model.tensorboard_log = tensorboard_log
        log = spec.run_dir / "evaluations.csv"
        write_evaluations(log, [row for row in read_evaluations(log) if row["timesteps"] <= model.num_timesteps])
        return model, True
    kwargs = model_kwargs(spec, n_actions=int(env.action_space.shape[0]) if env.action_space.shape else 0)
    model = algo_class(
        env=env, seed=spec.seed, tensorboard_log=tensorboard_log, verbose=spec.verbose, device=spec.device, **kwargs
    )
    return model, False


def _save_final(model: BaseAlgorithm, run_dir: Path) -> None:
    from sb3_rd2.common.checkpoint import atomic_save

    _save_vec_normalize(model, run_dir / VEC_NORMALIZE_FILE)
    atomic_save(model, run_dir / "model.zip")


def save_run_checkpoint(model: BaseAlgorithm, run_dir: Path) -> None:
    """Write the run's checkpoint atomically: replay buffer first, then normalisation statistics, then the model.

    The model file is written last so that a checkpoint whose model exists is complete.
    """
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from sb3_rd2.common.checkpoint import MODEL_FILE, REPLAY_BUFFER_FILE, atomic_save, atomic_save_replay_buffer

    directory = run_dir / CHECKPOINT_DIR
    if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
        atomic_save_replay_buffer(model, directory / REPLAY_BUFFER_FILE)
    _save_vec_normalize(model, directory / VEC_NORMALIZE_FILE)
    atomic_save(model, directory / MODEL_FILE)


def load_run_checkpoint(run_dir: Path, algo_class: type[BaseAlgorithm], env: VecEnv, device: str) -> BaseAlgorithm | None:
    """The run's checkpointed model attached to ``env`` (with its replay buffer and normalisation), or ``None``.

    :raises ValueError: for a checkpoint that exists but cannot be loaded
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_rd2.common.checkpoint import MODEL_FILE, resume_from

    directory = run_dir / CHECKPOINT_DIR
    if not (directory / MODEL_FILE).exists():
        return None
    if isinstance(env, VecNormalize) and (directory / VEC_NORMALIZE_FILE).exists():
        saved = VecNormalize.load(str(directory / VEC_NORMALIZE_FILE), env.venv)
        env.obs_rms, env.ret_rms = saved.obs_rms, saved.ret_rms
    return resume_from(algo_class, directory, env=env, device=device)


def _save_vec_normalize(model: BaseAlgorithm, path: Path) -> None:
    import pickle

    from sb3_rd2.common.checkpoint import atomic_write

    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:  # VecNormalize.save pickles the wrapper the same way
        atomic_write(path, lambda file: pickle.dump(vec_normalize, file))
