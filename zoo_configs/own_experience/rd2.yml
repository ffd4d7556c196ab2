# RD2 from its own experience: no demonstrations (zoo_configs/rd2.yml clones the scripted controller from level 2 on).
# rd2 train --algo rd2 --env rd2_envs/PegInHole-L2-v0 --config zoo_configs/own_experience/rd2.yml
# python -m sb3_rd2.zoo train --algo rd2 --env rd2_envs/PegInHole-L2-v0 --conf-file zoo_configs/own_experience/rd2.yml
# rd2 pbt --algo rd2 --env rd2_envs/PegInHole-L2-v0 --config zoo_configs/own_experience/rd2.yml ...
# rd2 compare --env rd2_envs/PegInHole-L2-v0 --config-dir zoo_configs/own_experience --algos rd2 apex_ddpg ...
# The first five entries are measured (benchmarks/RESULTS.md: PegInHole-L2 in "The asymmetric critic with the
# restoring force", PegInHole-L3 and LapJoint-L2 in "The recipe as a config ... from own experience", "Level 3 of
# the peg at 800 000 steps" and "The lap joint at 400 000 steps", LapJoint-L4 in "LapJoint-L4 from the L2
# policies", LapJoint-L5 in "LapJoint-L5 from the L4 continuation"); every entry differs from the first only in the training starts and the budget. The reward, the
# observation the actor reads and the action stay the paper's.
rd2_envs/PegInHole-L2-v0: &peg_own_experience
  n_timesteps: !!float 2e5      # where every seed had a policy at 0.19-0.76 over 100 fresh episodes
  policy: LSTMPolicy
  n_envs: 2                     # as zoo_configs/rd2.yml: two actors, Ape-X scales 0.3 and 0.3^8
  learning_rate: !!float 1e-3
  actor_learning_rate: !!float 1e-4
  policy_delay: 2
  target_policy_noise: 0.2
  learning_starts: 2000
  buffer_size: 200000           # holds the whole run (the measured runs had 1e6, of which they filled 2e5)
  sequence_length: 16
  train_freq: 2
  action_l2_weight: 0.1         # the actor's action penalty: a restoring force towards zero twist, without which
                                #   the actor saturated a lateral component and pressed the peg off the hole
  normalize: "dict(norm_obs=True, norm_reward=False)"  # the largest single gain (0.17 -> 0.52 over 3 seeds): the
                                #   centre-of-pressure torques that locate the hole are ~0.05 in the raw reading
  env_kwargs:
    critic_state: true          # the critics also read the true pose of the piece (asymmetric actor-critic);
                                #   the actor reads the F/T sensor only (actor_observation_dims=6)
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], n_critics=2, critic_layer_norm=True, actor_observation_dims=6)"
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 8.0]  # training starts 3-8 mm off (the level's 6-8 mm and the nearer ones); evaluation
                                #   keeps the level's starts
  monitor_kwargs: "dict(info_keywords=('is_success',))"

rd2_envs/PegInHole-L3-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 8e5      # 0.85 pooled at 8e5 over 3 x 100 fresh episodes (0.71 at 6e5, 0.58 at 4e5, 0.32
                                #   at 2e5); the scripted controller 0.83 on the same episodes
  buffer_size: 800000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [3.0, 10.0] # the level's 7-10 mm and the nearer ones

rd2_envs/LapJoint-L2-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 4e5      # on rd2_envs 0.6 0.98 pooled at 4e5 over 3 x 100 fresh episodes (0.96-1.00 per seed);
                                #   before 0.6 0.87 (RESULTS.md "The own-experience chains on 0.6")
  buffer_size: 1000000          # the measured runs': it also holds the LapJoint-L4 continuation below
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 4.0]  # the level's 2-4 mm and the nearer ones

# A continuation, not a run from scratch: the LapJoint-L2 entry's run goes on at level 4 with its replay,
#   rd2 train --algo rd2 --env rd2_envs/LapJoint-L4-v0 --config zoo_configs/own_experience/rd2.yml \
#     -i L2_RUN/checkpoint/model.zip
# On rd2_envs 0.6: 0.99 pooled over 3 x 100 fresh L4 episodes (0.52 for the L2 policies unchanged), the scripted
# controller 0.51 on the same episodes; at L2 1.00, L3 1.00 and L5 0.96 (RESULTS.md "The own-experience chains on
# 0.6"; before 0.6 0.59 at L4, "LapJoint-L4 from the L2 policies").
rd2_envs/LapJoint-L4-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 2e5
  buffer_size: 1000000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 8.0]  # the level's 4-8 mm and the nearer ones
        yaw_deg: [0.0, 5.0]     # the level's 2.5-5 deg and the nearer ones (the L2 runs trained on 0-1 deg)

# The LapJoint-L4 entry's run goes on at level 5 the same way (-i L4_RUN/checkpoint/model.zip). On rd2_envs 0.6:
# 0.94 pooled over 3 x 100 fresh L5 episodes, the scripted controller 0.29 (RESULTS.md "The own-experience chains
# on 0.6"). Before 0.6: 0.44, seed 2 0.89 (sb3_rd2/policies/rd2_lap_joint_L5.zip), the scripted controller 0.46
# (RESULTS.md "LapJoint-L5 from the L4 continuation").
rd2_envs/LapJoint-L5-v0:
  <<: *peg_own_experience
  n_timesteps: !!float 1e5
  buffer_size: 1000000
  callback:
    - sb3_rd2.common.curriculum.StartRangeCallback:
        lateral_mm: [1.0, 12.0] # the level's 6-12 mm and the nearer ones
        yaw_deg: [0.0, 8.0]     # the level's 3-8 deg and the nearer ones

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
