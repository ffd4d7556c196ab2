# DDPG (stable_baselines3.DDPG): the memoryless, single-actor baseline, in rl-zoo format.
# python -m sb3_rd2.zoo train --algo ddpg --env PendulumNoVel-v1 -conf zoo_configs/ddpg.yml
# Values not given here are SB3's defaults; each value given says why it differs.

# Every assembly task id (peg in hole and lap joint, all levels) builds on the first entry (a YAML anchor); the lap
# joint, and the peg from level 2 on, add the demonstrations RD2 gets, so that comparisons stay on equal terms. n_timesteps is the level-1
# budget the environments are designed for; higher levels need more (--timesteps / -n).
rd2_envs/PegInHole-L1-v0: &assembly
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  noise_type: normal            # DDPG needs explicit exploration noise; Gaussian as in rl-zoo's tuned entries
  noise_std: 0.3                # the largest per-actor scale RD2 and Ape-X DDPG use, so exploration is comparable
  learning_starts: 2000         # a few episodes of random motion before learning (episodes are a few hundred steps)
  buffer_size: 200000           # holds the whole run: no forgetting within the budget
  learning_rate: !!float 3e-4   # RD2's default: the same step size for every learner in a comparison
  train_freq: 4                 # one gradient step per 4 transitions, as RD2 and Ape-X DDPG with their 4 actors
  policy_kwargs: "dict(net_arch=[64, 64])"  # as Ape-X DDPG: RD2's 64-unit layout with the LSTM replaced by FC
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

# rl-zoo's tuned Pendulum-v1 entry, with the velocity masked.
PendulumNoVel-v1:
  n_timesteps: !!float 5e4      # the budget of the comparison in benchmarks/RESULTS.md
  policy: MlpPolicy
  gamma: 0.98                   # rl-zoo's tuned value: 200-step episodes with a dense reward
  buffer_size: 200000           # holds the whole run
  learning_starts: 1000         # 5 random episodes; rl-zoo's 10000 would spend a fifth of this budget at random
  noise_type: normal            # rl-zoo's tuned exploration
  noise_std: 0.1
  learning_rate: !!float 1e-3   # rl-zoo's tuned value
  train_freq: 4                 # one gradient step per 4 transitions, as RD2 and Ape-X DDPG (rl-zoo: 1, 4x the compute)
  policy_kwargs: "dict(net_arch=[64, 64])"  # as Ape-X DDPG: RD2's width with the LSTM replaced by FC
                                #   (rl-zoo's tuned [400, 300] costs about 20x the compute per gradient step)

# Any other id: SB3's defaults with rl-zoo's usual exploration.
default:
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  noise_type: normal            # DDPG without noise does not explore
  noise_std: 0.1
