"""RD2: Recurrent Distributed DDPG (Ape-X DDPG with LSTM actor and critic and prioritised sequence replay)."""

from sb3_rd2.rd2.buffers import RecurrentPrioritizedReplayBuffer
from sb3_rd2.rd2.policies import LSTMPolicy
from sb3_rd2.rd2.rd2 import RD2

__all__ = ["RD2", "LSTMPolicy", "RecurrentPrioritizedReplayBuffer"]
