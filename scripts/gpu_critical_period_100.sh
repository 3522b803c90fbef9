#!/bin/bash
# The paper's critical-period sweep at 100 seeds (4 onsets x 2 entropy coefficients x 100 = 800 learners x 6M
# learner steps, ML-Agents' learner, the `paper` env preset) on the arm's hand-derived dynamics
# (`--env-set dynamics=analytic`: 2.3-2.5x MJX's decisions/s at 400-1024 learners on an H100), in one device call
# of <= 10 min. Resumable like the other stages (scripts/gpu_sweep_stage.sh); returns $OUT/critical_period.tgz.
#   bash scripts/gpu_critical_period_100.sh     (carry .whl)   locally: tar xzf critical_period.tgz -C results
T0=$(date +%s)
DONE_FILE=critical100.done
source scripts/gpu_sweep_stage.sh
run_stage critical_period --seeds ${SEEDS:-100} --env-set dynamics=analytic ${STAGE_ARGS}
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
