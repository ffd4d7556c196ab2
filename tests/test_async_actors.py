"""Asynchronous Ape-X actors (actors="async"): training through SB3's API, the learner's bookkeeping, faults."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rd2 import RD2, ApeXDDPG
from sb3_rd2.common.actors.learner import ActorFailedError, RowAssembler
from sb3_rd2.common.actors.protocol import ChunkWriter, env_spec_of

SMALL_RD2 = dict(
    learning_starts=100,
    batch_size=8,
    sequence_length=8,
    n_step=3,
    buffer_size=4000,
    actor_update_interval=5,
    policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16),
    seed=0,
)


def async_rd2(env="Pendulum-v1", **kwargs):
    return RD2("LSTMPolicy", env, **{**SMALL_RD2, "actors": "async", **kwargs})


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not reaped yet) is not running
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


class ActorPids(BaseCallback):
    """Remembers the actor processes; optionally kills one of them after some steps."""

    def __init__(self, kill_actor: int | None = None, at_call: int = 0) -> None:
        super().__init__()
        self.kill_actor, self.at_call, self.pids = kill_actor, at_call, []

    def _on_step(self) -> bool:
        if not self.pids:
            self.pids = [process.pid for process in self.model.actor_pool.processes]
        if self.kill_actor is not None and self.n_calls == self.at_call:
            os.kill(self.pids[self.kill_actor], signal.SIGKILL)
        return True


@pytest.mark.slow
def test_rd2_async_trains_through_sb3_tools(tmp_path):
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=1)  # each actor rebuilds two envs from the spec
    # the floor keeps the learner training while the actors outrun it (on 2 busy cores they can deliver the whole
    # budget before its first update)
    model = async_rd2(env, n_actors=2, replay_ratio_floor=0.05)
    assert model.replay_buffer.n_envs == 4  # one replay column per env of each actor
    eval_env = gym.make("Pendulum-v1")
    evaluation = EvalCallback(eval_env, eval_freq=150, n_eval_episodes=1, log_path=str(tmp_path), verbose=0)
    checkpoints = CheckpointCallback(save_freq=300, save_path=str(tmp_path / "checkpoints"), name_prefix="rd2")
    pids = ActorPids()
    model.learn(1600, callback=[evaluation, checkpoints, pids], progress_bar=True)

    assert 1600 <= model.num_timesteps < 1600 + 4  # stops at the first row past total_timesteps
    assert model._n_updates > 0
    assert model.replay_buffer.n_windows > 0
    assert len(evaluation.evaluations_timesteps) >= 2  # EvalCallback ran on the learner
    assert list((tmp_path / "checkpoints").glob("rd2_*_steps.zip"))
    assert model.logger.name_to_value.get("async/policy_lag_mean", 0.0) >= 0.0
    assert len(pids.pids) == 2 and not any(alive(pid) for pid in pids.pids)  # the actors stopped with learn()
    # every stored episode of Pendulum ends by its time limit, in its own column, after 200 steps
    buffer = model.replay_buffer
    ends = np.flatnonzero(buffer.dones[: buffer.pos].any(axis=1))
    assert len(ends) and np.all(buffer.timeouts[: buffer.pos][buffer.dones[: buffer.pos]])
    assert 199 in ends
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=1)
    assert np.isfinite(mean_return)

    # save/load: same actions; the replay buffer saved and reloaded holds the same data
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "replay.pkl")
    loaded = RD2.load(tmp_path / "model.zip", env=make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    assert loaded.actors == "async" and loaded.n_actors == 2
    obs = np.random.default_rng(0).uniform(-1, 1, (3, 3)).astype(np.float32)
    state = state_loaded = None
    for step in range(3):
        start = np.array([step == 0])
        action, state = model.predict(obs[step : step + 1], state=state, episode_start=start)
        action_loaded, state_loaded = loaded.predict(obs[step : step + 1], state=state_loaded, episode_start=start)
        np.testing.assert_array_equal(action, action_loaded)
    loaded.load_replay_buffer(tmp_path / "replay.pkl")
    np.testing.assert_array_equal(loaded.replay_buffer.observations, buffer.observations)
    assert loaded.replay_buffer.n_windows == buffer.n_windows
    loaded.learn(300, reset_num_timesteps=False)  # training goes on from the reloaded replay
    assert loaded.num_timesteps >= model.num_timesteps + 300


@pytest.mark.slow
def test_apex_ddpg_async_trains():
    # pink exploration noise: the actors draw it themselves (sb3_rd2.common.actors.protocol)
    model = ApeXDDPG(
        "MlpPolicy", "Pendulum-v1", actors="async", n_actors=2, learning_starts=100, batch_size=16,
        buffer_size=4000, actor_update_interval=5, policy_kwargs=dict(net_arch=[16]), seed=0,
        exploration_noise_color=1.0, replay_ratio_floor=0.05,
    )  # fmt: skip
    model.learn(1000)
    assert model.num_timesteps >= 1000 and model._n_updates > 0
    assert model.replay_buffer.n_envs == 2
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=1)
    assert np.isfinite(mean_return)


def test_the_learner_writes_each_actors_episodes_to_a_monitor_file(tmp_path):
    from stable_baselines3.common.monitor import load_results

    model = async_rd2(n_actors=2, replay_ratio_cap=0.01)
    model.record_actor_episodes(tmp_path / "monitor")
    model.learn(1000)
    files = sorted(path.name for path in (tmp_path / "monitor").iterdir())
    assert files == ["actor_0.monitor.csv", "actor_1.monitor.csv"]
    first = load_results(str(tmp_path / "monitor"))  # SB3's reader takes them
    assert len(first) >= 4 and set(first["l"]) == {200}  # Pendulum's episodes end at their time limit
    assert sum(first["l"]) <= model.num_timesteps
    assert {"r", "l", "t", "is_success"} <= set(first.columns) and first["is_success"].isna().all()  # none reported
    np.testing.assert_allclose(sorted(first["r"]), sorted(info["r"] for info in model.ep_info_buffer), atol=1e-5)

    model.record_actor_episodes(tmp_path / "monitor", append=True)  # a resumed run goes on in the same files
    model.learn(800, reset_num_timesteps=False)
    lines = (tmp_path / "monitor" / "actor_0.monitor.csv").read_text().splitlines()
    assert sum(line.startswith("#") for line in lines) == 1 and lines[1] == "r,l,t,is_success"
    assert len(load_results(str(tmp_path / "monitor"))) >= len(first) + 2
    model.record_actor_episodes(None)
    model.learn(400)
    assert len(load_results(str(tmp_path / "monitor"))) >= len(first) + 2  # nothing more written, nothing lost
    with pytest.raises(ValueError, match=r'record_actor_episodes is for actors="async"'):
        RD2("LSTMPolicy", "Pendulum-v1", **SMALL_RD2).record_actor_episodes(tmp_path)


def test_replay_ratio_cap_bounds_the_updates():
    model = async_rd2(n_actors=1, replay_ratio_cap=0.01, learning_starts=100)
    model.learn(1200)
    transitions = model.num_timesteps - 100
    assert 0 < model._n_updates <= int(0.01 * transitions)


def test_async_actors_feed_the_previous_action_to_an_actor_that_reads_it():
    # the actor processes act through ActingNetwork, which raises without the previous actions
    kwargs = dict(net_arch=[16], lstm_hidden_size=16, actor_previous_action=True)
    model = async_rd2(n_actors=2, policy_kwargs=kwargs)
    model.learn(600)
    assert model.num_timesteps >= 600
    batch = model.replay_buffer.sample(4)
    assert batch.previous_actions[:, 1:].abs().sum() > 0  # the actors' executed actions, read by the learner
    # the actors' rows can all arrive before the learner's first update on a loaded machine: train explicitly
    updates = model._n_updates
    model.train(gradient_steps=2, batch_size=8)
    assert model._n_updates == updates + 2


def test_rows_interleave_actors_whatever_their_chunks():
    def chunk(actor, start, steps, n_envs=2):
        writer = ChunkWriter(actor, steps, n_envs, (1,), 1)
        for t in range(start, start + steps):
            value = np.full((n_envs, 1), 100 * actor + t, dtype=np.float32)
            writer.add(value, value + 0.5, value[:, :1], value[:, 0], np.zeros(n_envs, bool), np.zeros(n_envs, bool), t)
        return writer.message()

    assembler = RowAssembler(2)
    assembler.push(chunk(0, 0, 5))
    assert assembler.pop_rows() is None  # actor 1 has sent nothing yet
    assembler.push(chunk(1, 0, 3))
    rows = assembler.pop_rows()
    assert rows["obs"].shape == (3, 4, 1)  # 3 rows of the 2 envs of each actor
    np.testing.assert_array_equal(rows["obs"][:, :, 0], [[0, 0, 100, 100], [1, 1, 101, 101], [2, 2, 102, 102]])
    np.testing.assert_array_equal(rows["versions"], [[0, 0], [1, 1], [2, 2]])
    assembler.push(chunk(1, 3, 4))
    rows = assembler.pop_rows()  # actor 0 has two steps left of its first chunk
    np.testing.assert_array_equal(rows["obs"][:, 0, 0], [3, 4])
    np.testing.assert_array_equal(rows["obs"][:, 2, 0], [103, 104])


def test_a_faster_actor_waits_for_the_rows_instead_of_piling_up_in_the_learner():
    import ctypes
    import multiprocessing as mp
    import queue
    import threading

    from sb3_rd2.common.actors.local import LocalChannel
    from sb3_rd2.common.actors.protocol import MAX_CHUNKS_AHEAD

    ctx = mp.get_context("spawn")
    data, rows, stop = queue.Queue(), ctx.Value(ctypes.c_long, 0, lock=False), threading.Event()
    channel = LocalChannel(data, None, None, None, stop, rows)
    chunk = {"kind": "steps", "versions": np.zeros(32, dtype=np.int64)}
    for _ in range(MAX_CHUNKS_AHEAD):  # as far ahead as it may be: nothing waits
        channel.put(chunk)
    assert data.qsize() == MAX_CHUNKS_AHEAD
    threading.Timer(0.3, lambda: setattr(rows, "value", 32)).start()  # the slowest actor's first chunk becomes rows
    start = time.monotonic()
    channel.put(chunk)
    assert time.monotonic() - start >= 0.25 and data.qsize() == MAX_CHUNKS_AHEAD + 1
    threading.Timer(0.1, stop.set).start()
    channel.put(chunk)  # ahead again: it waits until the run stops, and sends nothing
    assert stop.is_set() and data.qsize() == MAX_CHUNKS_AHEAD + 1


def test_rollout_callbacks_bracket_the_steps_the_learner_stores():
    events = []

    class Events(BaseCallback):
        def _on_rollout_start(self) -> None:
            events.append("start")

        def _on_step(self) -> bool:
            events.append("step")
            return True

        def _on_rollout_end(self) -> None:
            events.append("end")

    async_rd2(n_actors=2).learn(600, callback=Events())
    assert events.count("start") == events.count("end") > 0 and events.count("step") >= 300
    inside = False
    for event in events:  # every step inside a start/end pair, the pairs not nested
        assert (event == "start") != inside or event == "step"
        assert event != "step" or inside
        inside = {"start": True, "end": False}.get(event, inside)
    assert not inside


def test_the_learner_tells_the_actors_every_row_it_takes():
    assembler = RowAssembler(2)
    writer = ChunkWriter(0, 4, 1, (1,), 1)
    for t in range(4):
        writer.add(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1), np.zeros(1, bool), np.zeros(1, bool), t)
    assembler.push(writer.message())
    assert assembler.pop_rows() is None and assembler.rows_taken == 0
    writer = ChunkWriter(1, 4, 1, (1,), 1)
    for t in range(3):
        writer.add(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1), np.zeros(1, bool), np.zeros(1, bool), t)
    message = writer.message()
    assembler.push(message)
    assert len(assembler.pop_rows()["versions"]) == 3 and assembler.rows_taken == 3
    model = async_rd2(n_actors=2)
    acknowledged = []

    class Rows(BaseCallback):
        def _on_step(self) -> bool:
            acknowledged.append((self.model.actor_pool._rows.value, self.model.num_timesteps))
            return True

    model.learn(600, callback=Rows())
    columns = model.replay_columns
    # every stored row was acknowledged before its callback: the actors' back-pressure counts it
    assert acknowledged and all(rows * columns >= steps for rows, steps in acknowledged)
    assert acknowledged[-1][0] * columns >= 600


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n_actors=0), "n_actors must be an integer >= 1"),
        (dict(actors="parallel"), "actors must be one of"),
        (dict(actor_backend="mpi"), "actor_backend must be one of"),
        (dict(actor_update_interval=0), "actor_update_interval must be an integer >= 1"),
        (dict(replay_ratio_cap=0.1, replay_ratio_floor=0.2), "replay_ratio_cap must be > 0 and >= replay_ratio_floor"),
        (dict(replay_ratio_floor=-1.0), "replay_ratio_floor must be a finite number >= 0"),
        (dict(train_freq=(1, "episode")), "needs an explicit replay_ratio_cap"),
    ],
)
def test_bad_settings_raise_before_anything_starts(kwargs, message):
    with pytest.raises(ValueError, match=message):
        async_rd2(**kwargs)
    with pytest.raises(ValueError, match=message):
        ApeXDDPG("MlpPolicy", "Pendulum-v1", **{"actors": "async", **kwargs})


def test_async_needs_a_rebuildable_env():
    from stable_baselines3.common.noise import NormalActionNoise

    class Unregistered(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (2,))
        action_space = gym.spaces.Box(-1, 1, (1,))

    with pytest.raises(ValueError, match="gymnasium spec"):
        async_rd2(Unregistered())
    with pytest.raises(ValueError, match="action_noise is not used"):
        async_rd2(action_noise=NormalActionNoise(np.zeros(1), np.ones(1)))
    from sb3_rd2.demonstrations import add_demonstrations

    class StandStill:
        def reset(self) -> None:
            pass

        def __call__(self, obs: np.ndarray) -> np.ndarray:
            return np.zeros(1, dtype=np.float32)

    with pytest.raises(ValueError, match='needs actors="sync"'):
        add_demonstrations(async_rd2(), [StandStill()], episodes=1)
    spec = env_spec_of(make_vec_env("Pendulum-v1", n_envs=1))
    assert spec.id == "Pendulum-v1" and not spec.additional_wrappers  # SB3's Monitor is left to the actors


class FailingPendulum(gym.Wrapper):
    """Pendulum that raises after a few steps (in the actors' processes)."""

    def __init__(self) -> None:
        super().__init__(gym.make("Pendulum-v1"))
        self.steps = 0

    def step(self, action):
        self.steps += 1
        if self.steps > 40:
            raise RuntimeError("the simulator broke")
        return super().step(action)


def test_actor_exception_stops_the_run_naming_the_actor():
    gym.register("FailingPendulum-v0", entry_point=FailingPendulum, max_episode_steps=200)
    model = async_rd2("FailingPendulum-v0", n_actors=2)
    pids = ActorPids()
    with pytest.raises(ActorFailedError, match=r"actor [01] failed(.|\n)*the simulator broke"):
        model.learn(5000, callback=pids)
    assert model.actor_pool is None
    assert pids.pids == [] or not any(alive(pid) for pid in pids.pids)


def test_sigkilled_actor_fails_the_run_with_a_clear_error():
    model = async_rd2(n_actors=2)
    pids = ActorPids(kill_actor=1, at_call=200)
    with pytest.raises(ActorFailedError, match=r"actor 1 \(process \d+\) was killed by SIGKILL; the run is stopped"):
        model.learn(100_000, callback=pids)
    assert not any(alive(pid) for pid in pids.pids)


SCRIPT = textwrap.dedent(
    """
    import sys
    from stable_baselines3.common.callbacks import BaseCallback
    from sb3_rd2 import RD2

    class Report(BaseCallback):
        def _on_step(self):
            if self.n_calls == 5:
                print(*[p.pid for p in self.model.actor_pool.processes], flush=True)
            return True

    if __name__ == "__main__":
        model = RD2("LSTMPolicy", "Pendulum-v1", actors="async", n_actors=2, learning_starts=100, batch_size=8,
                    sequence_length=8, n_step=3, policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16))
        model.learn(10_000_000, callback=Report())
    """
)


def session_processes(session: int) -> list[int]:
    """Running processes of a session (the learner, its fork server and its actors)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    fields = stat.read().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[3]) == session and fields[0] != "Z":
                pids.append(int(entry))
    return pids


def test_ctrl_c_leaves_no_process_behind(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    # its own session and process group, so that SIGINT goes to the whole group as Ctrl-C in a terminal does
    # SIGINT at its default disposition, as in a terminal: a test runner's worker may ignore it, and an ignored
    # signal stays ignored across exec (Python then never raises KeyboardInterrupt)
    learner = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        line = learner.stdout.readline()  # the actors' pids, once they are stepping
        pids = [int(pid) for pid in line.split()]
        assert len(pids) == 2 and all(alive(pid) for pid in pids)
        assert set(pids) < set(session_processes(learner.pid))
        os.killpg(learner.pid, signal.SIGINT)
        _, stderr = learner.communicate(timeout=60)
    finally:
        if learner.poll() is None:
            os.killpg(learner.pid, signal.SIGKILL)
    assert learner.returncode != 0
    assert "Interrupted: stopping 2 actors" in stderr and "KeyboardInterrupt" in stderr
    deadline = time.time() + 5
    while session_processes(learner.pid) and time.time() < deadline:
        time.sleep(0.1)
    assert session_processes(learner.pid) == []


@pytest.mark.slow
def test_actors_waiting_at_a_full_queue_stop_when_their_learner_is_killed(tmp_path):
    # a learner that trains far more than it reads (replay ratio floor 50): the actors wait at a full queue
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.replace("batch_size=8,", "batch_size=8, replay_ratio_cap=50.0, replay_ratio_floor=50.0,"))
    learner = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        pids = [int(pid) for pid in learner.stdout.readline().split()]
        assert len(pids) == 2 and all(alive(pid) for pid in pids)
        time.sleep(1.0)  # the queue fills
        os.kill(learner.pid, signal.SIGKILL)  # the learner alone: nothing can set the actors' stop flag
        learner.wait(timeout=10)
        deadline = time.time() + 15
        while any(alive(pid) for pid in pids) and time.time() < deadline:
            time.sleep(0.1)
        assert not any(alive(pid) for pid in pids)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(learner.pid, signal.SIGKILL)


def test_a_second_learn_from_step_zero_gives_the_actors_other_episodes():
    model = async_rd2(learning_starts=10**6, n_actors=1)  # warm-up actions only: what the actors draw
    model.learn(400)
    assert model.replay_buffer.pos == 400  # one actor, one env: a row a step
    model.learn(400, reset_num_timesteps=True)
    first, second = model.replay_buffer.observations[:400], model.replay_buffer.observations[400:800]
    assert not np.allclose(first, second)


def test_async_refuses_wrappers_its_actors_could_not_rebuild():
    from stable_baselines3.common.vec_env import VecFrameStack

    class Scaled(gym.RewardWrapper):  # records no constructor arguments
        def reward(self, reward):
            return 100.0 * reward

    with pytest.raises(ValueError, match=r"cannot rebuild the wrapper\(s\) Scaled"):
        env_spec_of(make_vec_env("Pendulum-v1", n_envs=1, wrapper_class=Scaled))
    with pytest.raises(ValueError, match="cannot rebuild the VecFrameStack"):
        env_spec_of(VecFrameStack(make_vec_env("Pendulum-v1", n_envs=1), n_stack=2))


@pytest.mark.parametrize("algorithm", ["rd2", "apex"])
def test_numpy_acting_matches_the_torch_network(algorithm):
    from sb3_rd2.common.actors.protocol import ActingNetwork, cpu_copy

    if algorithm == "rd2":
        model = RD2("LSTMPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, head_net_arch=[8]))
        module, recurrent = model.actor, True
    else:
        model = ApeXDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16, 8]))
        module, recurrent = model.actor, False
    fast, reference = ActingNetwork(cpu_copy(module), recurrent), ActingNetwork(cpu_copy(module), recurrent, use_numpy=False)
    assert fast._layers is not None and reference._layers is None
    rng = np.random.default_rng(0)
    flat = rng.normal(scale=0.5, size=sum(p.numel() for p in module.parameters())).astype(np.float32)
    fast.load_flat(flat)  # published weights reach both paths
    reference.load_flat(flat)
    for step in range(6):
        obs = rng.normal(size=(3, 3)).astype(np.float32)
        starts = np.array([step == 0, step == 3, False])
        np.testing.assert_allclose(fast.act(obs, starts), reference.act(obs, starts), atol=1e-5)


def acting_pair(policy_kwargs, rng):
    """An RD2 model and two acting copies of its actor, numpy and torch, all with the same random weights."""
    from sb3_rd2.common.actors.protocol import ActingNetwork, cpu_copy

    model = RD2(
        "LSTMPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, head_net_arch=[8], **policy_kwargs)
    )
    fast = ActingNetwork(cpu_copy(model.actor), True)
    reference = ActingNetwork(cpu_copy(model.actor), True, use_numpy=False)
    assert fast._layers is not None and reference._layers is None
    flat = rng.normal(scale=0.5, size=sum(p.numel() for p in model.actor.parameters())).astype(np.float32)
    fast.load_flat(flat)
    reference.load_flat(flat)
    model.actor.load_state_dict(reference.module.state_dict())
    return model, fast, reference


def test_acting_network_feeds_the_previous_action_on_both_paths():
    rng = np.random.default_rng(0)
    model, fast, reference = acting_pair(dict(actor_previous_action=True), rng)
    state = model.policy.initial_state(3)
    for step in range(6):
        obs = rng.normal(size=(3, 3)).astype(np.float32)
        previous = rng.uniform(-1, 1, size=(3, 1)).astype(np.float32)
        starts = np.array([step == 0, step == 3, False])
        actions = fast.act(obs, starts, previous)
        np.testing.assert_allclose(actions, reference.act(obs, starts, previous), atol=1e-5)
        # the learner's policy, given the same previous actions through its state, acts the same
        state = (state[0], state[1], previous.reshape(1, 3, 1))
        predicted, state = model.policy.predict(obs, state=state, episode_start=starts)
        np.testing.assert_allclose(model.policy.scale_action(predicted), actions, atol=1e-5)
    with pytest.raises(ValueError, match="previous_actions"):
        fast.act(obs, starts)


def test_acting_network_reads_only_the_actors_features_on_both_paths():
    """An asymmetric actor-critic's actor processes get the env's whole observation and must act on its leading
    features alone, as the learner's policy does."""
    rng = np.random.default_rng(1)
    model, fast, reference = acting_pair(dict(actor_observation_dims=2), rng)
    state = model.policy.initial_state(3)
    for step in range(5):
        obs = rng.normal(size=(3, 3)).astype(np.float32)
        starts = np.array([step == 0, False, step == 2])
        hidden = obs.copy()
        hidden[:, 2] = rng.normal(scale=10.0, size=3)  # what only the critics may read
        actions = fast.act(obs, starts)
        np.testing.assert_allclose(actions, reference.act(hidden, starts), atol=1e-5)
        predicted, state = model.policy.predict(hidden, state=state, episode_start=starts)
        np.testing.assert_allclose(model.policy.scale_action(predicted), actions, atol=1e-5)


class RecordingNetwork:
    """Stands in for an actor's acting network: records what the policy reads and which weights it got."""

    def __init__(self) -> None:
        self.read: list[np.ndarray] = []
        self.loaded: list[np.ndarray] = []

    def act(self, observations, episode_starts, previous_actions=None):
        self.read.append(np.array(observations))
        return np.zeros((len(observations), 1), dtype=np.float32)

    def load_flat(self, flat):
        self.loaded.append(np.array(flat))


class TwoChunkChannel:
    """Takes two chunks; after the first it offers new weights followed by new observation statistics."""

    def __init__(self, weights: np.ndarray) -> None:
        self.messages: list[dict] = []
        self.weights = weights

    def put(self, message):
        self.messages.append(message)

    def newer_weights(self, version):
        return (version + 1, self.weights) if len(self.messages) == 1 else None

    def stopped(self):
        return len(self.messages) >= 2


def test_async_actors_read_observations_normalised_with_the_learners_statistics():
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_rd2.common.actors.protocol import published_vector, run_actor

    with pytest.raises(ValueError, match="norm_reward=False"):
        async_rd2(VecNormalize(make_vec_env("Pendulum-v1", n_envs=1), norm_reward=True))
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0), norm_reward=False)
    env.obs_rms.mean[:], env.obs_rms.var[:] = (0.5, -0.5, 1.0), (4.0, 0.25, 9.0)
    model = async_rd2(env, n_actors=1, learning_starts=0)
    spec = model._actor_specs()[0]
    spec.network, spec.chunk_steps = RecordingNetwork(), 5
    env.obs_rms.mean[:] = (-1.0, 2.0, 0.0)  # the learner's statistics move before the next publication
    module, _ = model._acting_module()
    weights = published_vector(module, model._observation_normalization())
    channel = TwoChunkChannel(weights)
    run_actor(spec, channel)

    raw = np.concatenate([message["obs"][:, 0] for message in channel.messages])  # what the actor sent: raw
    read = np.concatenate(spec.network.read)
    first = (raw[:5] - (0.5, -0.5, 1.0)) / np.sqrt(np.array([4.0, 0.25, 9.0]) + env.epsilon)
    second = (raw[5:] - (-1.0, 2.0, 0.0)) / np.sqrt(np.array([4.0, 0.25, 9.0]) + env.epsilon)
    np.testing.assert_allclose(read, np.clip(np.concatenate([first, second]), -10, 10), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(spec.network.loaded[0], weights[: weights.size - 6])  # the network's part only


def test_async_learner_gathers_the_observation_statistics_and_keeps_raw_observations():
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0), norm_reward=False)
    model = async_rd2(env, n_actors=2)
    model.learn(600)
    assert env.obs_rms.count >= 600  # every stored row of both actors, as VecNormalize would have counted them
    stored = model.replay_buffer.observations[: model.replay_buffer.pos].reshape(-1, 3)
    # the replay keeps the raw observations (normalised when sampled): their spread is the statistics' spread
    np.testing.assert_allclose(stored.std(axis=0), np.sqrt(env.obs_rms.var), rtol=0.15)
    assert stored[:, 2].std() > 1.5  # raw angular velocity, not a normalised one
