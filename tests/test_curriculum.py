"""The start-range curriculum: the env draws training starts from the range it is given, evaluation keeps its level."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2.common.curriculum import StartRangeCallback

pytest.importorskip("pybullet")


def lateral_offset_mm(env: gym.Env) -> float:
    p, _ = env.unwrapped.piece_pose_task()
    return float(np.linalg.norm(p[:2] - np.asarray(env.unwrapped.task.goal_position)[:2])) * 1e3


def test_resets_draw_from_the_range_set_and_the_level_again_after_none():
    env = gym.make("rd2_envs/PegInHole-L2-v0", guarded_approach=False)
    try:
        level = env.unwrapped.start_range
        assert level == pytest.approx((0.006, 0.008))
        env.unwrapped.set_start_range((0.0, 0.002))
        offsets = []
        for seed in range(8):
            env.reset(seed=seed)
            offsets.append(lateral_offset_mm(env))
        assert max(offsets) <= 2.0 + 1e-6
        env.unwrapped.set_start_range(None)
        env.reset(seed=0)
        assert 6.0 - 1e-6 <= lateral_offset_mm(env) <= 8.0 + 1e-6
        with pytest.raises(ValueError, match="lateral must be"):
            env.unwrapped.set_start_range((0.003, 0.001))
    finally:
        env.close()


def yaw_deg(env: gym.Env) -> float:
    _, q = env.unwrapped.piece_pose_task()  # (x, y, z, w); the tilt is under a degree, so this is the yaw
    return float(np.degrees(2.0 * np.arctan2(q[2], q[3])))


def test_a_yaw_range_rotates_the_starts_and_leaves_the_lateral_range_the_levels():
    env = gym.make("rd2_envs/LapJoint-L2-v0", guarded_approach=False)
    try:
        assert np.degrees(env.unwrapped.start_yaw_range) == pytest.approx((0.0, 1.0))
        env.unwrapped.set_start_range(yaw=(np.radians(4.0), np.radians(5.0)))
        assert env.unwrapped.start_range == pytest.approx((0.002, 0.004))
        yaws = []
        for seed in range(8):
            env.reset(seed=seed)
            yaws.append(yaw_deg(env))
        assert all(3.8 <= abs(y) <= 5.2 for y in yaws), yaws
        assert min(yaws) < 0 < max(yaws)  # either sign
        env.unwrapped.set_start_range()
        env.reset(seed=0)
        assert abs(yaw_deg(env)) <= 1.2
        with pytest.raises(ValueError, match=r"yaw must be .*\(rad\)"):
            env.unwrapped.set_start_range(yaw=(0.1, 0.05))
    finally:
        env.close()


def test_the_callback_sets_the_training_envs_only_and_the_async_actors_envs():
    pytest.importorskip("torch")
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rd2 import RD2

    with pytest.raises(ValueError, match="lateral_mm must be"):
        StartRangeCallback(lateral_mm=(3.0, 1.0))
    with pytest.raises(ValueError, match="yaw_deg must be"):
        StartRangeCallback(yaw_deg=(-1.0, 5.0))
    train, evaluation = make_vec_env("rd2_envs/PegInHole-L2-v0", n_envs=2), gym.make("rd2_envs/PegInHole-L2-v0")
    actor_envs = None
    try:
        model = RD2("LSTMPolicy", train, learning_starts=10**6, policy_kwargs=dict(net_arch=[8], lstm_hidden_size=8))
        model.learn(2, callback=StartRangeCallback(lateral_mm=(0.0, 1.5), yaw_deg=(0.0, 3.0)))
        assert train.get_attr("start_range") == [pytest.approx((0.0, 0.0015))] * 2
        assert train.get_attr("start_yaw_range") == [pytest.approx((0.0, np.radians(3.0)))] * 2
        assert evaluation.unwrapped.start_yaw_range == pytest.approx((0.0, np.radians(2.0)))  # the level's
        assert evaluation.unwrapped.start_range == pytest.approx((0.006, 0.008))
        # the asynchronous actors build their envs in their own processes: the range travels in their env factory
        model.actors = "async"
        _start(StartRangeCallback(lateral_mm=(2.0, 4.0)), model)
        actor_envs = model._actor_specs()[0].make_envs(seed=0)
        assert actor_envs.get_attr("start_range") == [pytest.approx((0.002, 0.004))] * 2
        actor_envs.reset()
        assert all(2.0 - 1e-6 <= lateral_offset_mm(env) <= 4.0 + 1e-6 for env in actor_envs.envs)
    finally:
        for env in (train, evaluation, actor_envs):
            if env is not None:
                env.close()


def test_the_callback_names_envs_without_a_start_range():
    pytest.importorskip("torch")
    from sb3_rd2 import RD2

    model = RD2("LSTMPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8], lstm_hidden_size=8))
    with pytest.raises(ValueError, match=r"set_start_range.*Pendulum-v1"):
        _start(StartRangeCallback(), model)


def _start(callback: StartRangeCallback, model) -> None:
    callback.init_callback(model)
    callback.on_training_start({}, {})
