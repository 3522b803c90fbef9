# Sourced by gpu_bench.sh and gpu_fill.sh: the GPU environment, $OUT/bench, and `step CAP ARGS...`, which runs
# `python -m bench ARGS` with a timeout of min(CAP, what is left of BUDGET seconds since sourcing).
BUDGET=${BUDGET:-570}
T0=$(date +%s)
source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1
mkdir -p $OUT/bench
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/bench/gpu.txt 2>&1
left() { echo $((T0 + BUDGET - $(date +%s))); }
step() {
  local cap=$1; shift; local l=$(left); [ $l -lt 30 ] && { echo "skipped (no time): $*" | tee -a $OUT/bench/log.txt; return; }
  [ $cap -gt $l ] && cap=$l
  echo "== $(date +%T) bench $* (cap ${cap}s)${XLA_FLAGS:+ XLA_FLAGS=$XLA_FLAGS}" | tee -a $OUT/bench/log.txt
  timeout $cap python -m bench --out $OUT/bench "$@" 2>&1 | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee -a $OUT/bench/log.txt
}
