"""The policies shipped in ``sb3_rd2/policies/`` load with the current code and act in their environments."""

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2
from sb3_rd2.commands.demo import SHIPPED, SHIPPED_LEVEL, SHIPPED_STALE, shipped_policy


def test_every_shipped_file_is_a_known_task():
    import pathlib

    import sb3_rd2

    shipped = {path.name for path in (pathlib.Path(sb3_rd2.__file__).parent / "policies").glob("*.zip")}
    assert shipped <= set(SHIPPED.values())


@pytest.mark.slow
@pytest.mark.parametrize(
    "task, env_id", [("peg-in-hole", "rd2_envs/PegInHole-L1-v0"), ("lap-joint", "rd2_envs/LapJoint-L2-v0")]
)
def test_shipped_policy_loads_and_acts_in_its_env(task, env_id):
    """The shipped policies predate the 0.2 environments (contact starts, seated success, the sensor model), so
    they are not expected to solve them: ``rd2 demo`` says so (``SHIPPED_STALE``). They must still load with the
    current code and act through the recurrent ``predict`` like any model, for the transfer pipeline."""
    assert env_id.endswith(f"-L{SHIPPED_LEVEL[task]}-v0"), "run each policy at the level it was trained at"
    assert SHIPPED_STALE, "retrained policies must solve their level again: restore the success assertion"
    path = shipped_policy(task)
    assert path is not None, f"sb3_rd2/policies/{SHIPPED[task]} is missing"
    model = RD2.load(path, device="cpu")
    env = gym.make(env_id)
    obs, _ = env.reset(seed=7)
    state, start, done, steps = None, True, False, 0
    while not done:
        action, state = model.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
        obs, _, terminated, truncated, _ = env.step(action)
        start, done, steps = False, terminated or truncated, steps + 1
    env.close()
    assert steps > 1 and state is not None
