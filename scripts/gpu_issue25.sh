#!/bin/bash
# Issue 25's GPU half in one device-tool call (<= 10 min), the most valuable part first; each part writes its rows
# as it finishes, so a timeout keeps what was done. PARTS picks and orders them (default: all, in this order):
#   analytic  the arm's hand-derived dynamics (env dynamics='analytic', sra/envs/hinge_chain.py) against MJX's
#             step and the sparse mass matrix, at LEARNERS (bench switches)      -> $OUT/bench/{results.json,md}
#   sweep_analytic  the paper-size sweep (`train.py --sweep critical_period`: 40 learners x 6M steps) with the
#             analytic dynamics, its wall-clock incl. compile (target <= 3 min)   -> $OUT/bench/sweep_analytic/
#   profile_analytic  a jax.profiler trace of one analytic update (kernels per decision) -> $OUT/profile/
#   profile_analytic_1024  the same at 1024 learners (the stage table's 347-ms "rest": unpinned stages; done 2026-12-24)
#   tf32      1 and 1024 learners of the analytic arm, float32 matmuls pinned against TF32 (what the pin costs where
#             the SGD's arithmetic is the floor; done 2026-12-24)                -> $OUT/bench/{results.json,md}
#   profile   a trace of one default update and of bare mjx.step at the same envs (2026-12-21: done at 1, 400)
#   switches  Config.critic_one_pass / rollout_unroll / sgd_unroll against the default (done at 1 learner)
#   stages    where an update's time goes: env, policy passes, GAE, SGD (done at 1 learner)
#   cmdbuf    the train bench with XLA command buffers over while loops and conditionals (a labelled row)
#   scale     1 and 1024 learners, default and analytic dynamics (target: 1024 learners <= 1.3 x one learner's
#             seconds per update)                                                  -> $OUT/bench/{results.json,md}
#   cmdbuf_analytic  the switches default / analytic at LEARNERS under those command buffers (a labelled row)
#   stages_analytic  where an update's time goes with the analytic arm at 1 and 1024 learners (why 1024 misses
#             its 1.3x target)                                                   -> $OUT/bench/{results.json,md}
#   env       the env stack against bare mjx.step at 1K-64K envs (target >= 0.9)  -> $OUT/bench/{results.json,md}
#   bash scripts/gpu_issue25.sh   (carry .whl)        then: BENCHMARKS.md, "Issue 25"
source scripts/gpu_bench_lib.sh
L=${LEARNERS:-1,400}
PARTS=${PARTS:-analytic sweep_analytic profile_analytic stages profile switches cmdbuf}
profile() {  # profile LABEL [ARGS for scripts/profile_update.py]: summaries -> $OUT/profile/LABEL.{md,json}
  local label=$1; shift; local cap=$(( $(left) < 200 ? $(left) : 200 )); [ $cap -lt 60 ] && return
  echo "== $(date +%T) profile $* (cap ${cap}s)" | tee -a $OUT/bench/log.txt
  # The traces stay on the machine (their many files crowd out what comes back); only the summaries return.
  timeout $cap python scripts/profile_update.py --out runs/profile "$@" 2>&1 \
    | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tail -n 20 | tee -a $OUT/bench/log.txt
  mkdir -p $OUT/profile; cp runs/profile/summary.md $OUT/profile/$label.md 2>/dev/null
  cp runs/profile/summary.json $OUT/profile/$label.json 2>/dev/null
}
sweep() {  # sweep LABEL [ARGS for train.py]: the paper-size critical-period sweep, timed from the process start
  local label=$1; shift; local cap=$(( $(left) < 300 ? $(left) : 300 )); [ $cap -lt 60 ] && return
  local dir=runs/$label t=$(date +%s); rm -rf $dir; mkdir -p $OUT/bench/$label
  echo "== $(date +%T) $label: python train.py --sweep critical_period $* (cap ${cap}s)" | tee -a $OUT/bench/log.txt
  timeout -s TERM -k 30 $cap python train.py --sweep critical_period --out $dir --no-progress "$@" 2>&1 \
    | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" > $OUT/bench/$label/train.log
  echo "== $label: $(( $(date +%s) - t )) s wall-clock incl. start-up and compile (rc ${PIPESTATUS[0]})" \
    | tee -a $OUT/bench/log.txt $OUT/bench/$label/train.log
  tail -n 8 $OUT/bench/$label/train.log | tee -a $OUT/bench/log.txt
  cp $dir/REPORT.md $dir/config.json $dir/progress.csv $OUT/bench/$label/ 2>/dev/null
}
for part in $PARTS; do
  case $part in
    analytic) step 240 --only switches --learners $L --switches "default,analytic dynamics,sparse mass matrix" ;;
    sweep_analytic) sweep sweep_analytic --env-set dynamics=analytic ;;
    profile_analytic) profile profile_analytic --learners 1 --bare 0 --env-set dynamics=analytic ;;
    profile_analytic_1024) profile profile_analytic_1024 --learners 1024 --bare 0 --env-set dynamics=analytic ;;
    profile) profile profile --learners $L ;;
    switches) step 170 --only switches --learners $L ;;
    stages) step 120 --only stages --learners $L ;;
    tf32) step 400 --only switches --learners 1,1024 --switches "analytic dynamics,analytic dynamics + tf32 matmuls" ;;
    scale) step 300 --only switches --learners 1,1024 --switches "default,analytic dynamics" ;;
    stages_analytic) step 300 --only stages --learners 1,1024 --switches "analytic dynamics" ;;
    env) step 200 --only env ;;
    cmdbuf_analytic) XLA_FLAGS="--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,WHILE,CONDITIONAL" \
              step 240 --only switches --learners $L --switches "default,analytic dynamics" \
              --label "command buffers incl. while, conditional" ;;
    cmdbuf) XLA_FLAGS="--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,WHILE,CONDITIONAL" \
              step 120 --only train --learners $L --label "command buffers incl. while, conditional" ;;
    *) echo "unknown part $part" | tee -a $OUT/bench/log.txt ;;
  esac
done
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
