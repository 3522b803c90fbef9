#!/bin/bash
# Issue 22's GPU work, in device-tool calls of <= 10 min, the most valuable stage first. Each call runs the next
# stage not yet marked done in runs/issue22.done (a warm machine keeps runs/; a fresh one starts again at stage 1,
# so bring back what came back before: its tarballs are complete results on their own; scripts/gpu_sweep_stage.sh).
#   1 target   (only with TARGET=1: it holds on the CPU already, results/goal_reacher_diagnosis) the goal-conditioned arm, oracle goals (uniform within reach), brax learner (tanh actions,
#              20 envs x 256-decision rollouts), 10 seeds x 6.1M steps, held-out success on 64 goals every 256K
#              steps (scripts/goal_diagnosis.py)                                  -> $OUT/target.tgz
#   2 sagg     sweeps/sagg_reacher: 7 conditions x 10 seeds x 5M steps, one program  -> $OUT/sagg_reacher.tgz
#   3 walker   sweeps/sagg_walker: 4 conditions x 10 seeds x 2M attempts             -> $OUT/sagg_walker.tgz
#   4 goals    python -m bench --only goals --learners 512 (the sampler's share)       -> $OUT/bench/results.{json,md}
# A stage that runs out of time is stopped by SIGTERM (train.py checkpoints; the next call on the same warm machine
# resumes it with --resume); the diagnosis run of stage 1 has no resume and is sized to fit one call.
#   bash scripts/gpu_issue22.sh          (carry .whl without mujoco-studio: README Notes; stage 2 is in results/sagg_reacher_gpu5m)   locally: tar xzf <stage>.tgz -C results
#   then: python scripts/goal_diagnosis.py --out results/goal_reacher_diagnosis --table   (stage 1)
#         python -m sweeps.sagg_reacher results/sagg_reacher_gpu                            (stage 2)
T0=$(date +%s)
DONE_FILE=issue22.done
source scripts/gpu_sweep_stage.sh
# Stages already in results/ (committed), skipped on any machine: SKIP="" reruns them.
for stage in ${SKIP-sagg_reacher}; do grep -q "^$stage\$" runs/issue22.done || echo $stage >> runs/issue22.done; done
(while true; do nvidia-smi --query-gpu=memory.used --format=csv,noheader >> $OUT/mem.txt 2>/dev/null; sleep 20; done) &
MON=$!
SEEDS=${SEEDS:-10}

# The target holds on the CPU already (results/goal_reacher_diagnosis, target_cpu10): its GPU repeat only with TARGET=1.
if [ -n "$TARGET" ] && ! grep -q target runs/issue22.done; then
  echo "== $(date +%T) stage 1: target" | tee -a $OUT/log.txt
  rm -rf runs/diag
  timeout -s TERM $(left) python scripts/goal_diagnosis.py --out runs/diag --row target_gpu --env goal_reacher \
    --note "the target: brax learner, oracle goals, $SEEDS seeds (GPU)" --preset brax --cfg rollout_length=256 \
    --seeds $SEEDS --steps ${TARGET_STEPS:-6.1e6} --eval-every 2.56e5 2>&1 | tail -n 5 | tee -a $OUT/log.txt \
    && echo target >> runs/issue22.done
  [ -f runs/diag/rows.jsonl ] && tar czf $OUT/target.tgz -C runs diag
fi
# Stage 4: the goal sampler's share of an update at 512 learners (BENCHMARKS' goals row; its CPU run hangs there).
goals_row() {
  grep -q "^goals512$" runs/issue22.done && return 0
  [ $(left) -lt 150 ] && return 1
  echo "== $(date +%T) stage 4: python -m bench --only goals --learners 512 (cap $(left)s)" | tee -a $OUT/log.txt
  mkdir -p $OUT/bench
  timeout $(left) python -m bench --only goals --learners 512 --out $OUT/bench 2>&1 \
    | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tail -n 10 | tee -a $OUT/log.txt
  [ -f $OUT/bench/results.json ] && echo goals512 >> runs/issue22.done
}
run_stage sagg_reacher --seeds $SEEDS ${STAGE_ARGS} && run_stage sagg_walker --seeds $SEEDS --updates-per-chunk 5 ${STAGE_ARGS} \
  && goals_row
kill $MON 2>/dev/null
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/issue22.done)" | tee -a $OUT/log.txt
