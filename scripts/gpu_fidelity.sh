#!/bin/bash
# The fidelity study (sweeps/fidelity.py) on one GPU, in device-tool calls of <= 10 min: the first call starts it,
# each later call (on the same warm machine, which keeps runs/) resumes from the newest checkpoint; SIGTERM before
# the call's deadline makes the run finish its chunk and checkpoint. When the run is complete the call splits it
# into one run directory per group and returns them (no checkpoints) as tarballs.
#   SEEDS=20 bash scripts/gpu_fidelity.sh        (carry .whl; EXTRA="--option groups=paper,unity" for a subset)
#   -> $OUT/log.txt, $OUT/gpu.txt, $OUT/mem.txt; once done $OUT/fidelity_map.tgz and $OUT/fidelity_rest.tgz
#   locally: tar xzf ... -C results && python -m sra.analysis results/fidelity_<group> (or python -m sweeps.fidelity)
set -o pipefail
T0=$(date +%s)
BUDGET=${BUDGET:-570}
[ -n "$NO_GPU_ENV" ] || source scripts/gpu_env.sh  # NO_GPU_ENV=1: a CPU dry run of this script
export PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$PWD/runs/jax-cache
DIR=${DIR:-runs/fidelity}
mkdir -p runs
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt 2>&1
(while true; do nvidia-smi --query-gpu=memory.used --format=csv,noheader >> $OUT/mem.txt 2>/dev/null; sleep 20; done) &
MON=$!
if ls $DIR/checkpoints 2>/dev/null | grep -q '^[0-9]'; then
  ARGS="--resume $DIR"
else
  rm -rf $DIR
  ARGS="--sweep fidelity --seeds ${SEEDS:-20} --out $DIR ${EXTRA}"
fi
left=$((T0 + BUDGET - $(date +%s) - 50))
echo "== $(date +%T) python train.py $ARGS (SIGTERM in ${left}s)" | tee -a $DIR.log > $OUT/log.txt
timeout -s TERM -k 45 $left python train.py $ARGS --no-progress --no-analysis --checkpoint-every 409600 2>&1 \
  | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee -a $DIR.log | tail -n 200 >> $OUT/log.txt
kill $MON 2>/dev/null
if grep -q "^done:" $DIR.log && [ ! -f $DIR.split ]; then
  cp $DIR.log $DIR/train.log
  rm -rf runs/split
  python -m sweeps.fidelity $DIR --out runs/split --no-analysis >> $OUT/log.txt 2>&1 && touch $DIR.split
fi
if [ -f $DIR.split ]; then
  (cd runs/split; [ -d fidelity_map ] && tar czf $OUT/fidelity_map.tgz fidelity_map
   tar czf $OUT/fidelity_rest.tgz --exclude fidelity_map fidelity_*)
  ls -la $OUT >> $OUT/log.txt
fi
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/log.txt
