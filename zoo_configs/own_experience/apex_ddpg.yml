# Ape-X DDPG from its own experience, on RD2's terms (zoo_configs/own_experience/rd2.yml): the same curriculum,
# critic state, action penalty, normalisation and learner options, so that the comparison isolates memory and
# sequence replay. The values of zoo_configs/apex_ddpg.yml's level-1 entry, without demonstrations.
# RD2's critics have LayerNorm (critic_layer_norm); these critics have none, as in every measured Ape-X run of
# RESULTS.md. policy_kwargs' critic_layer_norm=True gives them RD2's, for a comparison that isolates memory alone.
rd2_envs/PegInHole-L2-v0: &peg_own_experience
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 2
  learning_starts: 2000
  buffer_size: 200000           # holds the whole run (the measured runs had 1e6, of which they filled 2e5)
  batch_size: 512               # as RD2: 32 windows of 16 transitions per gradient step
  learning_rate: !!float 1e-3
  actor_learning_rate: !!float 1e-4
  policy_delay: 2
  target_policy_noise: 0.2
  train_freq: 2
  action_l2_weight: 0.1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  env_kwargs:
    critic_state: true
  policy_kwargs: "dict(net_arch=[64, 64, 64], n_critics=2, actor_observation_dims=6)"
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 8.0]
  monitor_kwargs: "dict(info_keywords=('is_success',))"

rd2_envs/PegInHole-L3-v0:         # the same terms as own_experience/rd2.yml's entry
  <<: *peg_own_experience
  n_timesteps: !!float 8e5         # RD2's budget (measured to 6e5: 0.57 over 3 x 100 fresh episodes, RD2 0.71)
  buffer_size: 800000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 10.0]

rd2_envs/LapJoint-L2-v0:          # the same terms as own_experience/rd2.yml's entry
  <<: *peg_own_experience
  n_timesteps: !!float 4e5         # RD2's budget (measured: 0.95 over 3 x 100 fresh episodes, RD2 0.87; at L3-L5 0.42 / 0.16 / 0.02, RD2 0.66 / 0.43 / 0.23)
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 4.0]

# Not measured yet: the remaining levels with the rule of the measured entries, training starts from the near
# offsets to the level's far edge (peg from 3 mm, lap joint from 1 mm); the level's tilt and yaw stay.
rd2_envs/PegInHole-L4-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 12.0]
rd2_envs/PegInHole-L5-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 14.0]
rd2_envs/LapJoint-L3-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 6.0]
rd2_envs/LapJoint-L4-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 8.0]
        yaw_deg: [0.0, 5.0]     # as RD2's measured L4 entry
rd2_envs/LapJoint-L5-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  buffer_size: 400000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 12.0]
