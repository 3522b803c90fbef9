#!/bin/bash
# One device-tool call (<= 10 min): the GPU benchmark rows, in priority order, under one deadline.
#   run: bash scripts/gpu_bench.sh   (carry .whl)   -> $OUT/bench/{results.json,results.md,scaling.png,log.txt}
# Two processes so that a crash in one (e.g. out of memory at 1024 learners) keeps the other's rows; the
# second reuses nothing of the first (each compiles its own programs).
BUDGET=${BUDGET:-570}
T0=$(date +%s)
source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
mkdir -p $OUT/bench
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/bench/gpu.txt 2>&1
left() { echo $((T0 + BUDGET - $(date +%s))); }
step() {  # step CAP ARGS...: run python -m bench ARGS with timeout min(CAP, time left)
  local cap=$1; shift; local l=$(left); [ $l -lt 30 ] && { echo "skipped (no time): $*" | tee -a $OUT/bench/log.txt; return; }
  [ $cap -gt $l ] && cap=$l
  echo "== $(date +%T) bench $* (cap ${cap}s)" | tee -a $OUT/bench/log.txt
  timeout $cap python -m bench --out $OUT/bench "$@" 2>&1 | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee -a $OUT/bench/log.txt
}
step ${CAP_A:-330} --only ${ONLY_A:-train,fixes,scaling}
[ -n "${ONLY_B-goals,brax,env}" ] && step ${CAP_B:-600} --only ${ONLY_B-goals,brax,env}
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
