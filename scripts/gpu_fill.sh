#!/bin/bash
# One device-tool call (<= 10 min): the GPU rows earlier calls left out, in priority order under one deadline.
#   run: bash scripts/gpu_fill.sh   (carry .whl)   -> $OUT/bench/{results.json,results.md,log.txt}
# train/scaling at 1..256 learners (peak memory per row), the walker's env vs bare MJX, fixes at 1 learner, the
# train row at 1 learner under XLA command buffers for while loops and conditionals (a latency experiment), and
# the SAGG sampler's share at 512 learners.
source scripts/gpu_bench_lib.sh
step 200 --only train,scaling --learners ${FILL_LEARNERS:-1,8,64,256}
step 90 --only walker
step 100 --only fixes --learners 1
CB=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,CONDITIONAL,WHILE
XLA_FLAGS="--xla_gpu_enable_command_buffer=$CB" step 100 --only train --learners 1 --label "command buffers $CB"
step 110 --only goals --learners 512
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
