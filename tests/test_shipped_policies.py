"""The policies shipped in ``sb3_rd2/policies/`` load with the current code and still solve their task."""

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2
from sb3_rd2.commands.demo import SHIPPED, SHIPPED_LEVEL, shipped_policy


def test_every_shipped_file_is_a_known_task():
    import pathlib

    import sb3_rd2

    shipped = {path.name for path in (pathlib.Path(sb3_rd2.__file__).parent / "policies").glob("*.zip")}
    assert shipped <= set(SHIPPED.values())


@pytest.mark.slow
@pytest.mark.parametrize(
    "task, env_id", [("peg-in-hole", "rd2_envs/PegInHole-L1-v0"), ("lap-joint", "rd2_envs/LapJoint-L2-v0")]
)
def test_shipped_policy_solves_its_task_robotless(task, env_id):
    assert env_id.endswith(f"-L{SHIPPED_LEVEL[task]}-v0"), "test each policy at the level it was trained at"
    path = shipped_policy(task)
    assert path is not None, f"sb3_rd2/policies/{SHIPPED[task]} is missing"
    model = RD2.load(path, device="cpu")
    env = gym.make(env_id)
    successes = []
    for seed in (7, 8, 9):
        obs, _ = env.reset(seed=seed)
        state, start, done, info = None, True, False, {}
        while not done:
            action, state = model.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            start, done = False, terminated or truncated
        successes.append(info["is_success"])
    env.close()
    assert all(successes), successes
