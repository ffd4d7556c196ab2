"""The paper's transfer evaluations (its Tables II and III and figure 7): one policy, every robot, every condition.

A policy trained robotless is rolled out unchanged on each mount (``robotless``, ``panda``, ``ur10``, ``kr60``)
under each evaluation condition; each (robot, condition) cell reports the success rate over its episodes with a
Wilson 95 % score interval, the mean time to insertion over its successful episodes, the mean episode length and
the number of episodes the simulation cut short. The tables have robots as rows and conditions as columns, like
the paper's: one of success rates, one of times to insertion.

Conditions (:data:`CONDITIONS`) map onto the environment's randomisation keyword arguments and reset options:

- ``nominal``: the level's own randomised start (the training distribution), the default wrist sensor (additive
  noise and a per-episode offset, :data:`rd2_envs.assembly_env.SENSOR_NOISE` / ``SENSOR_BIAS``, tared at reset).
- ``ideal-sensor``: the level's start with a noise-free, unbiased F/T reading.
- ``offset-3mm`` / ``offset-5mm``: the start offset is fixed in size: 3 (5) mm along each of x, y and z of the
  task frame (z up, away from the fixture; x and y signs drawn per episode), the paper's "3 mm offset along XYZ".
- ``rot-5deg`` / ``rot-10deg``: a 5 (10) degree rotation about the task z axis (sign drawn per episode), no linear
  offset, the paper's "5 deg offset around Z".
- ``ft-noise-20`` / ``ft-noise-40``: Gaussian F/T noise of 20 % (40 %) of the signal on top of the default sensor:
  the paper's "0 mean and 20 % variance" read as a standard deviation of 0.2 of each reading.
- ``ft-noise-20-variance``: the literal reading of the paper's condition, a variance of 0.2 (a standard deviation
  of ``sqrt(0.2)``, about 0.45, of each reading).
- ``friction-noise-20``: friction coefficients perturbed by Gaussian noise of 20 % per episode (the paper's);
  ``friction-x2``, ``friction-x3``: the task's coefficient doubled and tripled (towards dry timber and steel).
- ``ft-bias``: the paper's constant F/T bias: the sensor's per-episode offset (standard deviation 2 N, 0.2 Nm) is
  not tared, so it stays in every reading of the episode.
- ``moved-assembly``: the whole assembly placed at another pose than in training (the paper's figure 7), up to
  10 cm along each axis and up to 15 degrees about each axis; actions are in the task frame, so a policy should
  not notice, and the arms must reach the moved start by IK.
- Arm conditions (``arm_only``: they have no robotless cell): ``arm-gains-x0.5`` / ``arm-gains-x2``: the joint
  servo's gains halved / doubled; ``arm-latency+1``: one interface cycle of latency more than the robot's own;
  ``payload-error-20``: the controller and the F/T gravity compensation believe the tool 20 % heavier than it is
  (see :class:`rd2_envs.mounts.arm.ArmMount`); ``arm-coupled-admittance``: the cell's admittance yields to a
  contact wrench with the training drive's whole stiffness matrix, torque-to-sideways coupling included
  (:class:`rd2_envs.mounts.arm.Admittance`); ``arm-rated-speed``: the cell slows the policy's twist so that a held
  press, ``K lead + D v``, stays within 80 % of the contact force limit (:data:`RATED_PRESS`; only the KR60's
  pressing axis is slowed, to about 13.5 mm/s); ``kr60-compliant-wrist`` (the KR60 alone): the tool hangs on a
  passive compliance device between flange and tool instead of being bolted (``ArmMount(wrist_frequency=...)``,
  :data:`WRIST_FREQUENCY`), so the cell's admittance needs a twelfth of the damping and a held press stays near the
  training drive's.

Episodes are seeded: every cell uses the episode seeds ``seed, seed + 1, ...`` (the same starts on every
robot), so robots are compared on the same draws. A learned policy is reported beside two baselines evaluated on
the same episodes (:data:`BASELINES`): the best open-loop policy found for the level (``open-loop``, which never
reads the sensor: :mod:`rd2_envs.open_loop`) and the scripted force-guided controller (``scripted``). A result
means something only where it beats ``open-loop``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import time
import zipfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rd2_envs.robots import ROBOTS as ROBOT_SPECS
from rd2_envs.robots.controllers import WRIST_ROBOTS
from rd2_envs.tasks import TASKS, LapJoint, PegInHole
from rd2_envs.units import CONTACT_FORCE_LIMIT, CONTROL_HZ
from sb3_rd2.common.stats import wilson_interval

#: mounts in the paper's order, robotless first (the arms from ``rd2_envs.robots.ROBOTS``)
ROBOTS = ("robotless", *ROBOT_SPECS)
#: CLI task names -> task classes (``rd2_envs.tasks.TASKS``)
TASK_CLASSES = {cls.label: cls for cls in TASKS.values()}
#: CLI task names -> environment ids
TASK_IDS = {label: f"rd2_envs/{cls.id_name}-v0" for label, cls in TASK_CLASSES.items()}
#: the scripted force-guided controller of :mod:`rd2_envs.scripted` as a MODEL
SCRIPTED = "scripted"
#: the best open-loop plan of the level (:func:`rd2_envs.open_loop.best_open_loop`) as a MODEL
OPEN_LOOP = "open-loop"
#: the baselines every learned policy is reported beside, on the same episodes
BASELINES = (OPEN_LOOP, SCRIPTED)
CSV_COLUMNS = (
    "policy",
    "task",
    "level",
    "robot",
    "condition",
    "episodes",
    "successes",
    "success_rate",
    "wilson_low",
    "wilson_high",
    "mean_length",
    "mean_insertion_steps",
    "mean_insertion_s",
    "mean_return",
    "sim_errors",
    "protective_stops",
    "workspace_exits",
    "seconds",
)


@dataclasses.dataclass(frozen=True)
class Condition:
    """One evaluation condition.

    :param name: CLI name.
    :param title: column header in the tables.
    :param env_kwargs: keyword arguments of the environment (randomisation options).
    :param offset_mm: fixed start offset size along x, y, z (mm); x and y signs drawn per episode; ``None`` keeps
        the level's random start.
    :param rotation_deg: fixed rotation about the task z axis (deg, sign drawn per episode); ``None`` keeps the
        level's random start.
    :param arm_only: the condition changes the arm's controller, so it has no robotless cell.
    :param robots: the only mounts the condition applies to (``None``: every mount, every arm with ``arm_only``).
    """

    name: str
    title: str
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    offset_mm: float | None = None
    rotation_deg: float | None = None
    arm_only: bool = False
    robots: tuple[str, ...] | None = None

    def applies_to(self, robot: str) -> bool:
        """Whether the condition has a cell on ``robot``."""
        if self.robots is not None:
            return robot in self.robots
        return robot != "robotless" or not self.arm_only

    def reset_options(self, rng: np.random.Generator) -> dict[str, Any] | None:
        """Reset options of one episode (``None``: the level's own random start)."""
        if self.offset_mm is None and self.rotation_deg is None:
            return None
        linear = np.zeros(3)
        angular = np.zeros(3)
        if self.offset_mm is not None:
            signs = np.append(rng.choice([-1.0, 1.0], 2), 1.0)  # never into the fixture
            linear = signs * self.offset_mm * 1e-3
        if self.rotation_deg is not None:
            angular = np.array([0.0, 0.0, rng.choice([-1.0, 1.0]) * math.radians(self.rotation_deg)])
        return {"linear_offset": linear, "angular_offset": angular}


#: the held press (N) the ``arm-rated-speed`` cells stay within: 80 % of the protective stop's force, the margin for
#: the landing transient above the static press
RATED_PRESS = 0.8 * CONTACT_FORCE_LIMIT
#: the ``kr60-compliant-wrist`` device's natural frequency with the tool (rad/s): it sags by ``g / w^2`` = 0.7 mm
#: under the tool's weight and its mode is resolved at the KR60's physics rate (``w dt`` = 0.24 at 500 Hz)
WRIST_FREQUENCY = 120.0

CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("nominal", "nominal"),
        Condition("ideal-sensor", "ideal F/T sensor", {"sensor_noise": (0.0, 0.0), "sensor_bias": (0.0, 0.0)}),
        Condition("offset-3mm", "3 mm offset along XYZ", offset_mm=3.0),
        Condition("offset-5mm", "5 mm offset along XYZ", offset_mm=5.0),
        Condition("rot-5deg", "5 deg around Z", rotation_deg=5.0),
        Condition("rot-10deg", "10 deg around Z", rotation_deg=10.0),
        Condition("ft-noise-20", "20 % F/T noise", {"ft_noise": 0.2}),
        Condition("ft-noise-40", "40 % F/T noise", {"ft_noise": 0.4}),
        Condition("ft-noise-20-variance", "F/T noise, variance 0.2", {"ft_noise": math.sqrt(0.2)}),
        Condition("friction-noise-20", "20 % friction noise", {"friction_noise": 0.2}),
        Condition("friction-x2", "friction x2", {"friction_scale": 2.0}),
        Condition("friction-x3", "friction x3", {"friction_scale": 3.0}),
        Condition("ft-bias", "F/T bias (untared)", {"sensor_tare": False}),
        Condition(
            "moved-assembly",
            "assembly moved (fig. 7)",
            {"target_position_range": 0.1, "target_rotation_range": math.radians(15.0)},
        ),
        Condition("arm-gains-x0.5", "arm gains x0.5", {"arm_gain_scale": 0.5}, arm_only=True),
        Condition("arm-gains-x2", "arm gains x2", {"arm_gain_scale": 2.0}, arm_only=True),
        Condition("arm-latency+1", "latency +1 cycle", {"arm_extra_latency": 1}, arm_only=True),
        Condition("payload-error-20", "payload mass +20 %", {"payload_mass_error": 0.2}, arm_only=True),
        Condition(
            "arm-coupled-admittance",
            "coupled admittance",
            {"mount_kwargs": {"admittance_coupling": True}},
            arm_only=True,
        ),
        Condition(
            "kr60-compliant-wrist",
            "compliant wrist",
            {"mount_kwargs": {"wrist_frequency": WRIST_FREQUENCY}},
            arm_only=True,
            robots=WRIST_ROBOTS,
        ),
        Condition(
            "arm-rated-speed", "speed within force rating", {"mount_kwargs": {"rated_press": RATED_PRESS}}, arm_only=True
        ),
    )
}
#: the paper's Table II (lap joint) and Table III (peg in hole) conditions
PAPER_TABLES = {
    LapJoint.label: ("nominal", "offset-3mm", "rot-5deg"),
    PegInHole.label: ("nominal", "ft-noise-20", "friction-noise-20"),
}


