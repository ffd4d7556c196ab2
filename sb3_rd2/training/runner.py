"""Training a checked run: periodic evaluation into the run's log, checkpoints at the evaluated steps, resume."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.training.build import RunSpec, build_callbacks, build_model, build_vec_env, load_trained_agent
from sb3_rd2.training.run_dir import RunDir

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv


def evaluation_seed(run_seed: int) -> int:
    """The seed of a run's evaluation episodes (episode ``i``: this + ``i``), shared by the learners and baselines
    of a comparison with the same run seed."""
    return run_seed + 10_000


def evaluation_row(timesteps: int, returns: list[float], successes: list[bool], n_episodes: int) -> dict[str, float]:
    """One row of a run's evaluation log from the episodes of one evaluation."""
    import numpy as np

    return {
        "timesteps": timesteps,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "success_rate": float(np.mean(successes)) if successes else float("nan"),
        "n_episodes": n_episodes,
    }


def evaluate(
    model: Any,
    eval_env: VecEnv,
    n_episodes: int,
    deterministic: bool = True,
    timesteps: int | None = None,
    seed: int | None = None,
) -> dict[str, float]:
    """Evaluate ``model`` for ``n_episodes``; recurrent models get their state threaded.

    :param model: an SB3 model, or anything with ``predict(obs, state, episode_start, deterministic)``
    :param eval_env: the evaluation VecEnv (its VecNormalize statistics are synchronised from the model's env)
    :param n_episodes: number of episodes
    :param deterministic: deterministic actions
    :param timesteps: the row's ``timesteps``; default the model's ``num_timesteps``
    :param seed: episode ``i`` starts from a reset seeded ``seed + i`` (``eval_env`` must have one env), so that
        every evaluation with the same seed plays the same episodes: a learner's evaluations and its baselines' are
        paired. ``None``: SB3's ``evaluate_policy`` on the env as it is
    :return: an evaluation log row
    """
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import sync_envs_normalization

    if hasattr(model, "get_vec_normalize_env") and model.get_vec_normalize_env() is not None:
        sync_envs_normalization(model.get_env(), eval_env)
    steps = model.num_timesteps if timesteps is None else timesteps
    if seed is not None:
        return evaluation_row(steps, *_seeded_episodes(model, eval_env, n_episodes, deterministic, seed), n_episodes)
    successes: list[bool] = []

    def record_success(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
        if locals_["done"] and locals_["info"].get("is_success") is not None:
            successes.append(bool(locals_["info"]["is_success"]))

    episode_returns, _ = evaluate_policy(
        model, eval_env, n_eval_episodes=n_episodes, deterministic=deterministic, return_episode_rewards=True,
        callback=record_success, warn=False,
    )  # fmt: skip
    return evaluation_row(steps, list(episode_returns), successes, n_episodes)  # type: ignore[arg-type]


def _seeded_episodes(
    model: Any, eval_env: VecEnv, n_episodes: int, deterministic: bool, seed: int
) -> tuple[list[float], list[bool]]:
    """Returns and success flags of ``n_episodes`` episodes, episode ``i`` reset with seed ``seed + i``."""
    import numpy as np

    if eval_env.num_envs != 1:
        raise ValueError(f"a seeded evaluation plays one episode at a time: eval_env needs 1 env, has {eval_env.num_envs}")
    returns: list[float] = []
    successes: list[bool] = []
    for episode in range(n_episodes):
        eval_env.seed(seed + episode)
        obs = eval_env.reset()
        state, start, done, info = None, np.ones(1, dtype=bool), False, {}
        while not done:
            action, state = model.predict(obs, state=state, episode_start=start, deterministic=deterministic)
            obs, _rewards, dones, infos = eval_env.step(action)
            start, done, info = dones, bool(dones[0]), infos[0]
        returns.append(float(info["episode"]["r"]))  # Monitor's: the env's own reward, whatever normalises it
        if info.get("is_success") is not None:
            successes.append(bool(info["is_success"]))
    return returns, successes


def _evaluation_callback_class() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    class PeriodicEvaluation(BaseCallback):
        """Every ``eval_freq`` timesteps: evaluate, append a row to the run's log, log ``eval/*``, keep the best
        model (:meth:`RunDir.save_if_best`), checkpoint.

        Unlike SB3's ``EvalCallback`` the log survives a resume, and the checkpoint is taken at the evaluated step,
        so a resumed run continues the same curve.
        """

        def __init__(self, eval_env: VecEnv, spec: RunSpec, on_evaluated: Callable[[], None]) -> None:
            super().__init__(verbose=spec.verbose)
            self.eval_env = eval_env
            self.spec = spec
            self.run = RunDir(spec.run_dir)
            self.on_evaluated = on_evaluated
            self.next_eval = 0

        def _on_training_start(self) -> None:
            self.next_eval = (self.num_timesteps // self.spec.eval_freq + 1) * self.spec.eval_freq

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval += self.spec.eval_freq
                row = evaluate(self.model, self.eval_env, self.spec.n_eval_episodes, seed=evaluation_seed(self.spec.seed))
                self.run.append_evaluation(row)
                self.run.save_if_best(self.model, row)
                self.logger.record("eval/mean_reward", row["mean_return"])
                if row["success_rate"] == row["success_rate"]:  # not NaN
                    self.logger.record("eval/success_rate", row["success_rate"])
                self.on_evaluated()
            return True

    return PeriodicEvaluation


def tensorboard_available() -> bool:
    """Whether SB3's logger can write TensorBoard logs (it looked for ``tensorboard`` when it was imported)."""
    from stable_baselines3.common import logger

    return logger.SummaryWriter is not None


def train(spec: RunSpec) -> Path:
    """Train the run described by ``spec``, resuming from its checkpoint when there is one.

    A run that fails while it is being set up (a model the entry cannot build) leaves no folder behind when it
    made the folder itself.

    :return: the path of the final model; a finished run is not trained again
    :raises ValueError: when the algorithm cannot be built on the env
    """
    run = RunDir(spec.run_dir)
    if run.is_finished():
        return run.model
    created = not run.path.exists()
    run.path.mkdir(parents=True, exist_ok=True)
    resuming = run.has_checkpoint()
    env = eval_env = None
    try:
        if resuming:  # before the Monitor files are opened for appending
            run.cut_monitor_back()
        # with asynchronous actors the learner's env only gives the spaces: its Monitor file would stay empty beside
        # the actors' files, so the learner writes those instead (record_actor_episodes below)
        async_actors = spec.hyperparams.get("actors", "sync") == "async"
        monitor_dir = None if async_actors else run.monitor
        env = build_vec_env(spec, spec.n_envs, spec.seed, monitor_dir=monitor_dir, append_monitor=resuming)
        eval_env = build_vec_env(spec, 1, evaluation_seed(spec.seed), monitor_dir=None, eval_env=True)
        model, resumed = _load_or_create(spec, run, env)
        from sb3_rd2.common.actors.learner import AsyncActorsMixin

        if isinstance(model, AsyncActorsMixin) and model.actors == "async":  # their envs write no Monitor files
            model.record_actor_episodes(run.monitor, append=resumed)
    except BaseException:
        for vec_env in (env, eval_env):
            if vec_env is not None:
                vec_env.close()
        if created:
            shutil.rmtree(run.path, ignore_errors=True)
        raise
    try:
        if resumed and spec.verbose >= 1:
            print(f"resuming {run.path} from its checkpoint at step {model.num_timesteps}", flush=True)
        elif spec.trained_agent is not None and spec.verbose >= 1:
            print(f"continuing {spec.trained_agent} on {spec.env_id} from step 0", flush=True)
        run.write_hyperparams(spec.hyperparams)
        evaluation = _evaluation_callback_class()(eval_env, spec, on_evaluated=lambda: run.save_checkpoint(model))
        remaining = spec.total_timesteps - model.num_timesteps
        # A resumed run logs into a TensorBoard run of its own: continuing the interrupted one would draw the steps
        # between the checkpoint and the interruption twice in one series.
        tb_log_name = f"resumed_at_{model.num_timesteps}" if resumed else "run"
        if remaining > 0:
            model.learn(
                remaining, callback=[*build_callbacks(spec), evaluation], reset_num_timesteps=not resumed,
                progress_bar=spec.progress_bar, tb_log_name=tb_log_name,
            )  # fmt: skip
        rows = run.read_evaluations()
        if not rows or rows[-1]["timesteps"] < model.num_timesteps:
            row = evaluate(model, eval_env, spec.n_eval_episodes, seed=evaluation_seed(spec.seed))
            run.append_evaluation(row)
            run.save_if_best(model, row)
            run.save_checkpoint(model)  # the steps since the last evaluation, and their replay, are kept too
        run.save_final(model)
    finally:
        env.close()
        eval_env.close()
    origin = {} if spec.trained_agent is None else {"trained_agent": str(spec.trained_agent)}
    run.mark_done(algo=spec.algo, env_id=spec.env_id, seed=spec.seed, timesteps=int(model.num_timesteps), **origin)
    return run.model


def _load_or_create(spec: RunSpec, run: RunDir, env: VecEnv) -> tuple[BaseAlgorithm, bool]:
    """The checkpointed model (the evaluation log cut back to it), else the trained agent, else a new one."""
    tensorboard_log = str(run.tensorboard) if spec.tensorboard and tensorboard_available() else None
    model = run.load_checkpoint(get_algorithm(spec.algo), env, device=spec.device)
    if model is not None:
        # loading seeded everything with the run's seed, whose first episodes the run has had: go on from new ones
        model.set_random_seed(spec.seed + model.num_timesteps)
        model.tensorboard_log = tensorboard_log
        run.write_evaluations([row for row in run.read_evaluations() if row["timesteps"] <= model.num_timesteps])
        return model, True
    if spec.trained_agent is not None:
        return load_trained_agent(spec, env, tensorboard_log=tensorboard_log), False
    return build_model(spec, env, tensorboard_log=tensorboard_log), False
