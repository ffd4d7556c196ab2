"""The one registry of algorithm names used by the CLI, the comparisons, PBT and the rl-zoo bridge."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

#: name -> "module:attribute"; loaded on first use so that importing this module stays cheap.
ALGORITHMS: dict[str, str] = {
    "rd2": "sb3_rd2.rd2:RD2",
    "apex_ddpg": "sb3_rd2.apex_ddpg:ApeXDDPG",
    "ppo_lstm": "sb3_contrib:RecurrentPPO",
    "ddpg": "stable_baselines3:DDPG",
}


def get_algorithm(name: str) -> type[BaseAlgorithm]:
    """Return the algorithm class registered under ``name``.

    :param name: one of :data:`ALGORITHMS`
    :raises ValueError: for an unknown name (the message lists the known ones)
    """
    try:
        path = ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; known algorithms: {', '.join(sorted(ALGORITHMS))}") from None
    module_name, attribute = path.split(":")
    return getattr(importlib.import_module(module_name), attribute)
