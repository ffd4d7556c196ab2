"""A start-range curriculum: train on a level's starts widened towards the easy ones, evaluate on the level.

A force-guided level is hard to learn from exploration alone when the successes it needs almost never happen
(PegInHole-L2: at most 1 episode in 40 under any noise process, RESULTS.md "How often exploration alone
assembles PegInHole-L2"). Drawing the training starts' lateral offsets from ``[low, high]`` with ``low`` inside
the fit's capture puts easy, nearly aligned starts beside the level's own: those succeed by pressing, the ones
just beyond the capture succeed after a short slide in the right direction, and the critic can learn from them
which way the contact's reading points. The task itself is unchanged (observation, action, reward, success
test); only the training starts are, and the evaluation env, built apart, keeps the level's starts.

    model.learn(100_000, callback=StartRangeCallback(lateral_mm=(0.0, 8.0)))

or in a zoo entry: ``callback: [{sb3_rd2.common.curriculum.StartRangeCallback: {lateral_mm: [0.0, 8.0]}}]``.
``yaw_deg`` widens the rotation about z the same way, for a policy that must face rotated starts beyond its
level's (the lap joint's 5 degree column of the paper's Table II, where LapJoint-L2 draws at most 1 degree).
The envs must offer ``set_start_range`` (``rd2_envs``' assembly envs do). With ``actors="async"`` each actor
sets the range on the envs it builds (``call_on_actor_envs``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from stable_baselines3.common.callbacks import BaseCallback

from rd2_envs.tasks.base import magnitude_range


class StartRangeCallback(BaseCallback):
    """Set the training envs' start ranges when training starts (``env.set_start_range``).

    :param lateral_mm: ``(min, max)`` magnitude of the lateral start offset, in millimetres
    :param yaw_deg: ``(min, max)`` magnitude of the start's rotation about z, in degrees (either sign); ``None``
        keeps the level's
    :param verbose: 1 prints the ranges set
    :raises ValueError: for a range that is not two numbers with ``0 <= min <= max``
    """

    def __init__(
        self, lateral_mm: Sequence[float] = (0.0, 8.0), yaw_deg: Sequence[float] | None = None, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        self.lateral_mm = magnitude_range("lateral_mm", lateral_mm, "mm")
        self.yaw_deg = None if yaw_deg is None else magnitude_range("yaw_deg", yaw_deg, "deg")

    def _on_training_start(self) -> None:
        env = self.training_env
        if not env.has_attr("set_start_range"):
            spec = env.get_attr("spec", indices=[0])[0]
            raise ValueError(
                "StartRangeCallback needs envs with set_start_range (rd2_envs' assembly envs), got "
                f"{getattr(spec, 'id', type(env.unwrapped).__name__)}"
            )
        lateral = tuple(v * 1e-3 for v in self.lateral_mm)
        yaw = None if self.yaw_deg is None else tuple(math.radians(v) for v in self.yaw_deg)
        if getattr(self.model, "actors", "sync") == "async":
            # the actors build their own envs, in their own processes
            self.model.call_on_actor_envs("set_start_range", lateral, yaw)  # type: ignore[attr-defined]
        else:
            # from each env's next reset on (the episodes running now finish from the level's starts: restarting
            # them here would cut episodes that the replay is segmenting)
            env.env_method("set_start_range", lateral, yaw)
        if self.verbose:
            yaw_text = "the level's yaw" if self.yaw_deg is None else f"yaw {self.yaw_deg[0]:g}-{self.yaw_deg[1]:g} deg"
            print(f"start range: lateral offsets {self.lateral_mm[0]:g}-{self.lateral_mm[1]:g} mm, {yaw_text} in training")

    def _on_step(self) -> bool:
        return True


__all__ = ["StartRangeCallback"]
