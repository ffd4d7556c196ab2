"""What makes RD2 learn a force-guided level from its own experience: one change at a time against a reference.

Every arm is a ``rd2 compare`` variant (:func:`sb3_rd2.compare.compare`): the zoo entry of ``zoo_configs/rd2.yml``
for the env, without demonstrations (``callback: null``, no cloning term) and with the actor at a tenth of the
critic's rate (the entry's level-1 learner), plus the arm's values. The open-loop and scripted baselines run beside
them, and ``--peers`` adds other learners from their own zoo entries without demonstrations (Ape-X DDPG with RD2's
learner options, RecurrentPPO) on the same budget. Finished runs are skipped, so the command resumes; the curves,
the plot with 95 % bands and the table of final success rates land in ``--out``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/rd2_ablation.py --env rd2_envs/PegInHole-L2-v0 \\
        --seeds 2 --timesteps 40000 --arms reference tared critic-ln --peers apex_ddpg ppo_lstm

``--list`` prints the arms.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from rd2_envs.scripted import FORCE_REFLEX

#: the values every arm starts from: no demonstrations, the level-1 learner's actor rate
REFERENCE = {"callback": None, "demonstration_bc_weight": 0.0, "actor_learning_rate": 1e-4}

#: the zoo entry's networks (64-unit LSTMs, one layer after them, two critics), with one more keyword
NETWORKS = "dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64], n_critics={n_critics}{extra})"

#: one change each (over REFERENCE and the zoo entry)
ARMS: dict[str, dict] = {
    "reference": {},
    # no per-episode offset at all (the additive noise stays); before env 0.4 the env did not tare, and this arm
    # measured how much of the problem the offset is, which a policy can only remove by lifting off and comparing
    "tared": {"env_kwargs": {"sensor_bias": [0.0, 0.0]}},
    # env 0.4 and later: the raw offset left in every reading, as the env read before it tared at reset
    "untared": {"env_kwargs": {"sensor_tare": False}},
    # LayerNorm in the critics' hidden layers
    "critic-ln": {"policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True")},
    # the previous action into the critic's LSTM, the current one after it (R2D2, Ni et al. 2022)
    "history-critic": {"policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_action_input='history'")},
    # both: the critic queried with the history that happened, and normalised
    "history-ln": {
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_action_input='history', critic_layer_norm=True")
    },
    # the paper's target update: hard copies (every 2 500 updates here, a tenth of the paper's shortest period,
    # for budgets of about 10^4 updates)
    "hard-target": {"tau": 1.0, "target_update_interval": 2500},
    # the paper's single-critic DDPG learner
    "ddpg-learner": {"policy_delay": 1, "target_policy_noise": 0.0, "policy_kwargs": NETWORKS.format(n_critics=1, extra="")},
    # four asynchronous actors (process backend) instead of two lock-step envs
    "async-4": {"actors": "async", "n_actors": 4, "n_envs": 1},
    # observations normalised by running statistics (VecNormalize): the centre-of-pressure torques that locate
    # the hole are a few hundredths of the observation's range, the contact force a few tenths
    "normalize-obs": {"normalize": "dict(norm_obs=True, norm_reward=False)"},
    # rewards scaled by the running standard deviation of the discounted return (VecNormalize): the critic fits
    # Q values of order 1 instead of about -200, where 1 mm of lateral progress is worth about 3
    "normalize-reward": {"normalize": "dict(norm_obs=False, norm_reward=True)"},
    # training starts widened to the easy ones (lateral offsets 0-8 mm instead of the level's 6-8 mm), the
    # evaluation on the level's own: a curriculum that puts successes in the replay (sb3_rd2.common.curriculum)
    "curriculum": {"callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [0.0, 8.0]}}]},
    # the same with the easiest starts left out (3-8 mm; the level's open-loop baseline assembles 10 of 10 starts
    # at 2-4 mm and 2 of 10 at 4-6 mm, success_by_offset.py), so more of the successes need a slide
    "curriculum-edge": {"callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [3.0, 8.0]}}]},
    # temporally correlated (pink) exploration noise at the same scales
    "pink-noise": {"exploration_noise_color": 1.0},
    # a penalty on the actor's squared actions (the Q term divided by its mean magnitude): the actor stays near
    # zero twist where the critic's action gradient is weak instead of climbing into a corner of the box
    "action-l2": {"action_l2_weight": 0.01},
    # 20 demonstrations of a force reflex without the search (no tare, a force loop holding 15 N, no compliance,
    # no slide or spiral), with white noise 0.3 on their actions, and a cloning term: what the actor clones is
    # the force loop; where the hole is has to come from its own exploration (reported as a run with
    # demonstrations: the reflex assembles only where pressing does). The tare is left out because its lift-off
    # depends on the step count alone: a clone of it lifted the peg off and never came back down
    "force-reflex-demos": {
        "callback": [
            {
                "sb3_rd2.demonstrations.DemonstrationCallback": {
                    "episodes": 20,
                    "action_noise": 0.3,
                    "verbose": 1,
                    "controller_kwargs": FORCE_REFLEX,
                }
            }
        ],
        "demonstration_bc_weight": 0.4,
        "actor_learning_rate": 1e-3,
    },
    # the 0.4 env's reference run (3-8 mm curriculum, LayerNorm critics) with the previous action executed into the
    # actor's LSTM beside each F/T reading: on a flat surface only the commanded twists say where the search is
    "edge-ln-prev-action": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [3.0, 8.0]}}],
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_previous_action=True"),
    },
    # the same, with every window started from the state its networks reach over the 32 steps before it in its
    # episode (R2D2's burn-in) instead of from zeros: trained on 48 steps of memory instead of 16
    "edge-ln-prev-action-burn-in": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [3.0, 8.0]}}],
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_previous_action=True"),
        "burn_in": 32,
    },
    # the lap joint's counterpart of edge-ln-prev-action: its level 2 draws x and y each 2-4 mm off, on random
    # sides, beyond the 1 mm half clearance; training draws them 1-4 mm, so that every start needs a slide in both
    # axes (none seats by pressing alone) and the shortest ones are under 1 mm
    "lap-edge-ln-prev-action": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [1.0, 4.0]}}],
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_previous_action=True"),
    },
    # the 0.4 env's reference run (3-8 mm curriculum, LayerNorm critics) with an asymmetric actor-critic: the critics
    # also read the piece's true pose error (simulator state, AssemblyEnv(critic_state=True)), the actor the F/T
    # reading alone, as deployed. The critic then need not infer from 16 readings where the hole is (the way to it
    # is barely decodable from them, direction_decodability.py) before its action gradient can point the actor there
    "edge-ln-critic-state": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [3.0, 8.0]}}],
        "env_kwargs": {"critic_state": True},
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_observation_dims=6"),
    },
    # the lap joint's counterpart of edge-ln-critic-state (training starts 1-4 mm off in x and y, as
    # lap-edge-ln-prev-action)
    "lap-edge-ln-critic-state": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [1.0, 4.0]}}],
        "env_kwargs": {"critic_state": True},
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_observation_dims=6"),
    },
    # the same with the training starts also rotated 0-6 deg about z (the level draws 0-1 deg), for a policy that
    # faces the 5 deg column of the paper's Table II; the evaluation keeps the level's starts
    "lap-edge-ln-critic-state-yaw": {
        "callback": [{"sb3_rd2.common.curriculum.StartRangeCallback": {"lateral_mm": [1.0, 4.0], "yaw_deg": [0.0, 6.0]}}],
        "env_kwargs": {"critic_state": True},
        "policy_kwargs": NETWORKS.format(n_critics=2, extra=", critic_layer_norm=True, actor_observation_dims=6"),
    },
    # more exploration on the second actor (scales 0.3 and 0.09 instead of 0.3 and 7e-5)
    "explore-wide": {"exploration_alpha": 1.0},
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--arms", nargs="+", default=["reference", "tared", "critic-ln"], choices=sorted(ARMS))
    parser.add_argument("--peers", nargs="*", default=[], choices=["apex_ddpg", "ppo_lstm", "ddpg"])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--timesteps", type=int, default=40_000)
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=pathlib.Path, default=None, help="default runs/ablation/<env>")
    parser.add_argument(
        "--set", type=json.loads, default={}, metavar="JSON",
        help='values on top of every RD2 arm, e.g. \'{"buffer_size": 1000000}\' for budgets beyond the entry\'s buffer',
    )  # fmt: skip
    parser.add_argument(
        "--peer-set", type=json.loads, default={}, metavar="JSON",
        help="values on top of every peer's entry, e.g. an arm's curriculum callback, so that the peers train on the "
        "same starts as the RD2 arm they are compared with",
    )  # fmt: skip
    parser.add_argument(
        "--trained-agent", default=None, metavar="PATH",
        help="continue these saved models (a curriculum over levels): a path with the fields {label} (rd2-<arm> or "
        "the peer), {algo} and {seed}, e.g. 'runs/ablation/L3/{label}/seed_{seed}/model.zip'",
    )  # fmt: skip
    parser.add_argument("--list", action="store_true", help="print the arms and exit")
    args = parser.parse_args()
    if args.list:
        for name, values in ARMS.items():
            print(f"{name}: {json.dumps(values)}")
        return 0
    from sb3_rd2.compare import compare

    out = args.out or pathlib.Path("runs") / "ablation" / args.env.split("/")[-1]
    variants = [(f"rd2-{name}", "rd2", {**REFERENCE, **ARMS[name], **args.set}) for name in dict.fromkeys(args.arms)]
    # their entries, no demonstrations
    variants += [(peer, peer, {"callback": None, **args.peer_set}) for peer in args.peers]
    result = compare(
        args.env, [], seeds=args.seeds, timesteps=args.timesteps, out_dir=out, jobs=args.jobs,
        eval_freq=args.eval_freq, n_eval_episodes=args.eval_episodes, variants=variants,
        trained_agent=args.trained_agent,
    )  # fmt: skip
    print(result["markdown"])
    print(f"wrote {result['csv']}, {result['plot']}, {result['table']}")
    for run_dir, message in result["failures"]:
        print(f"run {run_dir} failed: {message}", file=sys.stderr)
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