@dataclasses.dataclass
class Cell:
    """The result of one (policy, robot, condition): success count and its Wilson 95 % interval."""

    policy: str
    task: str
    level: int
    robot: str
    condition: str
    episodes: int
    successes: int
    mean_length: float
    mean_return: float
    sim_errors: int
    seconds: float
    #: episodes ended by a contact force beyond the sensor's rating (``rd2_envs.assembly_env.CONTACT_FORCE_LIMIT``)
    protective_stops: int = 0
    #: episodes ended by the piece leaving the search region (``rd2_envs.assembly_env.WORKSPACE``)
    workspace_exits: int = 0
    #: control steps to insertion, averaged over the successful episodes (NaN when none succeeded)
    mean_insertion_steps: float = math.nan

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    @property
    def mean_insertion_s(self) -> float:
        """Seconds to insertion, averaged over the successful episodes (the policy acts at ``CONTROL_HZ``)."""
        return self.mean_insertion_steps / CONTROL_HZ

    def row(self) -> dict[str, Any]:
        """A CSV row (:data:`CSV_COLUMNS`)."""
        low, high = self.interval
        values = {
            **dataclasses.asdict(self), "success_rate": self.success_rate, "wilson_low": low, "wilson_high": high,
            "mean_insertion_s": self.mean_insertion_s,
        }  # fmt: skip
        return {key: values[key] for key in CSV_COLUMNS}


