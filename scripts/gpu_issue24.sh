#!/bin/bash
# Issue 24's GPU work: the locomotion critical period (sweeps/walker_critical_period.py: the walker with an energy
# penalty whose onset is the PenaltyOnset curriculum; 4 onsets x 2 entropy coefficients x 20 seeds), in device-tool
# calls of <= 10 min. Each call resumes the stage from its checkpoints on a warm machine (scripts/gpu_sweep_stage.sh)
# and returns the run directory so far as $OUT/walker_critical_period.tgz.
#   bash scripts/gpu_issue24.sh          (carry .whl)   locally: tar xzf walker_critical_period.tgz -C results
#   then: python -m sweeps.walker_critical_period results/walker_critical_period   (REPORT.md, figures)
set -o pipefail
T0=$(date +%s)
BUDGET=${BUDGET:-570}
[ -n "$NO_GPU_ENV" ] || source scripts/gpu_env.sh  # NO_GPU_ENV=1: a CPU dry run (with tiny SEEDS / STAGE_ARGS)
export PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$PWD/runs/jax-cache
mkdir -p runs
DONE_FILE=issue24.done
touch runs/$DONE_FILE
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt 2>&1
source scripts/gpu_sweep_stage.sh
run_stage walker_critical_period --seeds ${SEEDS:-20} --updates-per-chunk 5 ${STAGE_ARGS}
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
