#!/bin/bash
# Issue 12's timing targets on one GPU: the paper-size grid (8 conditions x 5 seeds = 40 learners; target <= 5 min
# for 6M steps) and 20 seeds x 8 conditions (160 learners; target <= 8 min), `paper` preset, ML-Agents' learner.
# Each runs 50 of the 300 updates (1.02M steps); the 6M-step wall-clock is compile + 300 x (s per update).
# One device-tool call (carry .whl): bash scripts/gpu_paper_size.sh  -> $OUT/log.txt
set -o pipefail
[ -n "$NO_GPU_ENV" ] || source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv > $OUT/gpu.txt 2>&1
for seeds in ${SIZES:-5 20}; do
  echo "== $(date +%T) seeds $seeds" | tee -a $OUT/log.txt
  timeout -s TERM ${LIMIT:-150} python train.py --sweep critical_period --env-preset paper --seeds $seeds \
    --steps ${STEPS:-1024000} --updates-per-chunk 10 --out runs/paper_size_$seeds --no-progress --no-analysis 2>&1 \
    | grep -e "^sra:" -e "^done:" -e "^update" -e "rror" | tee -a $OUT/log.txt
done