def pool_cells(cells: Sequence[Cell], policy: str | None = None) -> Cell:
    """One cell over the episodes of several of the same task, level, robot and condition (the seeds of a learner).

    Counts add up; the means are weighted by the episodes they average over (the insertion time by the successes).

    :param policy: the pooled cell's name; by default the cells' one name
    :raises ValueError: for no cells, or cells of different task, level, robot or condition
    """
    if not cells:
        raise ValueError("cells must hold at least one cell to pool")
    keys = {(c.task, c.level, c.robot, c.condition) for c in cells}
    if len(keys) > 1:
        raise ValueError(f"cells must share task, level, robot and condition to be pooled, got {sorted(keys)}")
    names = list(dict.fromkeys(c.policy for c in cells))
    if policy is None and len(names) > 1:
        raise ValueError(f"policy must name the pool of cells of several policies {names}")
    episodes = sum(c.episodes for c in cells)
    successes = sum(c.successes for c in cells)
    seated = [c for c in cells if c.successes]
    first = cells[0]
    return Cell(
        policy=policy or names[0], task=first.task, level=first.level, robot=first.robot, condition=first.condition,
        episodes=episodes, successes=successes,
        mean_length=sum(c.mean_length * c.episodes for c in cells) / episodes,
        mean_return=sum(c.mean_return * c.episodes for c in cells) / episodes,
        sim_errors=sum(c.sim_errors for c in cells), seconds=sum(c.seconds for c in cells),
        protective_stops=sum(c.protective_stops for c in cells), workspace_exits=sum(c.workspace_exits for c in cells),
        mean_insertion_steps=(
            sum(c.mean_insertion_steps * c.successes for c in seated) / successes if successes else math.nan
        ),
    )  # fmt: skip


def check_names(task: str, robots: Sequence[str], conditions: Sequence[str]) -> None:
    """Raise a ``ValueError`` naming the allowed values for an unknown task, robot or condition."""
    if task not in TASK_IDS:
        raise ValueError(f"task must be one of {sorted(TASK_IDS)}, got {task!r}")
    for robot in robots:
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {list(ROBOTS)}, got {robot!r}")
    for condition in conditions:
        get_condition(condition)


