# Sourced by the issue scripts (set DONE_FILE first): run_stage NAME ARGS... runs `python train.py --sweep NAME ARGS` as one resumable
# stage of a device-tool call; `RUN_NAME=other run_stage NAME ARGS...` names the stage (run directory, log, tarball)
# `other` instead, for a second run of one study. Needs T0, BUDGET, OUT and runs/ (the caller's). A stage already named in
# runs/$DONE_FILE is skipped; one that finds its checkpoints under runs/NAME resumes (a warm machine keeps runs/);
# a stage that runs out of time gets SIGTERM (train.py checkpoints) and is resumed by the next call on the same
# machine. Its run directory, without checkpoints, is tarred into $OUT/NAME.tgz after every call, finished or not,
# with train.log the log of every call of the stage (runs/NAME.log, started afresh with the stage).
# Returns 1 when the stage did not finish (the caller stops there).
# Sourcing it also starts the call: its clock (T0, BUDGET: default 570 s), the GPU packages (NO_GPU_ENV=1: a CPU dry
# run with tiny SEEDS / STAGE_ARGS), runs/ and the record of finished stages runs/$DONE_FILE, the card in gpu.txt.
set -o pipefail
T0=${T0:-$(date +%s)}
BUDGET=${BUDGET:-570}
[ -n "$NO_GPU_ENV" ] || source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$PWD/runs/jax-cache
mkdir -p runs
touch runs/$DONE_FILE
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt 2>&1
left() { echo $((T0 + BUDGET - $(date +%s) - 45)); }
run_stage() {
  local sweep=$1; shift
  local stage=${RUN_NAME:-$sweep}
  grep -q "^$stage\$" runs/$DONE_FILE 2>/dev/null && return 0
  [ $(left) -lt 120 ] && return 1
  local dir=runs/$stage args
  if ls $dir/checkpoints 2>/dev/null | grep -q '^[0-9]'; then args="--resume $dir"
  else rm -rf $dir runs/$stage.log; args="--sweep $sweep --out $dir $*"; fi
  echo "== $(date +%T) $stage: python train.py $args (SIGTERM in $(left)s)" | tee -a $OUT/log.txt
  # The stage's log gathers every call's (a resumed stage's train.log then holds the whole run, not its last call).
  echo "== $(date +%T) python train.py $args" >> runs/$stage.log
  timeout -s TERM -k 40 $(left) python train.py $args --no-progress --checkpoint-every 1024000 2>&1 \
    | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" >> runs/$stage.log
  tail -n 40 runs/$stage.log >> $OUT/log.txt
  grep -q "^done:" runs/$stage.log && [ -f $dir/REPORT.md ] && echo $stage >> runs/$DONE_FILE
  cp runs/$stage.log $dir/train.log 2>/dev/null
  [ -f $dir/metrics.npz ] && tar czf $OUT/$stage.tgz --exclude checkpoints -C runs $stage
  grep -q "^$stage\$" runs/$DONE_FILE
}
