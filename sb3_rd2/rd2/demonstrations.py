"""Demonstrations in the replay buffer: episodes of a controller stored before (or between) learning.

Seeding an off-policy learner's replay with a few demonstrated episodes is the standard remedy when random
exploration almost never finds the goal (DDPGfD, Vecerik et al. 2017, on insertion tasks): the critic then sees
successful returns from the start. The controller reads the same observation as the policy, so a force-only
demonstrator (``rd2_envs.scripted.ScriptedController``) keeps the problem force-only::

    model = RD2("LSTMPolicy", env, learning_starts=2000, demonstration_bc_weight=0.4)
    add_demonstrations(model, env.env_method("scripted_controller"), episodes=20)
    model.learn(100_000)

or, as a callback (also in a zoo config: ``callback: [{sb3_rd2.demonstrations.DemonstrationCallback: {episodes: 20}}]``)::

    model.learn(100_000, callback=DemonstrationCallback(episodes=20))

The demonstrated steps go through the algorithm's own ``_store_transition``, SB3's hook for what an off-policy
algorithm stores per step (terminal observations, time-limit truncation, VecNormalize's unnormalised values, the
recurrent buffer's windows), and they do not count towards
``num_timesteps``: report them next to the learning budget. For RD2 they are also kept apart, in
``model.demonstration_buffer``, where ``demonstration_bc_weight > 0`` adds a behaviour-cloning term with a
Q-filter to the actor loss (Nair et al., 2018): the demonstrations then keep pulling the actor after they are a
vanishing share of the replay. That buffer is small and is saved with the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm


class Demonstrator(Protocol):
    """A controller for one env: ``reset()`` at every episode start, ``__call__(obs) -> action`` in env units."""

    def reset(self) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class DemonstrationSummary:
    """What was stored: complete episodes, their returns and success flags, and the env steps taken."""

    returns: tuple[float, ...]
    successes: tuple[bool, ...]
    steps: int

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes)) if self.successes else 0.0


class _Recorder:
    """Stands in for the replay buffer in ``_store_transition``: stores into it and keeps a copy of each step."""

    def __init__(self, buffer: Any) -> None:
        self.buffer = buffer
        self.steps: list[tuple[Any, ...]] = []

    def add(self, obs: Any, next_obs: Any, action: Any, reward: Any, done: Any, infos: list[dict[str, Any]]) -> None:
        self.buffer.add(obs, next_obs, action, reward, done, infos)
        # add() reads only the time-limit flag from the infos
        flags = [{"TimeLimit.truncated": bool(info.get("TimeLimit.truncated", False))} for info in infos]
        self.steps.append((*(np.array(x) for x in (obs, next_obs, action, reward, done)), flags))

    def end_open_episodes(self) -> None:
        """End the recorded episodes still running at the last step as time-limit truncations, as
        ``truncate_open_episodes`` ends them in the replay: a later recording then starts episodes of its own."""
        if not self.steps:
            return
        *_, done, flags = self.steps[-1]
        for env in np.flatnonzero(~done.astype(bool)):
            done[env] = True
            flags[env]["TimeLimit.truncated"] = True


def add_demonstrations(
    model: OffPolicyAlgorithm,
    demonstrators: Sequence[Demonstrator],
    episodes: int,
    action_noise: float = 0.0,
    seed: int | None = None,
) -> DemonstrationSummary:
    """Run ``demonstrators`` (one per env of ``model``'s VecEnv) for ``episodes`` complete episodes and store
    every step in ``model.replay_buffer``.

    :param model: an off-policy algorithm with its env set (RD2, ApeXDDPG, or any SB3 off-policy algorithm)
    :param demonstrators: one controller per env, fed the env's unnormalised observation (with an asymmetric
        policy, ``actor_observation_dims``, the part its actor reads: the F/T reading of a ``critic_state`` env)
    :param episodes: complete episodes to collect (the envs run in parallel; an episode still running when the
        count is reached is stored too and ends as a time-limit truncation)
    :param action_noise: standard deviation of Gaussian noise on the demonstrated action, in units of the
        action range's half width (0: the controller's own actions)
    :param seed: seeds the env reset and the action noise
    :return: the collected episodes' returns and successes (``info["is_success"]``) and the steps taken
    :raises ValueError: on a missing env, a demonstrator count other than ``n_envs``, ``episodes < 1`` or a
        negative ``action_noise``
    """
    env = model.get_env()
    if env is None:
        raise ValueError("model has no env: create it with an env or call set_env() before add_demonstrations")
    if len(demonstrators) != env.num_envs:
        raise ValueError(f"demonstrators must have one controller per env ({env.num_envs}), got {len(demonstrators)}")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be a positive int, got {episodes!r}")
    if not np.isfinite(action_noise) or action_noise < 0:
        raise ValueError(f"action_noise must be a finite float >= 0, got {action_noise!r}")
    if model.replay_buffer is None:
        raise ValueError("model has no replay buffer")
    earlier = getattr(model, "demonstration_steps", [])
    if earlier and np.shape(earlier[0][2])[0] != env.num_envs:
        raise ValueError(
            f"the model holds demonstrations from {np.shape(earlier[0][2])[0]} envs; add more with the same number "
            f"of envs, not {env.num_envs}"
        )

    rng = np.random.default_rng(seed)
    if seed is not None:
        env.seed(seed)
    _end_running_episodes(model)  # the ones a learn() left running: the envs restart below
    _restart_episodes(model)
    vec_normalize = model._vec_normalize_env
    for demonstrator in demonstrators:
        demonstrator.reset()

    # a controller demonstrates to the actor what the actor will read, not the critics' simulator state
    actor_view = getattr(model.policy, "actor_observation", lambda observation: observation)
    recorder = _Recorder(model.replay_buffer)
    returns: list[float] = []
    successes: list[bool] = []
    running = np.zeros(env.num_envs)
    steps = 0
    while len(returns) < episodes:
        raw_obs = actor_view(np.asarray(model._last_original_obs))
        actions = np.stack([np.asarray(d(raw_obs[i]), dtype=np.float32) for i, d in enumerate(demonstrators)])
        buffer_actions = model.policy.scale_action(actions)
        if action_noise > 0:
            buffer_actions = np.clip(buffer_actions + action_noise * rng.standard_normal(buffer_actions.shape), -1, 1)
        actions = model.policy.unscale_action(buffer_actions).astype(np.float32)
        new_obs, rewards, dones, infos = env.step(actions)
        model._store_transition(recorder, buffer_actions, new_obs, rewards, dones, infos)  # type: ignore[arg-type]
        if vec_normalize is None:
            model._last_original_obs = model._last_obs
        steps += env.num_envs
        running += vec_normalize.get_original_reward() if vec_normalize is not None else rewards
        for i in np.flatnonzero(dones):
            returns.append(float(running[i]))
            successes.append(bool(infos[i].get("is_success", False)))
            running[i] = 0.0
            demonstrators[int(i)].reset()

    _end_running_episodes(model)  # the recurrent buffer releases the windows of the episodes still running
    recorder.end_open_episodes()
    keep = getattr(model, "set_demonstrations", None)
    if callable(keep):  # RD2 keeps them for its cloning term; earlier calls' episodes stay
        keep([*earlier, *recorder.steps])
    _restart_episodes(model)
    return DemonstrationSummary(tuple(returns[:episodes]), tuple(successes[:episodes]), steps)


def _end_running_episodes(model: OffPolicyAlgorithm) -> None:
    """End the replay's running episodes as time-limit truncations, where the replay segments episodes (RD2's)."""
    truncate = getattr(model.replay_buffer, "truncate_open_episodes", None)
    if callable(truncate):
        truncate()


def _restart_episodes(model: OffPolicyAlgorithm) -> None:
    """Leave the model as ``learn`` leaves it after its set-up: fresh episodes in every env, zero LSTM states."""
    env = model.get_env()
    assert env is not None
    model._last_obs = env.reset()  # type: ignore[assignment]
    vec_normalize = model._vec_normalize_env
    model._last_original_obs = vec_normalize.get_original_obs() if vec_normalize is not None else model._last_obs
    model._last_episode_starts = np.ones((env.num_envs,), dtype=bool)
    if hasattr(model, "_last_lstm_states"):
        model._last_lstm_states = None


class DemonstrationCallback(BaseCallback):
    """Store demonstrations when training starts (:func:`add_demonstrations`), once per model.

    A resumed run whose model already holds demonstrations (RD2's ``demonstration_steps``) or has trained
    (``num_timesteps > 0``) gets none again.

    :param episodes: complete episodes to demonstrate
    :param action_noise: Gaussian noise on the demonstrated actions (normalised units)
    :param seed: seeds the demonstrations' resets and noise (default: the model's ``seed``)
    :param verbose: 1 prints what was stored
    :param controller_kwargs: keywords of each env's ``scripted_controller(**controller_kwargs)``
        (:class:`rd2_envs.scripted.ScriptedController`), e.g. ``rd2_envs.scripted.FORCE_REFLEX`` for a force
        reflex without the search
    """

    def __init__(
        self,
        episodes: int = 20,
        action_noise: float = 0.0,
        seed: int | None = None,
        verbose: int = 0,
        controller_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(verbose)
        self.episodes = episodes
        self.action_noise = action_noise
        self.seed = seed
        self.controller_kwargs = dict(controller_kwargs or {})
        self.summary: DemonstrationSummary | None = None

    def demonstrators(self) -> list[Demonstrator]:
        """One controller per env; the default asks each env for its ``scripted_controller(**controller_kwargs)``."""
        return list(self.training_env.env_method("scripted_controller", **self.controller_kwargs))

    def _on_training_start(self) -> None:
        model = self.model
        if model.num_timesteps > 0 or getattr(model, "demonstration_steps", None):
            return
        if not isinstance(model, OffPolicyAlgorithm):
            raise TypeError(f"DemonstrationCallback needs an off-policy algorithm, got {type(model).__name__}")
        # the model's seed when none is given: a seeded run demonstrates the same episodes with the same noise
        seed = self.seed if self.seed is not None else model.seed
        self.summary = add_demonstrations(model, self.demonstrators(), self.episodes, self.action_noise, seed)
        self.logger.record("demonstrations/episodes", len(self.summary.returns))
        self.logger.record("demonstrations/success_rate", self.summary.success_rate)
        if self.verbose:
            print(
                f"demonstrations: {len(self.summary.returns)} episodes, {self.summary.steps} steps, "
                f"success {self.summary.success_rate:.2f}, mean return {np.mean(self.summary.returns):.1f}"
            )

    def _on_step(self) -> bool:
        return True
