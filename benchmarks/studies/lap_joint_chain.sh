#!/usr/bin/env bash
# The lap joint's own-experience chain, 3 seeds: 400 000 steps at level 2, continued with its replay 200 000 steps
# at level 4, then 100 000 at level 5 (the LapJoint-L2/L4/L5 entries of zoo_configs/own_experience/rd2.yml, through
# rd2_ablation.py's lap-edge-ln-critic-state arm). After each stage every seed's final model is evaluated over the
# same 100 fresh robotless episodes (seeds 0-99) of levels 2-5; the scripted and open-loop figures on those episodes
# are in benchmarks/results/levels_contact_breaking_1mm/.
#
# Every step resumes: rd2_ablation.py skips finished runs and continues from a run's checkpoint, rd2 evaluate reuses
# its stored cells. So the same command picks the chain up where it stopped.
#
#   OMP_NUM_THREADS=1 bash benchmarks/studies/lap_joint_chain.sh RUNS_DIR RESULTS_DIR [STAGES...]
#
# STAGES default to "L2 L4 L5"; PYTHON defaults to .venv/bin/python.
set -euo pipefail
RUNS=${1:?RUNS_DIR}
RESULTS=${2:?RESULTS_DIR}
shift 2
STAGES=${*:-L2 L4 L5}
PYTHON=${PYTHON:-.venv/bin/python}
ARM=lap-edge-ln-critic-state
BASE='"buffer_size": 1000000, "action_l2_weight": 0.1, "normalize": "dict(norm_obs=True, norm_reward=False)"'
mkdir -p "$RESULTS"

evaluate_stage() {  # $1: stage name
  for level in 2 3 4 5; do
    for seed in 0 1 2; do
      "$PYTHON" -m sb3_rd2.cli evaluate "$RUNS/$1/rd2-$ARM/seed_$seed/model.zip" --task lap-joint --robots robotless \
        --conditions nominal --episodes 100 --level "$level" --no-baselines --jobs 1 \
        --out "$RESULTS/$1_seed_$seed"
    done
  done
}

for stage in $STAGES; do
  case $stage in
    L2) env=LapJoint-L2-v0; steps=400000; from=""
        set_json="{$BASE}" ;;
    L4) env=LapJoint-L4-v0; steps=200000; from="$RUNS/L2/{label}/seed_{seed}/checkpoint/model.zip"
        set_json="{$BASE, \"callback\": [{\"sb3_rd2.common.curriculum.StartRangeCallback\": {\"lateral_mm\": [1.0, 8.0], \"yaw_deg\": [0.0, 5.0]}}]}" ;;
    L5) env=LapJoint-L5-v0; steps=100000; from="$RUNS/L4/{label}/seed_{seed}/checkpoint/model.zip"
        set_json="{$BASE, \"callback\": [{\"sb3_rd2.common.curriculum.StartRangeCallback\": {\"lateral_mm\": [1.0, 12.0], \"yaw_deg\": [0.0, 8.0]}}]}" ;;
    *) echo "unknown stage $stage (allowed: L2 L4 L5)" >&2; exit 2 ;;
  esac
  echo "== $(date -u +%FT%TZ) stage $stage: $env, $steps steps"
  "$PYTHON" benchmarks/studies/rd2_ablation.py --env "rd2_envs/$env" --seeds 3 --jobs 3 --timesteps "$steps" \
    --eval-freq 25000 --eval-episodes 20 --arms "$ARM" --set "$set_json" \
    ${from:+--trained-agent "$from"} --out "$RUNS/$stage"
  echo "== $(date -u +%FT%TZ) stage $stage trained; evaluating"
  evaluate_stage "$stage"
done
echo "== $(date -u +%FT%TZ) done"
