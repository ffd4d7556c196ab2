"""The Ray backend: the same actors as Ray actors on a local Ray instance started here, the learner in this process."""

from __future__ import annotations

import numpy as np
import pytest
import ray
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rd2 import RD2
from sb3_rd2.common.actors.learner import ActorFailedError

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

SMALL = dict(
    learning_starts=100,
    batch_size=8,
    sequence_length=8,
    n_step=3,
    buffer_size=4000,
    actor_update_interval=5,
    policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16),
    seed=0,
)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


class RayActors(BaseCallback):
    """Remembers the Ray actors of the run; optionally kills one of them after some steps."""

    def __init__(self, kill_actor: int | None = None, at_call: int = 0) -> None:
        super().__init__()
        self.kill_actor, self.at_call, self.actors = kill_actor, at_call, []

    def _on_step(self) -> bool:
        self.actors = self.actors or list(self.model.actor_pool.actors)
        if self.kill_actor is not None and self.n_calls == self.at_call:
            ray.kill(self.model.actor_pool.actors[self.kill_actor])
        return True


def test_rd2_trains_with_ray_actors(local_ray):
    model = RD2("LSTMPolicy", "Pendulum-v1", actors="async", actor_backend="ray", n_actors=2, **SMALL)
    actors = RayActors()
    model.learn(1500, callback=actors)
    assert model.num_timesteps >= 1500 and model._n_updates > 0
    assert model.replay_buffer.n_envs == 2 and model.replay_buffer.n_windows > 0
    assert model.logger.name_to_value["async/policy_lag_mean"] >= 0
    assert model.actor_pool is None and len(actors.actors) == 2
    for actor in actors.actors:  # stopped with learn()
        with pytest.raises(ray.exceptions.RayActorError):
            ray.get(actor.__ray_ready__.remote(), timeout=10)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=1)
    assert np.isfinite(mean_return)


def test_a_killed_ray_actor_fails_the_run_naming_it(local_ray):
    model = RD2("LSTMPolicy", "Pendulum-v1", actors="async", actor_backend="ray", n_actors=2, **SMALL)
    with pytest.raises(ActorFailedError, match=r"actor 1 \(Ray actor\) died"):
        model.learn(1_000_000, callback=RayActors(kill_actor=1, at_call=200))


def test_closing_kills_a_store_too_busy_to_answer_instead_of_raising(monkeypatch):
    """The pool's close runs while an actor's failure is being raised: a slow store must not replace that error."""
    from sb3_rd2.common.actors import ray_backend

    killed = []

    class Remote:
        def remote(self):
            return "stop-ref"

    class Store:
        stop = Remote()

    class Data:
        def shutdown(self):
            killed.append("queue")

    def get(ref, timeout=None):
        raise ray.exceptions.GetTimeoutError("Get timed out: some object(s) not ready.")

    pool = object.__new__(ray_backend.RayActorPool)
    pool._store, pool._data, pool.actors, pool._runs = Store(), Data(), ["actor 0", "actor 1"], []
    monkeypatch.setattr(ray, "get", get)
    monkeypatch.setattr(ray, "kill", killed.append)
    pool.close()
    assert killed == ["actor 0", "actor 1", pool._store, "queue"]


def test_more_actors_than_the_cluster_has_cpus_is_a_clear_error(local_ray, monkeypatch):
    import sb3_rd2.common.actors.ray_backend as ray_backend

    monkeypatch.setattr(ray_backend, "ACTOR_START_TIMEOUT_S", 10.0)
    model = RD2("LSTMPolicy", "Pendulum-v1", actors="async", actor_backend="ray", n_actors=3, **SMALL)  # 2 CPUs
    with pytest.raises(ValueError, match=r"[1-3] of n_actors=3 Ray actors did not start within 10 s .*the cluster has 2"):
        model.learn(500)
    assert model.actor_pool is None