def get_condition(name: str) -> Condition:
    """The condition ``name``: one of :data:`CONDITIONS`, or several joined by ``+`` (``kr60-compliant-wrist+rot-5deg``),
    which apply together: their environment options merged, a start offset or rotation from whichever sets it, no
    robotless cell if any is an arm condition, the mounts all of them apply to.

    :raises ValueError: for an unknown name, or parts that set the same option
    """
    if name in CONDITIONS:
        return CONDITIONS[name]
    parts = name.split("+")
    unknown = [part for part in parts if part not in CONDITIONS]
    if unknown or len(parts) < 2:
        raise ValueError(f"condition must be one of {list(CONDITIONS)} or several joined by '+', got {name!r}")
    env_kwargs: dict[str, Any] = {}
    mount_kwargs: dict[str, Any] = {}
    fields: dict[str, Any] = {}
    robots: set[str] | None = None
    for part in (CONDITIONS[part] for part in parts):
        options = dict(part.env_kwargs)
        for target, values in ((mount_kwargs, options.pop("mount_kwargs", {})), (env_kwargs, options)):
            for key, value in values.items():
                if key in target:
                    raise ValueError(f"condition {name!r}: more than one part sets {key!r}")
                target[key] = value
        for key in ("offset_mm", "rotation_deg"):
            if getattr(part, key) is not None:
                if key in fields:
                    raise ValueError(f"condition {name!r}: more than one part sets {key!r}")
                fields[key] = getattr(part, key)
        if part.robots is not None:
            robots = set(part.robots) if robots is None else robots & set(part.robots)
    if mount_kwargs:
        env_kwargs["mount_kwargs"] = mount_kwargs
    return Condition(
        name,
        " + ".join(CONDITIONS[part].title for part in parts),
        env_kwargs,
        arm_only=any(CONDITIONS[part].arm_only for part in parts),
        robots=None if robots is None else tuple(sorted(robots)),
        **fields,
    )


# --- policies ---------------------------------------------------------------------------------------------------


