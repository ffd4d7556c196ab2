#!/usr/bin/env bash
# A task's own-experience chain, SEEDS seeds (default 3), with its replay carried from stage to stage (rd2_ablation.py's arms of
# the zoo_configs/own_experience/rd2.yml entries):
#   lap-joint:   400 000 steps at level 2, then 200 000 at level 4, then 100 000 at level 5
#   peg-in-hole: 800 000 steps at level 3, then 100 000 at level 5 (or, from the L3 stage's models, 200 000 more at
#                level 3: stage L3wide with level 5's lateral reach, 3-14 mm, stage L3more with the L3 stage's 3-10 mm)
# After each stage its curves, summary and training successes are copied to RESULTS_DIR/STAGE/, and every seed's
# final model is evaluated over the same 100 fresh robotless episodes (seeds 0-99) of levels 2-5 (the scripted and
# open-loop figures on those episodes are in benchmarks/results/levels_contact_breaking_1mm/; seed_pools.py pools
# them); at the end RESULTS_DIR/learning_curves.png has a panel per stage.
#
# Every step resumes: rd2_ablation.py skips finished runs and continues from a run's checkpoint, rd2 evaluate reuses
# its stored cells. So the same command picks the chain up where it stopped.
#
#   OMP_NUM_THREADS=1 bash benchmarks/studies/own_experience_chain.sh TASK RUNS_DIR RESULTS_DIR [STAGES...]
#
# TASK is lap-joint or peg-in-hole; STAGES default to the task's whole chain; PYTHON defaults to .venv/bin/python;
# SEEDS (default 3) seeds 0..SEEDS-1 train side by side, one process each (on 2 cores, 2 seeds finish a stage in
# about two thirds of the time of 3);
# EVAL_JOBS (default 2) evaluation cells run at a time. LEARNER (default rd2) runs the same chain, stages, budgets,
# training starts and fresh episodes with a peer instead: apex_ddpg (its zoo_configs/own_experience entries, which
# have RD2's learner options, critic state, action penalty and normalisation) or ppo_lstm (RecurrentPPO, its entries'
# own learner values; the training starts are the chain's). Give each learner its own RUNS_DIR and RESULTS_DIR.
# ACTORS=async (off-policy learners only) trains on the paper's architecture instead of the lock-step loop: N_ACTORS
# (default 2) asynchronous actor processes of one env each, with the Ape-X exploration scales of the lock-step
# recipe's two envs, and the learner held at its replay ratio (0.25 updates per transition, capped and floored).
# STEPS replaces the step budget of the stages given (a longer or shorter stage than the chain's); to run one stage
# of another chain's models, link that chain's earlier stage folders into RUNS_DIR (the chain continues from
# RUNS_DIR/STAGE/.../checkpoint/model.zip).
set -euo pipefail
TASK=${1:?TASK (lap-joint or peg-in-hole)}
RUNS=${2:?RUNS_DIR}
RESULTS=${3:?RESULTS_DIR}
shift 3
PYTHON=${PYTHON:-.venv/bin/python}
LEARNER=${LEARNER:-rd2}
SEEDS=${SEEDS:-3}
# the values every off-policy stage sets (RD2's recipe; the replay holds the whole chain); PPO keeps its entry's
BASE='"buffer_size": 1000000, "action_l2_weight": 0.1, "normalize": "dict(norm_obs=True, norm_reward=False)", '
starts() {  # $1: lateral range, $2: yaw range or empty
  echo "\"callback\": [{\"sb3_rd2.common.curriculum.StartRangeCallback\": {\"lateral_mm\": $1${2:+, \"yaw_deg\": $2}}}]"
}
case $TASK in
  lap-joint) ENV=LapJoint; ARM=lap-edge-ln-critic-state; CHAIN="L2 L4 L5" EXTRA="" ;;
  peg-in-hole) ENV=PegInHole; ARM=edge-ln-critic-state; CHAIN="L3 L5" EXTRA="L3wide L3more" ;;
  *) echo "TASK must be lap-joint or peg-in-hole, got '$TASK'" >&2; exit 2 ;;
esac
case $LEARNER in
  rd2) LABEL=rd2-$ARM ;;
  apex_ddpg) LABEL=apex_ddpg ;;
  ppo_lstm) LABEL=ppo_lstm; BASE='' ;;
  *) echo "LEARNER must be rd2, apex_ddpg or ppo_lstm, got '$LEARNER'" >&2; exit 2 ;;
esac
ACTORS=${ACTORS:-sync}
case $ACTORS:$LEARNER in
  sync:*) ;;
  async:rd2 | async:apex_ddpg)
    BASE+="\"actors\": \"async\", \"n_actors\": ${N_ACTORS:-2}, \"n_envs\": 1, \"replay_ratio_cap\": 0.25, \"replay_ratio_floor\": 0.25, " ;;
  *) echo "ACTORS must be sync or async (async with rd2 or apex_ddpg), got '$ACTORS' with $LEARNER" >&2; exit 2 ;;
esac
STAGES=${*:-$CHAIN}
mkdir -p "$RESULTS"

