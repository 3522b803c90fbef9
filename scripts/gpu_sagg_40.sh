#!/bin/bash
# The SAGG study (sweeps/sagg_reacher: SAGG-RIAC, R-IAC, McSAGG, uniform, oracle, fixed targets, ALP-GMM) at 40
# seeds a condition (280 learners x 5M learner steps, the brax learner, one program) on the arm's hand-derived
# dynamics (`--env-set dynamics=analytic`), in one device call of <= 10 min; the 10-seed run (results/
# sagg_reacher_gpu5m) detects only differences >= 0.35 in held-out success. Resumable like the other stages
# (scripts/gpu_sweep_stage.sh: a second call on the same warm machine resumes from the checkpoint); returns
# $OUT/sagg_reacher.tgz after every call, finished or not (slimmed to fit what a call returns).
#   bash scripts/gpu_sagg_40.sh     (carry .whl)   locally: tar xzf sagg_reacher.tgz -C results
#   STEPS=10035200 RUN_NAME=sagg_reacher_10m bash scripts/gpu_sagg_40.sh   the same learners on to 10M steps (the
#       schedules run to Config.schedule_steps whatever the budget; about two calls on one warm machine)
#   NO_GPU_ENV=1 SEEDS=1 STAGE_ARGS="--preset tiny --steps 512" OUT=/tmp/o bash scripts/gpu_sagg_40.sh   (CPU dry run)
T0=$(date +%s)
DONE_FILE=sagg40.done
source scripts/gpu_sweep_stage.sh
run_stage sagg_reacher --seeds ${SEEDS:-40} --env-set dynamics=analytic ${STEPS:+--steps $STEPS} ${STAGE_ARGS}
# The stage's tarball (22 MB at 40 seeds x 5M) is over what comes back from $OUT (16 MiB a file): tar a copy slimmed
# to what the analysis reads (sweeps.sagg_reacher.slim: metrics.npz's analysed columns, the region trees of each
# condition's first learner) and without the per-update CSV instead (2 MB at 5M, 4 MB at 10M).
RUN=${RUN_NAME:-sagg_reacher}
if [ -f runs/$RUN/metrics.npz ]; then
  rm -rf /tmp/sagg_slim && mkdir -p /tmp/sagg_slim
  tar cf - --exclude checkpoints --exclude progress.csv -C runs $RUN | tar xf - -C /tmp/sagg_slim
  python -c "import sys; from sweeps import sagg_reacher as s; print('slimmed to', s.slim(sys.argv[1]), 'bytes')" \
    /tmp/sagg_slim/$RUN 2>&1 | tee -a $OUT/log.txt
  tar czf $OUT/$RUN.tgz -C /tmp/sagg_slim $RUN
fi
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
