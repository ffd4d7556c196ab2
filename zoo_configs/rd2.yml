# RD2 (sb3_rd2.RD2): recurrent distributed DDPG, in rl-zoo format.
# python -m sb3_rd2.zoo train --algo rd2 --env rd2_envs/PegInHole-L1-v0
# rd2 train --algo rd2 --env rd2_envs/PegInHole-L1-v0
# (this file is the default config of both, and of rd2 pbt)
# Values not given here are RD2's defaults; each value given says why it differs. Most defaults are the paper's
# (eta 0.9, beta 0.4, Table I's networks), but not the target update: RD2's default is SB3's soft update every
# gradient step (tau 0.005), where the paper copies the networks every 25 000-100 000 steps (its PBT range; tau 1
# with target_update_interval, what `rd2 pbt`'s rd2 space uses).

# Every assembly task id (peg in hole and lap joint, all levels) builds on the first entry (a YAML anchor); the lap
# joint, and both tasks from level 2 on, add demonstrations. n_timesteps is the level-1 budget the environments are designed for; higher levels
# need more (--timesteps / -n).
rd2_envs/PegInHole-L1-v0: &assembly
  n_timesteps: !!float 1e5
  policy: LSTMPolicy
  n_envs: 2                     # two actors, Ape-X scales 0.3 and 0.3^8 (the paper: 8 actors; 2 CPU cores here)
  learning_rate: !!float 1e-3   # the critic's rate
  actor_learning_rate: !!float 1e-4  # a tenth of the critic's: with a zero F/T reading the actor's output is
                                #   in effect a bias vector that Adam drives into a corner of the action box
                                #   within a few hundred updates at the critic's rate (RESULTS.md, "Learnability")
  policy_delay: 2               # TD3's learner (with n_critics=2 and target_policy_noise): the only variant
  target_policy_noise: 0.2      #   that learned PegInHole-L1 (2 of 2 seeds at 100 % by 24k-40k steps); the
                                #   paper's single-critic DDPG learner did not (RESULTS.md)
  learning_starts: 2000         # about 13 episodes of random motion before learning
  buffer_size: 200000           # holds the whole run: no forgetting within the budget
  sequence_length: 16           # the low end of the paper's PBT range {16..128}; the measured runs used it
  train_freq: 2                 # steps per actor: one gradient step per 4 transitions
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], n_critics=2)"  # Table I's layout
                                #   at 64 units (a 256-unit LSTM step costs about 10x more on one core; set 256
                                #   for the paper's sizes) plus one 64-unit layer after the LSTM, without which
                                #   the critic's bounded LSTM output reaches returns of -1000 only slowly
                                #   (PendulumNoVel: -1523 vs -295 at 10k); two critics for TD3's clipped double Q
  monitor_kwargs: "dict(info_keywords=('is_success',))"  # keep success in rl-zoo's monitor files (plot_train -y success)

rd2_envs/PegInHole-v0: *assembly

# Levels 2-5 need a force-guided search in every episode, and exploration alone did not find it (PegInHole-L2:
# 0.05 at 60k). 20 scripted demonstrations with the cloning term, and the actor at the critic's rate so that the
# cloning term fits the demonstrated search within 10-20k steps (at 1e-4 it had not by 60k): PegInHole-L2 0.88 on
# average from 30k on, 3 of 3 seeds, the demonstrator 0.89; one seed each at 60k: L3 0.45 (the demonstrator 0.38),
# L4 0.20 (0.14) (RESULTS.md "Learnability" item 15); L5 takes the same settings.
rd2_envs/PegInHole-L2-v0: &peg_search
  <<: *assembly
  actor_learning_rate: !!float 1e-3
  demonstration_bc_weight: 4.0  # as the lap joint at L1
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 20
        verbose: 1
rd2_envs/PegInHole-L3-v0: *peg_search
rd2_envs/PegInHole-L4-v0: *peg_search
rd2_envs/PegInHole-L5-v0: *peg_search

# The lap joint's open-loop target is 1-5 % of the action range wide in five of six components (no chamfer guides
# it) and no learner found it from exploration (0 % in every run, RESULTS.md "Learnability"). 20 episodes of the
# force-only scripted controller (under 1 000 steps at L1, not counted in n_timesteps) and a cloning term keep the
# actor near them: 100 % in 2 of 2 seeds at 60k steps.
rd2_envs/LapJoint-L1-v0: &lap_joint
  <<: *assembly
  demonstration_bc_weight: 4.0  # ten times TD3+BC's 0.4: at 0.4 the critic's action gradients still pulled the
                                #   lateral components off the demonstrations (a 2 mm clearance needs them near 0)
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 20
        verbose: 1              # one line: episodes, steps, success of the demonstrations
rd2_envs/LapJoint-v0: *lap_joint

# Lap joint, levels 2-5: the offsets exceed the clearance. With the L1 settings RD2 peaked at 0.55 against the
# demonstrator's 0.84; the critic's action gradients pulled the actor off the demonstrated search. Cloning has to
# dominate here: weight 1000 (the Q term a thousandth of it) with the actor at the critic's rate, and 100
# demonstrated episodes (about 10 000 steps, not counted in n_timesteps): 0.90, 0.85, 0.80 at 60k (3 seeds), against
# 0.95 / 0.60 with 20 episodes and 0.30-0.55 with weights 4 and 20 (RESULTS.md "Learnability" item 14). L3: 0.75
# at 60k (1 seed, the demonstrator 0.52, item 15); L4-L5 take the same settings.
rd2_envs/LapJoint-L2-v0: &lap_search
  <<: *lap_joint
  actor_learning_rate: !!float 1e-3
  demonstration_bc_weight: 1000.0
  callback:
    - sb3_rd2.demonstrations.DemonstrationCallback:
        episodes: 100
        verbose: 1
rd2_envs/LapJoint-L3-v0: *lap_search
rd2_envs/LapJoint-L4-v0: *lap_search
rd2_envs/LapJoint-L5-v0: *lap_search

# Pendulum-v1 with the angular velocity masked: memory is needed to swing up.
PendulumNoVel-v1:
  n_timesteps: !!float 5e4      # the budget of the comparison in benchmarks/RESULTS.md
  policy: LSTMPolicy
  n_envs: 1                     # one actor with sigma 0.3: with 4 actors the Ape-X schedule (alpha 7) left three
                                #   almost noise-free (0.018, 0.001, 7e-5) and returns stayed near -1000 (RESULTS.md)
  gamma: 0.98                   # rl-zoo's tuned Pendulum-v1 value (DDPG, TD3): 200-step episodes, dense reward
  learning_rate: !!float 1e-3   # rl-zoo's tuned Pendulum-v1 DDPG value
  learning_starts: 1000         # 5 random episodes
  buffer_size: 200000           # holds the whole run
  train_freq: 4                 # one gradient step per 4 transitions
  n_step: 3                     # the low end of the paper's PBT range: short episodes, a dense reward
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64])"  # as on the assembly tasks; the
                                #   settings of benchmarks/studies/pendulum_novel.py (-145 over 3 seeds at 60k)

# Any other id: RD2's defaults.
default:
  n_timesteps: !!float 1e5
  policy: LSTMPolicy
