batch_size: 128
callback:
- sb3_rd2.common.curriculum.StartRangeCallback:
    lateral_mm:
    - 1.0
    - 4.0
learning_rate: 0.0003
monitor_kwargs: dict(info_keywords=('is_success',))
n_envs: 4
n_steps: 512
n_timesteps: 400000.0
normalize: dict(norm_obs=True, norm_reward=True)
policy: MlpLstmPolicy
policy_kwargs: dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), ortho_init=False)
