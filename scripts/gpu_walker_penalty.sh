#!/bin/bash
# The locomotion critical period under a strong penalty: sweeps/walker_critical_period.py with the energy penalty at
# 0.1 per J (the study's default is 0.03, which cost a walking gait ~15 % of its reward and left no still learner),
# where standing still may become the better policy early in training. Onsets {0, 400K, 800K, 2M} x beta 5e-3 x 20
# seeds = 80 learners to 3.5M learner steps, in device-tool calls of <= 10 min resuming on one warm machine
# (scripts/gpu_sweep_stage.sh); each returns the run so far as $OUT/walker_penalty_0.1.tgz.
#   bash scripts/gpu_walker_penalty.sh      (carry .whl)   locally: tar xzf walker_penalty_0.1.tgz -C results
#   then: python -m sweeps.walker_critical_period results/walker_penalty_0.1   (REPORT.md, figures)
T0=$(date +%s)
DONE_FILE=walker_penalty.done
source scripts/gpu_sweep_stage.sh
RUN_NAME=walker_penalty_0.1 run_stage walker_critical_period --seeds ${SEEDS:-20} --grid penalty=0.1 \
  --entropy-coefs 5e-3 --steps ${STEPS:-3.5e6} --updates-per-chunk 5 ${STAGE_ARGS}
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
