# RecurrentPPO (sb3_contrib.RecurrentPPO): the paper's on-policy memory baseline (LSTM-PPO), in rl-zoo format.
# python -m sb3_rd2.zoo train --algo ppo_lstm --env rd2_envs/PegInHole-L1-v0 -conf zoo_configs/ppo_lstm.yml
# Values not given here are RecurrentPPO's defaults; each value given says why it differs.

# Every assembly task id (lap joint and peg in hole, all levels) shares the first entry (a YAML anchor).
# n_timesteps is the level-1 budget the environments are designed for; higher levels need more (--timesteps / -n).
rd2_envs/LapJoint-L1-v0: &assembly
  n_timesteps: !!float 1e5
  policy: MlpLstmPolicy
  n_envs: 4                     # as RD2 and Ape-X DDPG: four actors
  n_steps: 512                  # 2048 transitions per update: several whole episodes of a few hundred steps
  batch_size: 128               # 16 minibatches per epoch of the 2048 transitions
  learning_rate: !!float 3e-4   # the PPO default, also RD2's
  normalize: "dict(norm_obs=False, norm_reward=True)"  # observations are already scaled by the env; the -d / +100
                                #   reward is not, and PPO's value loss is sensitive to its scale
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), ortho_init=False)"  # RD2's 64-unit
                                #   layout (CPU regime); no orthogonal init, as in rl-zoo's tuned recurrent entries
  monitor_kwargs: "dict(info_keywords=('is_success',))"  # keep success in rl-zoo's monitor files (plot_train -y success)

rd2_envs/LapJoint-v0: *assembly
rd2_envs/LapJoint-L2-v0: *assembly
rd2_envs/LapJoint-L3-v0: *assembly
rd2_envs/LapJoint-L4-v0: *assembly
rd2_envs/LapJoint-L5-v0: *assembly
rd2_envs/PegInHole-v0: *assembly
rd2_envs/PegInHole-L1-v0: *assembly
rd2_envs/PegInHole-L2-v0: *assembly
rd2_envs/PegInHole-L3-v0: *assembly
rd2_envs/PegInHole-L4-v0: *assembly
rd2_envs/PegInHole-L5-v0: *assembly

# rl-zoo's tuned entry for this task, unchanged except the budget.
PendulumNoVel-v1:
  n_timesteps: !!float 5e4      # the budget of the comparison in benchmarks/RESULTS.md (rl-zoo tunes for 1e5)
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 4
  n_steps: 1024
  gae_lambda: 0.95
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  use_sde: true
  sde_sample_freq: 4
  policy_kwargs: "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, enable_critic_lstm=True,
                  net_arch=dict(pi=[64], vf=[64]))"

default:
  n_timesteps: !!float 1e5
  policy: MlpLstmPolicy
