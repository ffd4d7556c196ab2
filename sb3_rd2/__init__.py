"""sb3-rd2: Recurrent Distributed DDPG (RD2) for Stable-Baselines3.

``from sb3_rd2 import RD2`` works as usual; the classes are loaded on first access so that the ``rd2`` command
line starts without importing torch.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "RD2": "sb3_rd2.rd2",
    "ApeXDDPG": "sb3_rd2.apex_ddpg",
    "RecurrentPrioritizedReplayBuffer": "sb3_rd2.rd2.buffers",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sb3_rd2' has no attribute {name!r}")
