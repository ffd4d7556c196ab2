action_l2_weight: 0.1
actor_learning_rate: 0.0001
batch_size: 512
buffer_size: 1000000
callback:
- sb3_rd2.common.curriculum.StartRangeCallback:
    lateral_mm:
    - 3.0
    - 14.0
env_kwargs:
  critic_state: true
learning_rate: 0.001
learning_starts: 2000
monitor_kwargs: dict(info_keywords=('is_success',))
n_envs: 2
n_timesteps: 100000
normalize: dict(norm_obs=True, norm_reward=False)
policy: MlpPolicy
policy_delay: 2
policy_kwargs: dict(net_arch=[64, 64, 64], n_critics=2, actor_observation_dims=6)
target_policy_noise: 0.2
train_freq: 2
