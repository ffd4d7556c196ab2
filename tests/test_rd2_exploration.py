"""Ape-X per-actor exploration scales and the per-actor Gaussian noise."""

import numpy as np
import pytest

from sb3_rd2.common.exploration import PerActorGaussianNoise, actor_noise_scales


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