def detect_algorithm(path: str | os.PathLike[str]) -> str:
    """The registered algorithm that saved the SB3 zip at ``path``, from its policy class's module.

    SB3 zips do not record the algorithm itself; models whose policy is TD3's (DDPG, Ape-X DDPG) are reported as
    ``"ddpg"``, which predicts the same; pass ``algo`` to load one as what it is.

    :raises ValueError: when the zip is not an SB3 save or its algorithm is not registered.
    """
    from sb3_rd2.algorithms import ALGORITHMS

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = str(data["policy_class"]["__module__"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path}: not a saved stable-baselines3 model ({error})") from None
    packages = {name: target.split(":")[0] for name, target in ALGORITHMS.items()}
    # the most specific package wins (sb3_rd2.apex_ddpg before stable_baselines3)
    for name, package in sorted(packages.items(), key=lambda item: -len(item[1])):
        if module.startswith(package + ".") or module == package:
            return name
    if module.startswith("stable_baselines3.td3"):  # DDPG reuses TD3's policies
        return "ddpg"
    raise ValueError(f"{path}: policy module {module!r} belongs to no registered algorithm; pass --algo")


class ScriptedPolicy:
    """The scripted controller of :mod:`rd2_envs.scripted` behind SB3's recurrent ``predict`` interface.

    One controller per environment of a batch (made by ``ScriptedController.for_env``, so it is configured for the
    env's tool and task), reset where ``episode_start`` is true, so it runs under :func:`evaluate_policy`,
    :func:`run_episodes` and the comparisons exactly like a trained model.

    :param env: the environment (possibly wrapped) whose tool and task configure the controllers.
    """

    def __init__(self, env: Any) -> None:
        from rd2_envs.scripted import ScriptedController

        self._make = lambda: ScriptedController.for_env(env)
        self.controllers: list[Any] = []

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Actions for a batch ``(n, 6)`` (or one ``(6,)``) of observations; ``state`` passes through unused."""
        obs = np.asarray(observation, dtype=np.float32)
        batch = obs.reshape(-1, obs.shape[-1])
        while len(self.controllers) < len(batch):
            self.controllers.append(self._make())
            self.controllers[-1].reset()
        starts = np.zeros(len(batch), dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
        actions = np.zeros((len(batch), 6), dtype=np.float32)
        for i, controller in enumerate(self.controllers[: len(batch)]):
            if starts.reshape(-1)[i]:
                controller.reset()
            actions[i] = controller(batch[i])
        return (actions[0] if obs.ndim == 1 else actions), state


class NormalizedPolicy:
    """A model trained under ``VecNormalize``, given raw observations: each is normalised with the training run's
    frozen statistics (saved beside the model) before the model acts.

    :param model: the loaded model
    :param statistics: the run's ``VecNormalize`` (its ``obs_rms``, ``clip_obs`` and ``epsilon`` are used)
    """

    def __init__(self, model: Any, statistics: Any) -> None:
        self.model, self.statistics = model, statistics

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """The model's action for the normalised observation (an asymmetric actor's F/T-only observation is padded
        to the statistics' shape first; the padding is never read)."""
        observation = np.asarray(observation, dtype=np.float32)
        pad = getattr(self.model.policy, "full_observation", None)  # an asymmetric actor-critic's policy
        if pad is not None:
            observation = pad(observation)
        normalized = self.statistics.normalize_obs(observation) if self.statistics.norm_obs else observation
        return self.model.predict(normalized, state=state, episode_start=episode_start, deterministic=deterministic)


def _single_env(env: Any) -> Any:
    """The env itself, or the first env of a DummyVecEnv (the scripted controller reads the env's tool)."""
    if hasattr(env, "num_envs"):
        if not hasattr(env, "envs"):
            raise ValueError("the scripted controller needs a gymnasium env or a DummyVecEnv (it reads the env's tool)")
        return env.envs[0]
    return env


def level_env_id(env: Any) -> str:
    """The registered id of the env's task and level, e.g. ``"rd2_envs/PegInHole-L2-v0"``."""
    from rd2_envs import TASKS

    unwrapped = env.unwrapped
    names = {task: name for name, task in TASKS.items()}
    return task_level_id(names[unwrapped.task.name], unwrapped.level)


def task_level_id(name: str, level: int) -> str:
    """The registered id of task ``name`` (an ``rd2_envs.TASKS`` key) at ``level``, as ``rd2_envs`` registers it."""
    return f"rd2_envs/{name}-L{level}-v0"


def load_policy(model: str, env: Any, algo: str | None = None) -> Any:
    """A policy with SB3's recurrent ``predict(obs, state, episode_start, deterministic)``.

    :param model: ``"scripted"`` (the env's scripted controller, see :class:`ScriptedPolicy`), ``"open-loop"``
        (the best open-loop plan of the env's level) or the path of a saved model zip.
    :param env: an environment (or DummyVecEnv) of the evaluation: the scripted controller reads its tool.
    :param algo: the registered algorithm that saved the zip; ``None`` detects it.
    :return: the loaded model; a model with VecNormalize statistics beside it
        (:func:`~sb3_rd2.training.run_dir.vec_normalize_file`) wrapped in :class:`NormalizedPolicy`, so that it sees
        observations as in training
    """
    if model == SCRIPTED:
        return ScriptedPolicy(_single_env(env))
    if model == OPEN_LOOP:
        from rd2_envs.open_loop import OpenLoopPolicy, best_open_loop

        return OpenLoopPolicy(best_open_loop(level_env_id(_single_env(env))))
    if not os.path.isfile(model):
        raise ValueError(f"MODEL must be {SCRIPTED!r}, {OPEN_LOOP!r} or the path of a saved model zip, got {model!r}")
    from sb3_rd2.algorithms import get_algorithm

    loaded = get_algorithm(algo or detect_algorithm(model)).load(model, device="cpu")
    for kind in ("observation", "action"):
        expected, given = getattr(loaded, f"{kind}_space"), getattr(env, f"{kind}_space", None)
        accepted = {getattr(expected, "shape", None)}
        if kind == "observation":  # an asymmetric actor-critic's actor runs on the F/T reading alone
            accepted.add(getattr(loaded.policy, "actor_observation_shape", None))
        if given is not None and getattr(given, "shape", None) not in accepted:
            raise ValueError(
                f"MODEL {model!r} was trained on {kind}s of shape {expected.shape}, but this env's {kind}s have shape "
                f"{given.shape}: evaluate it on the env it was trained on"
            )
    from sb3_rd2.training.run_dir import vec_normalize_file

    statistics = vec_normalize_file(model)
    if statistics is not None:  # trained under VecNormalize
        import pickle

        try:
            with statistics.open("rb") as file:
                return NormalizedPolicy(loaded, pickle.load(file))
        except Exception as error:
            raise ValueError(f"{statistics} beside MODEL {model!r} cannot be read ({error})") from error
    return loaded


# --- rollouts ---------------------------------------------------------------------------------------------------


def make_env(task: str, robot: str, level: int, condition: Condition) -> Any:
    """The evaluation environment of one cell."""
    import gymnasium as gym

    import rd2_envs  # noqa: F401  (registers the ids)

    return gym.make(TASK_IDS[task], robot=robot, level=level, **condition.env_kwargs)


class PolicyController:
    """An SB3-style policy (``predict(obs, state, episode_start, deterministic)``) as the controller that
    :func:`rd2_envs.scripted.run_episode` drives: deterministic, its recurrent state restarted at every reset."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.reset()

    def reset(self) -> None:
        self.state: Any = None
        self.start = np.ones(1, dtype=bool)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action, self.state = self.policy.predict(obs[None], state=self.state, episode_start=self.start, deterministic=True)
        self.start = np.zeros(1, dtype=bool)
        return action[0]


def run_episodes(policy: Any, env: Any, condition: Condition, episodes: int, seed: int) -> dict[str, Any]:
    """Roll ``policy`` out for ``episodes`` seeded episodes; the recurrent state restarts at every episode."""
    from rd2_envs.scripted import run_episode

    rng = np.random.default_rng(seed)
    controller = PolicyController(policy)
    return summarize_episodes([run_episode(env, controller, seed + i, condition.reset_options(rng)) for i in range(episodes)])


def summarize_episodes(ends: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts and means of the last ``info`` of each episode, as :func:`rd2_envs.scripted.run_episode` returns it."""
    lengths, returns = [end["steps"] for end in ends], [end["return"] for end in ends]
    insertions = [end["steps"] for end in ends if end.get("is_success", False)]
    return {
        "successes": sum(bool(end.get("is_success", False)) for end in ends),
        "sim_errors": sum(bool(end.get("sim_error", False)) for end in ends),
        "protective_stops": sum("protective_stop" in end for end in ends),
        "workspace_exits": sum("workspace_exit" in end for end in ends),
        "mean_length": float(np.mean(lengths)) if lengths else math.nan,
        "mean_insertion_steps": float(np.mean(insertions)) if insertions else math.nan,
        "mean_return": float(np.mean(returns)) if returns else math.nan,
    }


@dataclasses.dataclass(frozen=True)
class CellJob:
    """Everything one worker needs to evaluate one cell (picklable)."""

    model: str
    algo: str | None
    task: str
    level: int
    robot: str
    condition: str
    episodes: int
    seed: int


def evaluate_cell(job: CellJob) -> Cell:
    """Evaluate one (robot, condition) in a fresh environment (the entry point of each worker)."""
    condition = get_condition(job.condition)
    started = time.perf_counter()
    env = make_env(job.task, job.robot, job.level, condition)
    try:
        policy = load_policy(job.model, env, job.algo)
        counts = run_episodes(policy, env, condition, job.episodes, job.seed)
    finally:
        env.close()
    return Cell(
        policy=policy_name(job.model),
        task=job.task,
        level=job.level,
        robot=job.robot,
        condition=job.condition,
        episodes=job.episodes,
        seconds=time.perf_counter() - started,
        **counts,
    )


def policy_name(model: str) -> str:
    """How tables name a MODEL: a baseline's name, or the zip's file name without ``.zip``."""
    return model if model in BASELINES else Path(model).stem


def task_of_model(model: str) -> str | None:
    """The task (a :data:`TASK_IDS` key) of the run that saved ``model``, from the run's record (``None`` for a
    baseline, a zip outside a finished run, or an env that is not an assembly task)."""
    if model in BASELINES:
        return None
    from sb3_rd2.training import RunDir

    env_id = RunDir(Path(model).parent).done_record().get("env_id", "")
    name = env_id.split("/")[-1].split("-")[0]
    return next((cls.label for cls in TASKS.values() if env_id.startswith("rd2_envs/") and cls.id_name == name), None)


def _file_digest(path: str | os.PathLike[str]) -> str:
    digest = hashlib.sha256()  # hashlib.file_digest needs Python 3.11; the package supports 3.10
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def physics_digest() -> str:
    """SHA-256 over the files of ``rd2_envs`` (source and robot models), names and bytes: a stored cell is reused only
    by the environment code that produced it. The open-loop plans' file is left out: an open-loop cell's
    key has its own level's plan instead (:func:`cell_key`), so a new search does not void the other cells."""
    import rd2_envs
    from rd2_envs.open_loop import BASELINES_PATH

    root = Path(rd2_envs.__file__).parent
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        if path.resolve() != BASELINES_PATH.resolve():
            digest.update(path.relative_to(root).as_posix().encode() + b"\0" + _file_digest(path).encode())
    return digest.hexdigest()


def cell_key(job: CellJob, physics: str) -> str:
    """What decides a cell's episodes, hashed: the policy (a zip's bytes and its VecNormalize statistics', the
    level's open-loop plan, or the scripted controller's name), the algorithm, task, level, robot, condition, episode
    count, first seed and ``physics`` (:func:`physics_digest`)."""
    if job.model == OPEN_LOOP:
        from rd2_envs.open_loop import best_open_loop

        plan = best_open_loop(task_level_id(TASK_CLASSES[job.task].id_name, job.level))
        policy = json.dumps([job.model, plan.to_json()])
    elif job.model in BASELINES:
        policy = job.model
    else:
        from sb3_rd2.training.run_dir import vec_normalize_file

        statistics = vec_normalize_file(job.model)
        policy = _file_digest(job.model) + ("" if statistics is None else "+" + _file_digest(statistics))
    fields = [policy, job.algo or "", job.task, job.level, job.robot, job.condition, job.episodes, job.seed, physics]
    return hashlib.sha256(json.dumps(fields).encode()).hexdigest()


class CellStore:
    """Finished cells kept on disk, one JSON file each, so that a long evaluation (``rd2 demo --episodes 100`` runs
    for hours on the arms) resumes where it stopped: a cell whose key (:func:`cell_key`) matches a stored one is read,
    not rolled out again. Files are written atomically (:func:`sb3_rd2.common.checkpoint.atomic_write`); one that
    cannot be read, or whose key does not match its contents, is ignored and rolled out again.

    :param directory: where the cell files live (``<out>/cells`` for ``rd2 evaluate`` and ``rd2 demo``)
    :param reuse: read stored cells; ``False`` rolls every cell out again and overwrites its file
    """

    def __init__(self, directory: str | os.PathLike[str], reuse: bool = True) -> None:
        self.directory = Path(directory)
        self.reuse = reuse
        self.physics = physics_digest()
        #: how many cells :meth:`load` has found
        self.reused = 0
        self._keys: dict[CellJob, str] = {}

    def key(self, job: CellJob) -> str:
        """:func:`cell_key` of ``job`` (hashed once per job: it reads the policy file)."""
        if job not in self._keys:
            self._keys[job] = cell_key(job, self.physics)
        return self._keys[job]

    def path(self, job: CellJob) -> Path:
        """The file of ``job``'s cell: readable names, then the first 16 hex digits of its key."""
        name = "__".join((policy_name(job.model), job.robot, job.condition.replace("+", "_"), self.key(job)[:16]))
        return self.directory / f"{name}.json"

    def load(self, job: CellJob) -> Cell | None:
        """The stored cell of ``job``, or ``None`` (always ``None`` when not :attr:`reuse`)."""
        if not self.reuse:
            return None
        path = self.path(job)
        try:
            record = json.loads(path.read_text())
            if record["key"] != self.key(job):
                return None
            cell = Cell(**record["cell"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        self.reused += 1
        return cell

    def save(self, job: CellJob, cell: Cell) -> Path:
        """Store ``cell`` as ``job``'s, atomically."""
        from sb3_rd2.common.checkpoint import atomic_write

        text = json.dumps({"key": self.key(job), "cell": dataclasses.asdict(cell)}, indent=1) + "\n"
        return atomic_write(self.path(job), lambda file: file.write(text.encode()))


def evaluate_transfer(
    model: str,
    task: str,
    robots: Sequence[str] = ROBOTS,
    conditions: Sequence[str] = ("nominal",),
    episodes: int = 100,
    level: int = 1,
    seed: int = 0,
    algo: str | None = None,
    jobs: int = 1,
    on_cell: Callable[[Cell], None] | None = None,
    baselines: bool = True,
    store: CellStore | None = None,
) -> list[Cell]:
    """Evaluate ``model`` on every (robot, condition), and the :data:`BASELINES` on the same episodes.

    :param model: ``"scripted"``, ``"open-loop"`` or the path of a saved model zip.
    :param task: a key of :data:`TASK_IDS` (``"lap-joint"`` or ``"peg-in-hole"``).
    :param robots: mounts, from :data:`ROBOTS`.
    :param conditions: names from :data:`CONDITIONS`.
    :param episodes: episodes per cell.
    :param level: the task level whose start distribution ``nominal`` uses.
    :param seed: episode seeds are ``seed .. seed + episodes - 1`` in every cell.
    :param algo: the algorithm that saved the zip (``None``: detected).
    :param jobs: worker processes (cells run in parallel; 1 runs them here).
    :param on_cell: called with each finished cell (progress output), a stored one included, in the order they finish.
    :param baselines: also evaluate the :data:`BASELINES` (those that are not ``model``) on the same cells.
    :param store: where finished cells are kept: each is saved as it finishes, and a stored cell is reused instead of
        rolled out again (``None``: nothing is kept).
    :return: the cells, robots-major in the order given, ``model`` first in each (robot, condition); no robotless
        cell for an arm-only condition.
    """
    check_names(task, robots, conditions)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if model not in BASELINES:
        algo = algo or detect_algorithm(model)  # a bad MODEL fails here, before any rollout
    models = [model, *(b for b in BASELINES if baselines and b != model)]
    cell_jobs = [
        CellJob(m, algo if m == model else None, task, level, r, c, episodes, seed)
        for r in robots
        for c in conditions
        if get_condition(c).applies_to(r)
        for m in models
    ]
    cells: dict[int, Cell] = {}

    def finish(index: int, cell: Cell, stored: bool = False) -> None:
        if store is not None and not stored:
            store.save(cell_jobs[index], cell)
        cells[index] = cell
        if on_cell is not None:
            on_cell(cell)

    pending = []
    for index, job in enumerate(cell_jobs):
        stored_cell = None if store is None else store.load(job)
        if stored_cell is None:
            pending.append(index)
        else:
            finish(index, stored_cell, stored=True)
    if jobs == 1:
        for index in pending:
            finish(index, evaluate_cell(cell_jobs[index]))
    elif pending:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(evaluate_cell, cell_jobs[index]): index for index in pending}
            for future in as_completed(futures):
                finish(futures[future], future.result())
    return [cells[index] for index in range(len(cell_jobs))]


# --- tables -----------------------------------------------------------------------------------------------------

ROBOT_TITLES = {"robotless": "Robotless", **{name: spec.title for name, spec in ROBOT_SPECS.items()}}


def format_cell(cell: Cell) -> str:
    """``"90 % [74-97]"``: the success rate and its Wilson 95 % interval, in percent."""
    low, high = cell.interval
    return f"{100 * cell.success_rate:.0f} % [{100 * low:.0f}-{100 * high:.0f}]"


def format_insertion_time(cell: Cell) -> str:
    """``"6.2 s"``: the mean time to insertion over the successful episodes; ``"-"`` when none succeeded."""
    return "-" if math.isnan(cell.mean_insertion_steps) else f"{cell.mean_insertion_s:.1f} s"


#: what :func:`markdown_table` can show per cell: the entry and the table's footnote
TABLE_METRICS: dict[str, tuple[Callable[[Cell], str], str]] = {
    "success": (format_cell, "Wilson 95 % intervals"),
    "insertion-time": (format_insertion_time, "mean time to insertion over the successful episodes"),
}


def print_progress(cell: Cell) -> None:
    """One line per finished cell: policy, robot, condition, success with its interval, time to insertion, seconds."""
    print(f"  {cell.policy:12s} {cell.robot:9s} {cell.condition:20s} {format_cell(cell):18s} "
          f"{format_insertion_time(cell):>7s} to insert ({cell.seconds:.0f} s)", flush=True)  # fmt: skip


def markdown_table(cells: Iterable[Cell], title: str | None = None, metric: str = "success") -> str:
    """Robots as rows, conditions as columns (the paper's layout), one column per policy within each condition.

    :param metric: what each cell shows, a key of :data:`TABLE_METRICS`: ``"success"`` (success % with its
        Wilson 95 % interval) or ``"insertion-time"`` (mean seconds to insertion over the successful episodes)
    """
    if metric not in TABLE_METRICS:
        raise ValueError(f"metric must be one of {list(TABLE_METRICS)}, got {metric!r}")
    entry, footnote = TABLE_METRICS[metric]
    cells = list(cells)
    robots = list(dict.fromkeys(c.robot for c in cells))
    conditions = list(dict.fromkeys(c.condition for c in cells))
    policies = list(dict.fromkeys(c.policy for c in cells))
    columns = [(c, p) for c in conditions for p in policies]
    by_key = {(c.robot, c.condition, c.policy): c for c in cells}
    lines = []
    if title:
        lines += [f"**{title}**", ""]
    headers = [get_condition(c).title + (f": {p}" if len(policies) > 1 else "") for c, p in columns]
    lines.append("| Robots | " + " | ".join(headers) + " |")
    lines.append("|---|" + "---|" * len(columns))
    for robot in robots:
        entries = [
            entry(by_key[robot, c, p]) if (robot, c, p) in by_key else ("" if get_condition(c).applies_to(robot) else "n/a")
            for c, p in columns
        ]
        lines.append(f"| {ROBOT_TITLES.get(robot, robot)} | " + " | ".join(entries) + " |")
    if cells:
        first = cells[0]
        plural = "s" if first.episodes != 1 else ""
        lines += ["", f"{first.task}, level {first.level}, {first.episodes} episode{plural} per cell; {footnote}."]
    return "\n".join(lines) + "\n"


def result_tables(cells: Sequence[Cell], title: str | None = None) -> str:
    """The success table and, below it, the time-to-insertion table of the same cells."""
    time_title = f"{title}: mean time to insertion" if title else "Mean time to insertion"
    return markdown_table(cells, title=title) + "\n" + markdown_table(cells, title=time_title, metric="insertion-time")


def csv_text(cells: Iterable[Cell]) -> str:
    """The cells as CSV (:data:`CSV_COLUMNS`)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for cell in cells:
        writer.writerow(cell.row())
    return text.getvalue()


def read_results(csv_path: str | os.PathLike[str], policy: str | None = None) -> list[Cell]:
    """The cells of a CSV that :func:`write_results` wrote (the derived columns are recomputed, not read).

    :param csv_path: a ``<stem>.csv`` of ``rd2 evaluate`` or ``rd2 demo``
    :param policy: a name for the learned policy's cells (``rd2 evaluate`` names a run folder's model ``model``);
        the baselines keep theirs
    """
    fields = {field.name: field.type for field in dataclasses.fields(Cell)}
    # the columns added later (stops, exits, insertion time) take their defaults in older files
    required = {field.name for field in dataclasses.fields(Cell) if field.default is dataclasses.MISSING}
    cells = []
    with open(csv_path, newline="") as file:
        for row in csv.DictReader(file):
            missing = sorted(required - set(row))
            if missing:
                raise ValueError(f"{csv_path}: not a results CSV of rd2 evaluate, it lacks {', '.join(missing)}")
            values: dict[str, Any] = {}
            for name, kind in fields.items():
                if name not in row:
                    continue
                text = row[name]
                values[name] = int(text) if kind == "int" else float(text) if kind == "float" else text
            if policy is not None and values["policy"] not in BASELINES:
                values["policy"] = policy
            cells.append(Cell(**values))
    return cells


def write_results(cells: Sequence[Cell], out_dir: str | os.PathLike[str], stem: str = "transfer") -> tuple[Path, Path]:
    """Write ``<stem>.md`` and ``<stem>.csv`` into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md_path, csv_path = out / f"{stem}.md", out / f"{stem}.csv"
    md_path.write_text(result_tables(cells))
    csv_path.write_text(csv_text(cells))
    return md_path, csv_path
