#!/bin/bash
# The 800-learner faithful sweep (`paper` preset: 4 onsets x beta {0, 5e-3} x 100 seeds) over every GPU of one
# multi-GPU machine, one process per GPU through sra.launch, then the same learners in one process on one GPU: the
# scaling row of BENCHMARKS.md. One device-tool call on an nvidia-h100-x2/x4/x8 kind (carry .whl):
#   bash scripts/gpu_multi.sh                 # 1.02M steps (50 updates) each way: s per update, N GPUs vs 1
#   FULL=1 bash scripts/gpu_multi.sh          # the whole 6M-step sweep on all GPUs (no one-GPU run)
#   -> $OUT/log.txt (wall-clock and decisions/s of each), $OUT/gpu.txt; FULL=1 also $OUT/run.tgz
set -o pipefail
[ -n "$NO_GPU_ENV" ] || source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
N=$(nvidia-smi -L | wc -l)
nvidia-smi --query-gpu=name,memory.total --format=csv > $OUT/gpu.txt 2>&1
ARGS="--sweep critical_period --env-preset paper --seeds ${SEEDS:-100} --no-progress --no-analysis"
if [ -n "$FULL" ]; then
  python -m sra.launch --processes $N --gpus-per-process 1 -- train.py $ARGS --out runs/multi_full 2>&1 \
    | grep -e "^sra:" -e "^done:" -e "^update [0-9]*0/" -e "rror" | tee -a $OUT/log.txt
  rm -rf runs/multi_full/checkpoints; tar czf $OUT/run.tgz -C runs multi_full
  exit
fi
for procs in $N 1; do
  rm -rf runs/multi_$procs
  echo "== $(date +%T) $procs process(es) x 1 GPU" | tee -a $OUT/log.txt
  timeout -s TERM 270 python -m sra.launch --processes $procs --gpus-per-process 1 -- train.py $ARGS \
    --steps ${STEPS:-1024000} --out runs/multi_$procs 2>&1 \
    | grep -e "^sra:" -e "^done:" -e "^update [0-9]*0/" -e "rror" | tee -a $OUT/log.txt
done
