# RecurrentPPO (LSTM-PPO) from its own experience, on the terms of zoo_configs/own_experience/rd2.yml where PPO
# can take them: the same training starts and normalised observations. Not the critic state: RecurrentPPO's
# actor and critic read the same observation, and the pose would give the actor what the task hides from it.
# The values of zoo_configs/ppo_lstm.yml otherwise. Measured on PegInHole-L3 and LapJoint-L2 (below).
rd2_envs/PegInHole-L2-v0: &peg_own_experience
  n_timesteps: !!float 2e5
  policy: MlpLstmPolicy
  n_envs: 4
  n_steps: 512
  batch_size: 128
  learning_rate: !!float 3e-4
  normalize: "dict(norm_obs=True, norm_reward=True)"  # the observations as RD2's; the reward as ppo_lstm.yml's
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), ortho_init=False)"
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 8.0]
  monitor_kwargs: "dict(info_keywords=('is_success',))"

rd2_envs/PegInHole-L3-v0:         # the same training starts as own_experience/rd2.yml's entry
  <<: *peg_own_experience
  n_timesteps: !!float 8e5         # RD2's budget (measured to 2e5: 0.03, its return falling)
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 10.0]

rd2_envs/LapJoint-L2-v0:          # the same training starts as own_experience/rd2.yml's entry
  <<: *peg_own_experience
  n_timesteps: !!float 4e5         # RD2's budget (measured to 2e5: 0.00 over 3 x 100 fresh episodes, RD2 0.37)
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 4.0]

# Not measured yet: the remaining levels with the rule of the measured entries, training starts from the near
# offsets to the level's far edge (peg from 3 mm, lap joint from 1 mm); the level's tilt and yaw stay.
rd2_envs/PegInHole-L4-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 12.0]
rd2_envs/PegInHole-L5-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 14.0]
rd2_envs/LapJoint-L3-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 6.0]
rd2_envs/LapJoint-L4-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 8.0]
        yaw_deg: [0.0, 5.0]     # as RD2's measured L4 entry
rd2_envs/LapJoint-L5-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 12.0]
