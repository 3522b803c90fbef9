#!/bin/bash
# One device-tool call (<= 10 min): studies, each under the call's deadline, results tarred into $OUT.
#   STUDIES="cp sagg walker parity" SEEDS_CP=20 SEEDS_SAGG=10 bash scripts/gpu_studies.sh      (carry .whl)
#   -> $OUT/cp.tgz (config.json, metrics.npz, progress.csv, log), $OUT/sagg.tgz and $OUT/walker.tgz (the run
#   dirs, no checkpoints)
# The analysis (figures, REPORT.md) runs afterwards on any machine: python -m sra.analysis DIR,
# python -m sweeps.sagg_reacher DIR.
BUDGET=${BUDGET:-575}
T0=$(date +%s)
source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
left() { echo $((T0 + BUDGET - $(date +%s))); }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt 2>&1
for study in ${STUDIES:-cp sagg}; do
  l=$(left); [ $l -lt 60 ] && { echo "skipped $study: ${l}s left" | tee -a $OUT/log.txt; continue; }
  case $study in
    cp)   dir=/tmp/cp; args="--sweep critical_period --seeds ${SEEDS_CP:-20} ${CP_ARGS}";;
    sagg) dir=/tmp/sagg; args="--sweep sagg_reacher --seeds ${SEEDS_SAGG:-10} ${SAGG_ARGS}";;
    walker) dir=/tmp/walker; args="--sweep sagg_walker --seeds ${SEEDS_WALKER:-10} --updates-per-chunk 5 ${WALKER_ARGS}";;
    parity) echo "== $(date +%T) parity (timeout ${l}s)" | tee -a $OUT/log.txt
          mkdir -p $OUT/bench; timeout $l python -m bench --only parity --out $OUT/bench 2>&1 | tail -n 50 >> $OUT/log.txt
          continue;;
    *)    echo "unknown study $study"; continue;;
  esac
  echo "== $(date +%T) $study: python train.py $args (timeout ${l}s)" | tee -a $OUT/log.txt
  timeout $l python train.py $args --out $dir --no-progress --no-analysis 2>&1 \
    | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee $dir.log | tail -n 400 >> $OUT/log.txt
  nvidia-smi --query-gpu=memory.used --format=csv >> $OUT/log.txt 2>&1
  cp $dir.log $dir/train.log 2>/dev/null
  (cd $dir && tar czf $OUT/$study.tgz --exclude=checkpoints .) 2>&1 | tail -2
done
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/log.txt
