"""The zoo entry of a run: read it from an rl-zoo yml file, check it, evaluate its expressions, turn it into the
algorithm's keyword arguments.

An entry is one env id's mapping in ``zoo_configs/<algo>.yml``. Every check here raises a ``ValueError`` that names
the file, the entry and the key, before anything is built.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

#: Where the shipped zoo configs live (one yml per algorithm): ``sb3_rd2/configs`` is a link to the top-level
#: ``zoo_configs`` (rl-zoo's layout), so that a wheel carries the files as package data.
ZOO_CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"

#: rl-zoo keys that describe the run rather than the algorithm; every other key goes to the constructor.
RUN_KEYS = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "monitor_kwargs", "noise_type", "noise_std",
     "env_wrapper", "vec_env_wrapper", "frame_stack", "callback"}
)  # fmt: skip
#: The algorithms' keyword arguments that the run itself sets.
MANAGED_KEYS = frozenset({"env", "seed", "tensorboard_log", "verbose", "_init_setup_model"})
#: Environment modules whose import registers ids used by the shipped configs.
ENV_MODULES = ("rd2_envs", "sb3_rd2.envs")
#: noise_type values (rl-zoo's names) and the SB3 noises they make
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")
#: Entry keys whose string values are Python expressions (rl-zoo's convention).
EXPRESSION_KEYS = ("policy_kwargs", "replay_buffer_kwargs", "monitor_kwargs", "normalize")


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


def check_values(entry: dict[str, Any], source: str) -> None:
    """Raise a ``ValueError`` for a value that could only fail later, when the run is built.

    Python expressions (``policy_kwargs`` ...) are evaluated, wrapper classes imported, ``noise_type`` checked.
    """
    for key in EXPRESSION_KEYS:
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


def model_kwargs(hyperparams: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """The entry's values in the form the algorithm's constructor takes (rl-zoo's conventions).

    :param hyperparams: a checked entry
    :param n_actions: size of the action space (for ``noise_type``)
    """
    import numpy as np
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
    from stable_baselines3.common.utils import LinearSchedule

    kwargs = {key: value for key, value in hyperparams.items() if key not in RUN_KEYS or key == "policy"}
    for key in ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs"):
        if key in kwargs:
            kwargs[key] = eval_expression(kwargs[key])
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = LinearSchedule(float(kwargs[key][4:]), 0.0, 1.0)
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise_type = hyperparams.get("noise_type")
    if noise_type is not None:
        sigma = float(hyperparams.get("noise_std", 0.1)) * np.ones(n_actions)
        noises = dict(zip(NOISE_TYPES, (NormalActionNoise, OrnsteinUhlenbeckActionNoise), strict=True))
        kwargs["action_noise"] = noises[noise_type](mean=np.zeros(n_actions), sigma=sigma)
    return kwargs
