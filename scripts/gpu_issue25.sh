#!/bin/bash
# Issue 25's GPU half in one device-tool call (<= 10 min), the most valuable part first; each part writes its rows
# as it finishes, so a timeout keeps what was done.
#   1 profile   a jax.profiler trace of one update at 1 and 400 learners, and of bare mjx.step at the same envs
#               (scripts/profile_update.py)                                   -> $OUT/profile/{summary.md,json,trace_*}
#   2 switches  Config.critic_one_pass / rollout_unroll / sgd_unroll against the default (bench switches)
#   3 stages    where an update's time goes: env, policy passes, GAE, SGD (bench stages)
#   4 cmdbuf    the train bench with XLA command buffers over while loops and conditionals (a labelled row)
#                                                                             -> $OUT/bench/{results.json,results.md}
#   bash scripts/gpu_issue25.sh   (carry .whl)        then: BENCHMARKS.md, "Issue 25"
source scripts/gpu_bench_lib.sh
L=${LEARNERS:-1,400}
echo "== $(date +%T) profile (cap 200s)" | tee -a $OUT/bench/log.txt
timeout $(( $(left) < 200 ? $(left) : 200 )) python scripts/profile_update.py --out $OUT/profile --learners $L 2>&1 \
  | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tail -n 20 | tee -a $OUT/bench/log.txt
rm -rf $OUT/profile/trace_*/plugins/profile/*/*.xplane.pb 2>/dev/null  # the Perfetto json stays; xplane is large
step 170 --only switches --learners $L
step 120 --only stages --learners $L
XLA_FLAGS="--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,WHILE,CONDITIONAL" \
  step 120 --only train --learners $L --label "command buffers incl. while, conditional"
echo "== done at +$(( $(date +%s) - T0 ))s" | tee -a $OUT/bench/log.txt
