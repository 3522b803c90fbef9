#!/bin/bash
# One device-tool call (<= 10 min): the GPU benchmark rows, in priority order, under one deadline.
#   run: bash scripts/gpu_bench.sh   (carry .whl)   -> $OUT/bench/{results.json,results.md,scaling.png,log.txt}
# Two processes so that a crash in one (e.g. out of memory at 1024 learners) keeps the other's rows; the
# second reuses nothing of the first (each compiles its own programs).
source scripts/gpu_bench_lib.sh
step ${CAP_A:-330} --only ${ONLY_A:-train,fixes,scaling}
[ -n "${ONLY_B-goals,brax,env}" ] && step ${CAP_B:-600} --only ${ONLY_B-goals,brax,env}
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
