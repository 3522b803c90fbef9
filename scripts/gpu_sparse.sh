#!/bin/bash
# Issue 25: MJX's sparse mass-matrix path (env field jacobian='sparse') against the default on a GPU, one call
# (< 6 min): the training bench's 'switches' rows for both, at 1 and 400 learners (ML-Agents' config).
#   bash scripts/gpu_sparse.sh   (carry .whl)        then: BENCHMARKS.md, "Issue 25"
BUDGET=${BUDGET:-330}
source scripts/gpu_bench_lib.sh
step $(( BUDGET - 20 )) --only switches --learners ${LEARNERS:-1,400} --switches "default,sparse mass matrix"
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
