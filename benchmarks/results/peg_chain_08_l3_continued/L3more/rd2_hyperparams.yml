action_l2_weight: 0.1
actor_learning_rate: 0.0001
buffer_size: 1000000
callback:
- sb3_rd2.common.curriculum.StartRangeCallback:
    lateral_mm:
    - 3.0
    - 10.0
demonstration_bc_weight: 0.0
env_kwargs:
  critic_state: true
learning_rate: 0.001
learning_starts: 2000
monitor_kwargs: dict(info_keywords=('is_success',))
n_envs: 2
n_timesteps: 200000
normalize: dict(norm_obs=True, norm_reward=False)
policy: LSTMPolicy
policy_delay: 2
policy_kwargs: dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], n_critics=2,
  critic_layer_norm=True, actor_observation_dims=6)
sequence_length: 16
target_policy_noise: 0.2
train_freq: 2
