"""The one builder of a run: :func:`prepare_run` checks everything, :func:`build_vec_env` and :func:`build_model`
make the environments and the model from the checked zoo entry.

``rd2 train``, ``rd2 compare``, PBT segments and the zoo configs' tests all build through these functions, so a
run's wrappers, normalisation, monitor keywords, noise and callbacks are the entry's wherever it runs.
"""

from __future__ import annotations

import dataclasses
import inspect
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.common.validation import check_int
from sb3_rd2.training.entry import (
    check_env_id,
    check_hyperparams,
    check_values,
    class_entries,
    default_config_path,
    eval_expression,
    import_env_modules,
    model_kwargs,
    read_zoo_config,
)

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv

#: ``vec_env`` values: all actors in this process, or one process per actor
VEC_ENVS = ("dummy", "subproc")


@dataclasses.dataclass
class RunSpec:
    """A checked run: everything :func:`sb3_rd2.training.train` needs, validated by :func:`prepare_run`."""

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
    #: the name of the run in a comparison (an ablation's variant); default the algorithm's
    variant: str = ""
    #: a saved model the run starts from instead of a new one (rl-zoo's ``--trained-agent``)
    trained_agent: Path | None = None

    @property
    def label(self) -> str:
        """The run's name in a comparison: its variant, else its algorithm."""
        return self.variant or self.algo

    @property
    def n_envs(self) -> int:
        """The number of training envs (actors): the entry's ``n_envs``, 1 when it gives none."""
        return int(self.hyperparams.get("n_envs", 1))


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
    trained_agent: str | Path | None = None,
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
    :param tensorboard: write TensorBoard logs to the run's ``tb`` folder (when the tensorboard package is installed)
    :param progress_bar: show SB3's progress bar
    :param verbose: verbosity of the algorithm
    :param device: torch device
    :param trained_agent: a model saved by this algorithm (a run's ``model.zip``, a checkpoint, a shipped policy)
        to continue training on this env, e.g. on the next level: its networks carry over (``policy`` and
        ``policy_kwargs`` are the saved model's), and as in rl-zoo the config gives the other hyperparameters, the
        env, its wrappers, callbacks and the budget, counted from 0 (so ``learning_starts`` random steps come first
        again). A ``replay_buffer.pkl`` beside it is loaded too where the config keeps its layout, and its
        ``VecNormalize`` statistics go on.
    :raises ValueError: for any bad input, before anything is built
    """
    from sb3_rd2.common.checkpoint import check_model_archive

    algo_class = get_algorithm(algo)
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {', '.join(VEC_ENVS)}, got {vec_env!r}")
    check_int("eval_freq", eval_freq, 1)
    check_int("n_eval_episodes", n_eval_episodes, 1)
    if n_envs is not None:
        check_int("n_envs", n_envs, 1)
    check_env_id(env_id)
    config_path = Path(config) if config is not None else default_config_path(algo)
    if config is None and not config_path.exists():
        raise ValueError(f"no shipped zoo config for {algo} at {config_path}; pass a config file")
    entry = read_zoo_config(config_path, env_id)
    entry.update(hyperparams or {})
    if n_envs is not None:
        entry["n_envs"] = n_envs
    source = f"{config_path} [{env_id}]"
    check_entry(algo, algo_class, entry, source)
    budget = total_timesteps if total_timesteps is not None else entry.get("n_timesteps")
    if isinstance(budget, bool) or not isinstance(budget, (int, float)) or budget < 1:
        raise ValueError(f"total_timesteps must be a positive number (or n_timesteps in the config), got {budget!r}")
    entry["n_timesteps"] = int(budget)  # the run's hyperparams.yml records the budget it trains for
    if trained_agent is not None:
        try:
            trained_agent = check_model_archive(trained_agent)
        except ValueError as error:
            raise ValueError(f"trained_agent: {error}") from None
        check_trained_agent_normalization(trained_agent, entry.get("normalize"), source)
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
        trained_agent=None if trained_agent is None else Path(trained_agent),
    )


def check_entry(algo: str, algo_class: type, entry: dict[str, Any], source: str) -> None:
    """Every check of a zoo entry: its keys, its values, ``n_envs`` and the keys of ``policy_kwargs``.

    :raises ValueError: naming ``source`` and the key
    """
    check_hyperparams(algo, algo_class, entry, source)
    check_values(entry, source)
    check_int(f"{source}: n_envs", entry.get("n_envs", 1))
    check_policy_kwargs(algo_class, entry, source)


def check_policy_kwargs(algo_class: Any, entry: dict[str, Any], source: str) -> None:
    """Raise a ``ValueError`` for a ``policy_kwargs`` key the entry's policy does not take (a typo would otherwise
    surface as a ``TypeError`` from inside the model's constructor)."""
    import difflib

    policy_kwargs = eval_expression(entry.get("policy_kwargs")) or {}
    if not isinstance(policy_kwargs, dict):
        raise ValueError(f"{source}: policy_kwargs must be a dict, got {type(policy_kwargs).__name__}")
    policy = entry.get("policy")
    policy_class = getattr(algo_class, "policy_aliases", {}).get(policy, policy)
    if not inspect.isclass(policy_class):
        aliases = ", ".join(sorted(getattr(algo_class, "policy_aliases", {})))
        raise ValueError(f"{source}: policy {policy!r} is not a policy of {algo_class.__name__}; known: {aliases}")
    accepted = policy_parameters(policy_class)
    if accepted is None:
        return
    accepted -= {"observation_space", "action_space", "lr_schedule"}
    unknown = sorted(set(policy_kwargs) - accepted)
    if unknown:
        hints = [f"{key!r} (did you mean {difflib.get_close_matches(key, accepted, n=1)}?)" for key in unknown]
        raise ValueError(
            f"{source}: policy_kwargs has key(s) {policy_class.__name__} does not take: {', '.join(hints)}; "
            f"it takes {', '.join(sorted(accepted))}"
        )


def policy_parameters(policy_class: type) -> set[str] | None:
    """The keyword parameters a policy class takes, following ``**kwargs`` into its bases' constructors (a subclass
    that adds a parameter and passes the rest on); ``None`` when the chain ends open (``**kwargs`` all the way)."""
    accepted: set[str] = set()
    for klass in inspect.getmro(policy_class):
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        parameters = inspect.signature(init).parameters
        named = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
        accepted |= {name for name, parameter in parameters.items() if parameter.kind not in named} - {"self"}
        if not any(parameter.kind == inspect.Parameter.VAR_KEYWORD for parameter in parameters.values()):
            return accepted
    return None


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


def build_vec_env(
    spec: RunSpec,
    n_envs: int,
    seed: int,
    monitor_dir: str | Path | None,
    eval_env: bool = False,
    append_monitor: bool = False,
) -> VecEnv:
    """Make the (training or evaluation) VecEnv of a run with the entry's wrappers and normalisation.

    :param spec: the run
    :param n_envs: number of envs
    :param seed: seed of the first env (the others get ``seed + i``)
    :param monitor_dir: folder of the Monitor files, or ``None``
    :param eval_env: an evaluation env: VecNormalize neither updates its statistics nor scales rewards
    :param append_monitor: append to existing Monitor files (a resumed run) instead of overwriting them
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecFrameStack, VecNormalize

    entry = spec.hyperparams
    factory = make_env_factory(spec.env_id, dict(entry.get("env_kwargs") or {}), _wrapper_chain(entry.get("env_wrapper")))
    monitor_kwargs = dict(eval_expression(entry.get("monitor_kwargs")) or _default_monitor_kwargs(spec.env_id))
    if append_monitor and monitor_dir is not None:
        monitor_kwargs["override_existing"] = False
    vec_env_cls = SubprocVecEnv if spec.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
    env = make_vec_env(
        factory, n_envs=n_envs, seed=seed, monitor_dir=None if monitor_dir is None else str(monitor_dir),
        vec_env_cls=vec_env_cls, monitor_kwargs=monitor_kwargs,
    )  # fmt: skip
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


def build_model(spec: RunSpec, env: VecEnv, seed: int | None = None, tensorboard_log: str | None = None) -> BaseAlgorithm:
    """A new model of the run's algorithm on ``env`` with the entry's hyperparameters.

    :param spec: the run
    :param env: its training env (from :func:`build_vec_env`)
    :param seed: the model's seed; default the run's
    :param tensorboard_log: TensorBoard folder, or ``None``
    :raises ValueError: when the algorithm cannot be built on this env (an action space it does not support, or a
        value its constructor rejects)
    """
    algo_class = get_algorithm(spec.algo)
    kwargs = model_kwargs(spec.hyperparams, n_actions=int(env.action_space.shape[0]) if env.action_space.shape else 0)
    try:
        return algo_class(
            env=env, seed=spec.seed if seed is None else seed, tensorboard_log=tensorboard_log, verbose=spec.verbose,
            device=spec.device, **kwargs,
        )  # fmt: skip
    except (AssertionError, TypeError) as error:  # SB3 asserts the spaces it supports; RD2 raises a TypeError
        raise ValueError(f"{spec.algo} cannot train on {spec.env_id}: {error}") from error


def check_trained_agent_normalization(trained_agent: Path, normalize: Any, source: str) -> None:
    """A trained agent sees the observations it learned on: normalised ones only where it saved statistics.

    :raises ValueError: naming ``normalize`` when the run's entry and the agent disagree
    """
    from sb3_rd2.training.run_dir import vec_normalize_file

    statistics = vec_normalize_file(trained_agent)
    if statistics is not None and not normalize:
        raise ValueError(
            f"trained_agent {str(trained_agent)!r} was trained on normalised observations ({statistics.name} beside "
            f"it), but {source} has no 'normalize'; set normalize to continue it"
        )
    if statistics is None and normalize:
        raise ValueError(
            f"trained_agent {str(trained_agent)!r} has no VecNormalize statistics beside it, but {source} sets "
            f"normalize={normalize!r}; remove normalize to continue it on raw observations"
        )


def load_trained_agent(spec: RunSpec, env: VecEnv, tensorboard_log: str | None = None) -> BaseAlgorithm:
    """The run's ``trained_agent`` on ``env``, ready to train from step 0 with the run's seed.

    As rl-zoo's ``--trained-agent``: the saved networks go on (``policy`` and ``policy_kwargs`` are the saved
    model's), and the entry's other hyperparameters apply, so a continued agent can train with a smaller learning
    rate or another ``learning_starts``. Its replay buffer comes along when a ``replay_buffer.pkl`` lies beside it
    and the entry keeps its layout (see :func:`~sb3_rd2.common.checkpoint.load_matching_replay_buffer`), its
    ``VecNormalize`` statistics when ``env`` normalises.

    :raises ValueError: for a model that does not load as the run's algorithm on ``env`` (other spaces)
    """
    from sb3_rd2.common.checkpoint import REPLAY_BUFFER_FILE, load_matching_replay_buffer
    from sb3_rd2.training.run_dir import load_model_checkpoint

    assert spec.trained_agent is not None
    algo_class = get_algorithm(spec.algo)
    n_actions = int(env.action_space.shape[0]) if env.action_space.shape else 0
    settings = model_kwargs(spec.hyperparams, n_actions=n_actions)
    for network_key in ("policy", "policy_kwargs"):
        settings.pop(network_key, None)
    try:
        model = load_model_checkpoint(spec.trained_agent, algo_class, env, device=spec.device, **settings)
    except (AssertionError, TypeError, ValueError) as error:  # SB3 raises ValueError for other spaces
        raise ValueError(f"trained_agent cannot continue as {spec.algo} on {spec.env_id}: {error}") from error
    buffer = spec.trained_agent.with_name(REPLAY_BUFFER_FILE)
    if hasattr(model, "replay_buffer"):
        # measured: the L3 peg policies continued on L4 from an empty buffer fell from 0.53 to 0.03 in 75 000
        # steps, and held with their buffer (benchmarks/RESULTS.md, "PegInHole-L4 from the L3 policies")
        risk = "and an off-policy agent continued so can lose what it learned"
        if not buffer.is_file():
            warnings.warn(
                f"trained_agent {str(spec.trained_agent)!r} has no {REPLAY_BUFFER_FILE} beside it: its replay starts "
                f"empty, {risk}; continue a run's checkpoint/model.zip to keep its buffer",
                stacklevel=2,
            )
        elif mismatched := load_matching_replay_buffer(model, buffer, settings):  # type: ignore[arg-type]
            warnings.warn(
                f"the {REPLAY_BUFFER_FILE} beside trained_agent {str(spec.trained_agent)!r} was filled with other "
                f"{', '.join(mismatched)} than the run's: its replay starts empty, {risk}; keep "
                f"{', '.join(mismatched)} as the trained agent's to keep its buffer",
                stacklevel=2,
            )
    model.num_timesteps = 0  # the run's budget and curve count from the start of this run
    model.set_random_seed(spec.seed)
    model.tensorboard_log = tensorboard_log
    model.verbose = spec.verbose
    return model


def build_callbacks(spec: RunSpec) -> list[BaseCallback]:
    """The entry's ``callback`` classes, instantiated (one set per ``learn`` call)."""
    return [cls(**kwargs) for cls, kwargs in class_entries(spec.hyperparams.get("callback"), "callback")]
