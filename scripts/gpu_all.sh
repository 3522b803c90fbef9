#!/bin/bash
# One device-tool call (<= 10 min) when device time is scarce: the benchmark rows and the SAGG study, in
# priority order under one deadline.  -> $OUT/bench/*, $OUT/sagg.tgz, $OUT/log.txt
BUDGET=${BUDGET:-565}
T0=$(date +%s)
BUDGET=${CAP_TRAIN:-210} ONLY_A=train ONLY_B= CAP_A=${CAP_TRAIN:-210} bash scripts/gpu_bench.sh
BUDGET=${CAP_SAGG:-230} STUDIES=sagg SEEDS_SAGG=${SEEDS_SAGG:-10} SAGG_ARGS="--steps ${SAGG_STEPS:-2000000}" \
  bash scripts/gpu_studies.sh
l=$((T0 + ${TOTAL:-565} - $(date +%s)))
[ $l -gt 40 ] && BUDGET=$l ONLY_A="fixes,goals --learners 512" CAP_A=$l ONLY_B=scaling,brax,env bash scripts/gpu_bench.sh
echo "== all done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/log.txt
