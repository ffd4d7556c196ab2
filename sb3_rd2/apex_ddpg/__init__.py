"""Ape-X DDPG: DDPG with prioritised n-step replay and per-actor exploration, the paper's main baseline."""

from sb3_rd2.apex_ddpg.apex_ddpg import ApeXDDPG
from sb3_rd2.apex_ddpg.buffers import PrioritizedNStepReplayBuffer
from sb3_rd2.apex_ddpg.policies import ApeXPolicy

__all__ = ["ApeXDDPG", "ApeXPolicy", "PrioritizedNStepReplayBuffer"]
