"""Ape-X per-actor exploration scales, the per-actor Gaussian noise and its colored variant."""

import numpy as np
import pytest

from sb3_rd2.common.exploration import PerActorColoredNoise, PerActorGaussianNoise, actor_noise_scales, per_actor_noise


def test_scales_follow_the_apex_formula():
    scales = actor_noise_scales(4, sigma=0.4, alpha=7.0)
    expected = [0.4 ** (1 + 7.0 * i / 3) for i in range(4)]
    np.testing.assert_allclose(scales, expected)
    assert np.all(np.diff(scales) < 0)
    np.testing.assert_allclose(actor_noise_scales(1, sigma=0.3), [0.3])
    np.testing.assert_allclose(actor_noise_scales(3, sigma=0.3, alpha=0.0), [0.3] * 3)


def test_noise_has_one_scale_per_actor():
    np.random.seed(0)  # noqa: NPY002 (the noise draws from numpy's global state, like SB3's)
    noise = PerActorGaussianNoise(np.array([0.5, 0.01]), action_dim=3)
    draws = np.stack([noise() for _ in range(4000)])
    assert draws.shape == (4000, 2, 3)
    np.testing.assert_allclose(draws.std(axis=(0, 2)), [0.5, 0.01], rtol=0.05)


@pytest.mark.parametrize("kwargs", [{"n_actors": 0}, {"n_actors": 2, "sigma": -1.0}, {"n_actors": 2, "alpha": -1.0}])
def test_bad_input(kwargs):
    with pytest.raises(ValueError):
        actor_noise_scales(**kwargs)


def lag_one_correlation(draws: np.ndarray) -> float:
    series = draws[:, 0, 0]
    return float(np.corrcoef(series[:-1], series[1:])[0, 1])


@pytest.mark.parametrize("color", [1.0, 2.0])
def test_colored_noise_keeps_the_scales_and_is_correlated_in_time(color):
    noise = per_actor_noise(2, 3, sigma=0.5, alpha=7.0, color=color)
    assert isinstance(noise, PerActorColoredNoise)
    draws = np.stack([noise() for _ in range(4000)])
    assert draws.shape == (4000, 2, 3) and draws.dtype == np.float32
    np.testing.assert_allclose(draws.std(axis=(0, 2)), [0.5, 0.5**8], rtol=0.25)
    np.random.seed(0)  # noqa: NPY002
    white = np.stack([PerActorGaussianNoise(np.array([0.5, 0.5]), 3)() for _ in range(4000)])
    assert abs(lag_one_correlation(white)) < 0.05
    assert lag_one_correlation(draws) > {1.0: 0.3, 2.0: 0.8}[color]  # pink, then red: ever slower


def test_colored_noise_is_seeded_by_numpys_global_state_and_white_noise_stays_the_default():
    series = []
    for _ in range(2):
        np.random.seed(3)  # noqa: NPY002 (what SB3's set_random_seed does)
        noise = per_actor_noise(2, 3, sigma=0.3, alpha=7.0, color=1.0)
        series.append(np.stack([noise() for _ in range(50)]))
    np.testing.assert_array_equal(series[0], series[1])
    assert isinstance(per_actor_noise(2, 3, sigma=0.3, alpha=7.0), PerActorGaussianNoise)
    assert per_actor_noise(2, 3, sigma=0.0, alpha=7.0, color=1.0) is None
    with pytest.raises(ValueError, match="color"):
        PerActorColoredNoise(np.array([0.3]), 3, color=0.0, length=10, rng=np.random.default_rng(0))


def test_rd2_and_apex_explore_with_colored_noise_and_the_async_actors_get_it():
    from sb3_rd2 import RD2
    from sb3_rd2.apex_ddpg import ApeXDDPG

    model = RD2("LSTMPolicy", "Pendulum-v1", exploration_noise_color=1.0, learning_starts=10, seed=0,
                policy_kwargs={"net_arch": [8], "lstm_hidden_size": 8})  # fmt: skip
    assert isinstance(model.action_noise, PerActorColoredNoise)
    assert model.action_noise.process.time_steps == 200  # Pendulum's horizon
    model.learn(60)
    model.actors, model.n_actors = "async", 2
    specs = model._actor_specs()
    assert [spec.noise_color for spec in specs] == [1.0, 1.0] and specs[0].noise_length == 200
    apex = ApeXDDPG("MlpPolicy", "Pendulum-v1", exploration_noise_color=2.0, learning_starts=10, seed=0)
    assert isinstance(apex.action_noise, PerActorColoredNoise) and apex.action_noise.color == 2.0
    with pytest.raises(ValueError, match="exploration_noise_color"):
        RD2("LSTMPolicy", "Pendulum-v1", exploration_noise_color=-1.0)


@pytest.mark.parametrize("algorithm", ["rd2", "apex_ddpg"])
def test_loading_with_another_number_of_envs_rebuilds_the_per_actor_noise(tmp_path, algorithm):
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rd2.algorithms import get_algorithm

    algo_class = get_algorithm(algorithm)
    policy = "LSTMPolicy" if algorithm == "rd2" else "MlpPolicy"
    kwargs = {"policy_kwargs": {"net_arch": [8]}, "learning_starts": 10, "exploration_sigma": 0.3, "seed": 0}
    model = algo_class(policy, make_vec_env("Pendulum-v1", n_envs=2, seed=0), **kwargs)
    model.learn(20)
    np.testing.assert_allclose(model.action_noise.scales, actor_noise_scales(2, 0.3, 7.0))
    model.save(tmp_path / "model.zip")
    loaded = algo_class.load(tmp_path / "model.zip", env=make_vec_env("Pendulum-v1", n_envs=4, seed=1))
    np.testing.assert_allclose(loaded.action_noise.scales, actor_noise_scales(4, 0.3, 7.0))
    loaded.learn(20, reset_num_timesteps=False)  # a noise row per env: would fail with the saved two
    loaded.exploration_sigma = 0.5  # a setting changed after construction (as PBT does) reaches the next learn
    loaded.learn(4, reset_num_timesteps=False)
    np.testing.assert_allclose(loaded.action_noise.scales, actor_noise_scales(4, 0.5, 7.0))
    # an explicitly given noise is the user's and is kept
    given = PerActorGaussianNoise(np.array([0.1, 0.1]), 1)
    explicit = algo_class(policy, make_vec_env("Pendulum-v1", n_envs=2, seed=0), action_noise=given, **kwargs)
    explicit.learn(12)
    assert explicit.action_noise is given
