"""The policies shipped in ``sb3_rd2/policies/`` load with the current code and act in their environments; a policy
of the current environments solves its level."""

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401  (registers the ids)
from sb3_rd2 import RD2
from sb3_rd2.commands.demo import (
    SHIPPED,
    SHIPPED_BEFORE_CONTACT_FIX,
    SHIPPED_LEVEL,
    SHIPPED_STALE,
    SHIPPED_TRAINING,
    shipped_policy,
)

ENV_IDS = {"peg-in-hole": "rd2_envs/PegInHole-L3-v0", "lap-joint": "rd2_envs/LapJoint-L5-v0"}


def test_every_shipped_file_is_a_known_task():
    import pathlib

    import sb3_rd2

    shipped = {path.name for path in (pathlib.Path(sb3_rd2.__file__).parent / "policies").glob("*.zip")}
    assert shipped <= set(SHIPPED.values())
    assert set(SHIPPED_STALE) == set(SHIPPED) == set(SHIPPED_LEVEL) == set(SHIPPED_TRAINING) == set(SHIPPED_BEFORE_CONTACT_FIX)
    assert all(SHIPPED[task].endswith(f"_L{SHIPPED_LEVEL[task]}.zip") for task in SHIPPED), "named after the last level"


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(ENV_IDS))
def test_shipped_policy_loads_and_acts_in_its_env(task):
    """Every shipped policy, stale or not, loads with the current code and acts through the recurrent ``predict``
    like any model, for the transfer pipeline."""
    env_id = ENV_IDS[task]
    assert env_id.endswith(f"-L{SHIPPED_LEVEL[task]}-v0"), "run each policy at the level it was trained at"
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


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(task for task, stale in SHIPPED_STALE.items() if not stale))
def test_a_current_shipped_policy_solves_its_level_robotless(task):
    """A policy of the current environments assembles its level from the level's own starts, through the path
    ``rd2 demo`` takes (its observation statistics found beside it), where the open-loop baseline assembles none."""
    from sb3_rd2.evaluation import BASELINES, OPEN_LOOP, evaluate_transfer

    path = shipped_policy(task)
    assert path is not None, f"sb3_rd2/policies/{SHIPPED[task]} is missing"
    cells = evaluate_transfer(path, task=task, robots=["robotless"], episodes=10, level=SHIPPED_LEVEL[task], seed=500)
    learned = [cell for cell in cells if cell.policy not in BASELINES]
    open_loop = [cell for cell in cells if cell.policy == OPEN_LOOP]
    assert len(learned) == 1 and len(open_loop) == 1
    assert learned[0].successes >= 8, f"{SHIPPED[task]}: {learned[0].successes}/10 at level {SHIPPED_LEVEL[task]}"
    assert learned[0].successes >= open_loop[0].successes + 5
