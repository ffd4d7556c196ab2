# Ape-X DDPG (sb3_rd2.apex_ddpg.ApeXDDPG): RD2 without the LSTM and the sequence replay, in rl-zoo format.
# python -m sb3_rd2.zoo train --algo apex_ddpg --env rd2_envs/PegInHole-L1-v0   (this file is its default config)
# Values not given here are ApeXDDPG's defaults (n_step 5, priority_alpha 0.6 and is_beta 0.4 as in Ape-X and
# the paper, exploration 0.3 .. 0.3^8 as RD2); each value given says why it differs. Settings RD2 also has are
# set to RD2's values, so that the comparison isolates memory and sequence replay.

# Every assembly task id (peg in hole and lap joint, all levels) builds on the first entry (a YAML anchor); the lap
# joint, and the peg from level 2 on, add the demonstrations RD2 gets, so that comparisons stay on equal terms. n_timesteps is the level-1
# budget the environments are designed for; higher levels need more (--timesteps / -n).
rd2_envs/PegInHole-L1-v0: &assembly
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  n_envs: 2                     # as RD2: two actors, scales 0.3 and 0.3^8
  learning_starts: 2000         # as RD2
  buffer_size: 200000           # as RD2: holds the whole run
  batch_size: 512               # as RD2: 32 windows of 16 transitions per gradient step
  learning_rate: !!float 1e-3   # as RD2: the critic's rate
  actor_learning_rate: !!float 1e-4  # as RD2: a tenth of the critic's
  policy_delay: 2               # as RD2: TD3's learner (with n_critics=2 and target_policy_noise)
  target_policy_noise: 0.2
  train_freq: 2                 # as RD2: one gradient step per 4 transitions (2 steps of 2 actors)
  policy_kwargs: "dict(net_arch=[64, 64, 64], n_critics=2)"  # RD2's layout (FC 64, LSTM 64, FC 64) with the
                                #   LSTM replaced by an FC layer; two critics as RD2
  monitor_kwargs: "dict(info_keywords=('is_success',))"  # keep success in rl-zoo's monitor files (plot_train -y success)

rd2_envs/PegInHole-v0: *assembly
# Levels 2-5: the 20 scripted demonstrations RD2 gets there (zoo_configs/rd2.yml), in the replay.
rd2_envs/PegInHole-L2-v0: &peg_search
  <<: *assembly
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 20
        verbose: 1
rd2_envs/PegInHole-L3-v0: *peg_search
rd2_envs/PegInHole-L4-v0: *peg_search
rd2_envs/PegInHole-L5-v0: *peg_search

# The lap joint: the 20 scripted demonstrations of zoo_configs/rd2.yml, in the replay (no cloning term here).
rd2_envs/LapJoint-L1-v0: &lap_joint
  <<: *assembly
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 20
        verbose: 1
rd2_envs/LapJoint-v0: *lap_joint
# Lap joint, levels 2-5: the 100 demonstrated episodes RD2 gets there.
rd2_envs/LapJoint-L2-v0: &lap_search
  <<: *assembly
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 100
        verbose: 1
rd2_envs/LapJoint-L3-v0: *lap_search
rd2_envs/LapJoint-L4-v0: *lap_search
rd2_envs/LapJoint-L5-v0: *lap_search

PendulumNoVel-v1:
  n_timesteps: !!float 5e4      # the budget of the comparison in benchmarks/RESULTS.md
  policy: MlpPolicy
  n_envs: 1                     # as RD2: one actor with sigma 0.3
  gamma: 0.98                   # rl-zoo's tuned Pendulum-v1 value, as RD2
  learning_rate: !!float 1e-3   # rl-zoo's tuned Pendulum-v1 DDPG value, as RD2
  learning_starts: 1000         # as RD2
  buffer_size: 200000           # holds the whole run
  train_freq: 4                 # as RD2: one gradient step per 4 transitions
  n_step: 3                     # as RD2
  policy_kwargs: "dict(net_arch=[64, 64])"  # as on the assembly tasks: RD2's width with the LSTM replaced by FC
                                #   (rl-zoo's DDPG uses [400, 300], about 20x the compute per gradient step)

default:
  n_timesteps: !!float 1e5
  policy: MlpPolicy
