#!/bin/bash
# Issue 23's `unity` contrast on the analytic arm in one device call (<= 10 min): the `unity` preset (the public
# code's 50-frame ISI, where 2M trailed at 6M in results/fidelity_unity_gpu/ but was still closing), onsets
# {0, 400K, 800K, 2M} x beta 5e-3 x 50 seeds = 200 learners, to 10.24M learner steps: is the late onset's cost
# permanent or a slower recovery? Resumable like the other stages; returns $OUT/critical_period.tgz.
#   bash scripts/gpu_unity_50.sh     (carry .whl)   locally: tar xzf critical_period.tgz -C results
T0=$(date +%s)
DONE_FILE=unity50.done
source scripts/gpu_sweep_stage.sh
run_stage critical_period --env-preset unity --entropy-coefs 5e-3 --seeds ${SEEDS:-50} --steps ${STEPS:-10240000} \
  --env-set dynamics=analytic ${STAGE_ARGS}
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