record_stage() {  # $1: stage name; what a commit keeps of the run folder (runs/ is not committed)
  mkdir -p "$RESULTS/$1"
  cp "$RUNS/$1"/curves.csv "$RUNS/$1"/curves.png "$RUNS/$1"/summary.md "$RESULTS/$1/" 2>/dev/null || true
  cp "$RUNS/$1/$LABEL/seed_0/hyperparams.yml" "$RESULTS/$1/${LEARNER}_hyperparams.yml" 2>/dev/null || true
  # an asynchronous run started before its learner wrote the actors' Monitor files has no episodes to count
  "$PYTHON" benchmarks/studies/training_successes.py --chunk 50000 "$RUNS/$1/$LABEL"/seed_* \
    > "$RESULTS/$1/training_successes.txt" || echo "no training episodes recorded" > "$RESULTS/$1/training_successes.txt"
}

figure() {  # the chain's learning curves, one panel per stage, with the baselines of each where the stage ran them
  local args=() stage c
  for stage in $CHAIN $EXTRA; do
    c="$RUNS/$stage/curves.csv"
    [[ -f $c ]] || continue
    args+=(--panel "$ENV-$stage" "$LEARNER=$LABEL@$c")
    grep -q '^scripted,' "$c" && args+=("scripted=scripted@$c" "open-loop=open-loop@$c")
  done
  [[ ${#args[@]} -gt 0 ]] && "$PYTHON" benchmarks/studies/learning_curves.py --out "$RESULTS/learning_curves.png" "${args[@]}"
}

evaluate_cell() {  # $1: stage, $2: level, $3: seed
  "$PYTHON" -m sb3_rd2.cli evaluate "$RUNS/$1/$LABEL/seed_$3/model.zip" --algo "$LEARNER" --task "$TASK" \
    --robots robotless --conditions nominal --episodes 100 --level "$2" --no-baselines --jobs 1 --out "$RESULTS/$1_seed_$3"
}
evaluate_stage() {  # $1: stage name; EVAL_JOBS cells at a time (default 2)
  export -f evaluate_cell
  export PYTHON RUNS RESULTS TASK LABEL LEARNER SEEDS
  for level in 2 3 4 5; do for seed in $(seq 0 $((SEEDS - 1))); do echo "$1 $level $seed"; done; done |
    xargs -P "${EVAL_JOBS:-2}" -n 3 bash -c 'evaluate_cell "$@"' _
}

for stage in $STAGES; do
  level=$stage parent=""  # the env's level, and the stage a stage outside the chain continues
  case $TASK:$stage in
    lap-joint:L2) steps=400000; set_json="{${BASE%, }}" ;;  # the arm's own starts: 1-4 mm
    lap-joint:L4) steps=200000; set_json="{$BASE$(starts '[1.0, 8.0]' '[0.0, 5.0]')}" ;;
    lap-joint:L5) steps=100000; set_json="{$BASE$(starts '[1.0, 12.0]' '[0.0, 8.0]')}" ;;
    peg-in-hole:L3) steps=800000; set_json="{$BASE$(starts '[3.0, 10.0]')}" ;;
    peg-in-hole:L5) steps=100000; set_json="{$BASE$(starts '[3.0, 14.0]')}" ;;
    # outside the chain, continuing the L3 stage: level 3's tilt and yaw with level 5's lateral reach, and (the
    # control) the L3 stage's own starts
    peg-in-hole:L3wide) level=L3 parent=L3 steps=200000; set_json="{$BASE$(starts '[3.0, 14.0]')}" ;;
    peg-in-hole:L3more) level=L3 parent=L3 steps=200000; set_json="{$BASE$(starts '[3.0, 10.0]')}" ;;
    *) echo "unknown stage $stage for $TASK (allowed: $CHAIN${EXTRA:+ $EXTRA})" >&2; exit 2 ;;
  esac
  steps=${STEPS:-$steps}
  # every stage after the first continues the one before it in the chain; a stage outside it, its parent
  from=""
  if [[ -n $parent ]]; then
    from="$RUNS/$parent/{label}/seed_{seed}/checkpoint/model.zip"
  else
    for s in $CHAIN; do
      [[ $s == "$stage" ]] && break
      from="$RUNS/$s/{label}/seed_{seed}/checkpoint/model.zip"
    done
  fi
  echo "== $(date -u +%FT%TZ) stage $stage: $ENV-$level-v0, $steps steps${from:+, from $from}"
  if [[ $LEARNER == rd2 ]]; then  # with the baselines' curves beside it
    "$PYTHON" benchmarks/studies/rd2_ablation.py --env "rd2_envs/$ENV-$level-v0" --seeds "$SEEDS" --jobs "$SEEDS" --timesteps "$steps" \
      --eval-freq 25000 --eval-episodes 20 --arms "$ARM" --set "$set_json" \
      ${from:+--trained-agent "$from"} --out "$RUNS/$stage"
  else  # the RD2 chain's stage has the baselines' curves (the same start distributions)
    "$PYTHON" -m sb3_rd2.cli compare --env "rd2_envs/$ENV-$level-v0" --config-dir zoo_configs/own_experience \
      --algos "$LEARNER" --seeds "$SEEDS" --jobs "$SEEDS" --timesteps "$steps" --eval-freq 25000 --eval-episodes 20 \
      --hyperparams "$set_json" ${from:+--trained-agent "$from"} --no-baselines --out "$RUNS/$stage"
  fi
  echo "== $(date -u +%FT%TZ) stage $stage trained; evaluating"
  record_stage "$stage"
  evaluate_stage "$stage"
done
figure
echo "== $(date -u +%FT%TZ) done"
