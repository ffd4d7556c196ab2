"""rl-baselines3-zoo with this package's algorithms: ``python -m sb3_rd2.zoo train|enjoy|plot_train|... ARGS``.

rl_zoo3 has no plugin hook; its maintainers point users to registering new algorithms into ``rl_zoo3.utils.ALGOS``
and the Optuna samplers of ``rl_zoo3.hyperparams_opt``. :func:`register` does that for ``rd2`` and ``apex_ddpg``
(the names of :mod:`sb3_rd2.algorithms`) and imports this package's environments, then the zoo's own scripts run
unchanged, ``--optimize --storage URL`` included::

    python -m sb3_rd2.zoo train --algo rd2 --env rd2_envs/PegInHole-L1-v0 -f logs
    python -m sb3_rd2.zoo enjoy --algo rd2 --env rd2_envs/PegInHole-L1-v0 -f logs --no-render
    python -m sb3_rd2.zoo plot_train --algo rd2 --env rd2_envs/PegInHole-L1-v0 -f logs -y success

``rd2 zoo ...`` is the same command. Without ``-conf``, ``train`` reads this package's own config of ``rd2`` and
``apex_ddpg`` (``zoo_configs/<algo>.yml``, shipped inside the package) instead of rl_zoo3's, which has none.
rl_zoo3 names log folders after the env id with ``/`` replaced by ``-`` (``logs/rd2/rd2_envs-PegInHole-L1-v0_1``);
the plot scripts here take either form of the id, and on a machine without a display they save their figures as
PNG files (named on the terminal) where rl_zoo3 would show them.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.training import check_entry, check_env_id, default_config_path, import_env_modules, read_zoo_config

if TYPE_CHECKING:
    import optuna

#: The algorithms this package adds to the zoo (RecurrentPPO and DDPG are in rl_zoo3 already).
ZOO_ALGOS = ("rd2", "apex_ddpg")
#: The zoo's scripts, run by name.
SCRIPTS = ("train", "enjoy", "plot_train", "plot_from_file", "all_plots")


def convert_params(params: dict[str, Any]) -> dict[str, Any]:
    """Turn sampled values (a trial's ``params``) into constructor keyword arguments.

    ``gamma`` is searched as ``one_minus_gamma`` on a log scale (as in rl_zoo3); one gradient step per collected
    transition (``gradient_steps = train_freq``) keeps the replay ratio of the defaults.
    """
    hyperparams = dict(params)
    if "one_minus_gamma" in hyperparams:
        hyperparams["gamma"] = 1.0 - hyperparams.pop("one_minus_gamma")
    if "train_freq" in hyperparams:
        hyperparams["gradient_steps"] = hyperparams["train_freq"]
    return hyperparams


def suggest_space(trial: optuna.Trial, algo: str) -> dict[str, Any]:
    """The trial's values for ``algo``'s search space (:data:`sb3_rd2.pbt.space.SEARCH_SPACES`) as keyword arguments."""
    from sb3_rd2.pbt.space import SEARCH_SPACES

    return convert_params({name: dimension.suggest(trial, name) for name, dimension in SEARCH_SPACES[algo].items()})


def sample_rd2_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sampler for RD2 (rl_zoo3's signature): the off-policy space plus the paper's sequence lengths and batch
    sizes in sequences.

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused: exploration is per actor)
    :param n_envs: number of actors (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    """
    return suggest_space(trial, "rd2")


def sample_apex_ddpg_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Sampler for Ape-X DDPG (rl_zoo3's signature): the off-policy space plus the batch size in transitions.

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused: exploration is per actor)
    :param n_envs: number of actors (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    """
    return suggest_space(trial, "apex_ddpg")


SAMPLERS: dict[str, Callable[..., dict[str, Any]]] = {"rd2": sample_rd2_params, "apex_ddpg": sample_apex_ddpg_params}


def register() -> list[str]:
    """Register this package's algorithms, samplers and environments with rl_zoo3 (idempotent).

    rl_zoo3's own environments (its ``*NoVel`` ids) are imported first, so that ids both define are rl_zoo3's.

    :return: the algorithm names added
    """
    import rl_zoo3.hyperparams_opt as zoo_opt
    import rl_zoo3.import_envs  # noqa: F401
    import rl_zoo3.utils as zoo_utils

    import_env_modules()
    for name in ZOO_ALGOS:
        zoo_utils.ALGOS[name] = get_algorithm(name)
        zoo_opt.HYPERPARAMS_SAMPLER[name] = SAMPLERS[name]
        zoo_opt.HYPERPARAMS_CONVERTER[name] = convert_params  # type: ignore[assignment]
    return list(ZOO_ALGOS)


def _train_parser() -> Any:
    import argparse

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("-conf", "--conf-file", default=None)
    parser.add_argument("-n", "--n-timesteps", type=int, default=None)
    return parser


def train_arguments(arguments: Sequence[str]) -> list[str]:
    """Check ``--algo``, ``--env``, ``-n`` and the yml ``-conf`` entry of a zoo ``train`` before rl_zoo3 builds
    anything; return the arguments with this package's own config added for ``rd2`` and ``apex_ddpg`` when ``-conf``
    is not given.

    :raises ValueError: for an unknown algorithm or env id, a budget below 1, an unreadable config, or an entry
        that ``rd2 train`` would reject
    """
    import rl_zoo3.utils as zoo_utils

    register()  # the plugin algorithms are known to rl_zoo3 however this is called
    arguments = list(arguments)
    known, _ = _train_parser().parse_known_args(arguments)
    if known.algo not in zoo_utils.ALGOS:
        raise ValueError(f"unknown algorithm {known.algo!r}; rl_zoo3 knows {', '.join(sorted(zoo_utils.ALGOS))}")
    if known.n_timesteps is not None and known.n_timesteps < 1:
        raise ValueError(f"-n/--n-timesteps must be a positive number of steps, got {known.n_timesteps}")
    check_env_id(known.env)
    if known.conf_file is None and known.algo in ZOO_ALGOS:
        known.conf_file = str(default_config_path(known.algo))
        arguments += ["-conf", known.conf_file]
    if known.conf_file is not None and known.conf_file.endswith((".yml", ".yaml")):
        entry = read_zoo_config(known.conf_file, known.env)
        check_entry(known.algo, zoo_utils.ALGOS[known.algo], entry, f"{known.conf_file} [{known.env}]")
    return arguments


def _plot_arguments(arguments: Sequence[str]) -> list[str]:
    """rl_zoo3's plot scripts match log folders by name, where ``/`` of an env id is ``-``: take either form."""
    result, in_envs = [], False
    for argument in arguments:
        if argument in ("-e", "--env"):
            in_envs = True
        elif argument.startswith("-"):
            in_envs = False
        elif in_envs:
            argument = argument.replace("/", "-")
        result.append(argument)
    return result


def _save_figures_when_headless(script: str) -> Callable[[], None]:
    """Make ``plt.show`` save the open figures as ``<script>_<n>.png`` when there is no display; return the undo."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo", "template"):
        return lambda: None
    import matplotlib.pyplot as plt

    show = plt.show

    def save(*_args: Any, **_kwargs: Any) -> None:
        for number in plt.get_fignums():
            path = Path(f"{script}_{number}.png")
            plt.figure(number).savefig(path, dpi=120, bbox_inches="tight")
            print(f"sb3_rd2.zoo {script}: no display; saved {path.resolve()}")

    plt.show = save

    def undo() -> None:
        plt.show = show

    return undo


def main(argv: Sequence[str] | None = None) -> int:
    """Run one of rl_zoo3's scripts with this package registered.

    :param argv: ``[script, *arguments]``; default ``sys.argv[1:]``
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in SCRIPTS:
        given = repr(argv[0]) if argv else "nothing"
        print(f"sb3_rd2.zoo: error: expected a script name, one of {', '.join(SCRIPTS)}; got {given}", file=sys.stderr)
        return 2
    register()
    script, arguments = argv[0], argv[1:]
    plot = script.endswith("plots") or script.startswith("plot_")
    if script == "train":
        try:
            arguments = train_arguments(arguments)
        except ValueError as error:
            print(f"sb3_rd2.zoo train: error: {error}", file=sys.stderr)
            return 2
    undo = lambda: None  # noqa: E731
    if plot:
        arguments = _plot_arguments(arguments)
        undo = _save_figures_when_headless(script)
    module = f"rl_zoo3.plots.{script}" if plot else f"rl_zoo3.{script}"
    function = getattr(__import__(module, fromlist=[script]), script)
    saved_argv = sys.argv
    sys.argv = [f"sb3_rd2.zoo {script}", *arguments]
    try:
        function()
    finally:
        sys.argv = saved_argv
        undo()
    return 0


if __name__ == "__main__":
    sys.exit(main())
