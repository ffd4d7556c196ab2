"""Robot-agnostic force-guided assembly environments (PyBullet, gymnasium).

Importing this package registers the environments with gymnasium under the ``rd2_envs/`` namespace.
It imports neither pybullet nor torch: the environment classes load on first ``gym.make``.
Tools that never import this package can still make the envs with gymnasium's module prefix:
``gym.make("rd2_envs:rd2_envs/LapJoint-L1-v0")``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from rd2_envs.tasks import TASKS as _TASK_CLASSES

__version__ = "0.1.0"

#: env-id name -> ``task`` kwarg, from the task classes (``rd2_envs.tasks.TASKS``)
TASKS = {cls.id_name: name for name, cls in _TASK_CLASSES.items()}
LEVELS = (1, 2, 3, 4, 5)
ENTRY_POINT = "rd2_envs.assembly_env:AssemblyEnv"


def _register(env_id: str, **kwargs: object) -> None:
    if env_id not in registry:
        register(id=env_id, entry_point=ENTRY_POINT, kwargs=kwargs)


def register_envs() -> None:
    """Register every environment id (idempotent)."""
    for name, task in TASKS.items():
        _register(f"rd2_envs/{name}-v0", task=task)
        for level in LEVELS:
            _register(f"rd2_envs/{name}-L{level}-v0", task=task, level=level)


register_envs()

__all__ = ["LEVELS", "TASKS", "__version__", "register_envs"]
