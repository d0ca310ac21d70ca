#!/usr/bin/env bash
# The navigation comparison tables (algorithms, reward presets, ablations, precision; issue
# 18): every group is experiments/nav/cluttered.toml (PPO: its recipe-search configuration)
# with one thing changed, 5 seeds trained together in one batched learner (`--seeds 5
# --batched`), two groups at a time on the 2 cores (the two precision groups alone, at 2
# threads); then each seed's best.pt on the same 200 held-out episodes and the report
# (experiments/README.md, "Algorithms, reward presets and ablations at equal budget").
#   bash experiments/nav/compare.sh            # train, evaluate, report
set -euo pipefail
cd "$(dirname "$0")/../.."
LAB=.venv/bin/lab
SEEDS=5
train() {  # group, extra args...
  local group=$1; shift
  nice -n 5 "$LAB" train "$@" --name "$group" --seeds $SEEDS --batched
}
stream_a() {
  train cmp_sac experiments/nav/cluttered.toml
  train cmp_td3 experiments/nav/cluttered.toml --set algo.name=td3
  train cmp_ddpg experiments/nav/cluttered.toml --set algo.name=ddpg
  train cmp_ppo experiments/nav/exploration/ppo_cluttered.toml --set train.total_steps=120000
  train cmp_reward_sparse experiments/nav/cluttered.toml --set reward.preset=sparse
  train cmp_reward_thesis experiments/nav/cluttered.toml --set reward.preset=thesis
}
stream_b() {
  for p in cimurs progress_time geodesic; do
    train cmp_reward_$p experiments/nav/cluttered.toml --set reward.preset=$p
  done
  train cmp_no_angular experiments/nav/cluttered.toml --set reward.weights.angular=0
  train cmp_no_time experiments/nav/cluttered.toml --set reward.weights.time=0
  train cmp_no_prev_action experiments/nav/cluttered.toml --set env.previous_action=false
}
stream_a > runs/compare_a.log 2>&1 &
stream_b > runs/compare_b.log 2>&1
wait
# Precision: float32 against bfloat16 updates, each group alone on the machine at 2 threads.
train cmp_sac_t2 experiments/nav/cluttered.toml --set train.threads=2
train cmp_sac_bf16 experiments/nav/cluttered.toml --set train.threads=2 --set algo.bf16=true
groups=(cmp_sac cmp_td3 cmp_ddpg cmp_ppo cmp_reward_sparse cmp_reward_thesis cmp_sac_t2
        cmp_reward_cimurs cmp_reward_progress_time cmp_reward_geodesic cmp_no_angular cmp_no_time
        cmp_no_prev_action cmp_sac_bf16)
for g in "${groups[@]::7}"; do nice -n 5 .venv/bin/python -m experiments.nav.table --group "$g" --row cluttered; done &
for g in "${groups[@]:7}"; do nice -n 5 .venv/bin/python -m experiments.nav.table --group "$g" --row cluttered; done
wait
"$LAB" plot cmp_sac cmp_td3 cmp_ddpg cmp_ppo -o experiments/nav/results/compare_algos_curves.png
"$LAB" plot cmp_sac cmp_reward_geodesic cmp_reward_progress_time cmp_reward_thesis cmp_reward_cimurs \
  cmp_reward_sparse -o experiments/nav/results/compare_rewards_curves.png
.venv/bin/python -m experiments.nav.report
