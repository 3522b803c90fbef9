#!/bin/bash
# One device-tool call (<= 10 min): the GPU rows earlier calls left out, in priority order under one deadline.
#   run: bash scripts/gpu_fill.sh   (carry .whl)   -> $OUT/bench/{results.json,results.md,log.txt}
# train/scaling at 1..256 learners (peak memory per row), the walker's env vs bare MJX, fixes at 1 learner, the
# train row at 1 learner under XLA command buffers for while loops and conditionals (a latency experiment), and
# the SAGG sampler's share at 512 learners.
BUDGET=${BUDGET:-570}
T0=$(date +%s)
source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
mkdir -p $OUT/bench
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/bench/gpu.txt 2>&1
left() { echo $((T0 + BUDGET - $(date +%s))); }
step() {  # step CAP ARGS...: python -m bench ARGS with timeout min(CAP, time left)
  local cap=$1; shift; local l=$(left); [ $l -lt 30 ] && { echo "skipped (no time): $*" | tee -a $OUT/bench/log.txt; return; }
  [ $cap -gt $l ] && cap=$l
  echo "== $(date +%T) bench $* (cap ${cap}s) XLA_FLAGS=${XLA_FLAGS}" | tee -a $OUT/bench/log.txt
  timeout $cap python -m bench --out $OUT/bench "$@" 2>&1 | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee -a $OUT/bench/log.txt
}
step 200 --only train,scaling --learners ${FILL_LEARNERS:-1,8,64,256}
step 90 --only walker
step 100 --only fixes --learners 1
CB=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,CONDITIONAL,WHILE
XLA_FLAGS="--xla_gpu_enable_command_buffer=$CB" step 100 --only train --learners 1 --label "command buffers $CB"
step 110 --only goals --learners 512
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
