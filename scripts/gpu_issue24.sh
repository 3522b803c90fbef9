#!/bin/bash
# Issue 24's GPU work: the locomotion critical period (sweeps/walker_critical_period.py: the walker with an energy
# penalty whose onset is the PenaltyOnset curriculum; 4 onsets x 2 entropy coefficients x 20 seeds), in device-tool
# calls of <= 10 min. Each call resumes the stage from its checkpoints on a warm machine (scripts/gpu_sweep_stage.sh)
# and returns the run directory so far as $OUT/walker_critical_period.tgz.
#   bash scripts/gpu_issue24.sh          (carry .whl)   locally: tar xzf walker_critical_period.tgz -C results
#   then: python -m sweeps.walker_critical_period results/walker_critical_period   (REPORT.md, figures)
T0=$(date +%s)
DONE_FILE=issue24.done
source scripts/gpu_sweep_stage.sh
run_stage walker_critical_period --seeds ${SEEDS:-20} --updates-per-chunk 5 ${STAGE_ARGS}
ls -la $OUT >> $OUT/log.txt
echo "== done at +$(( $(date +%s) - T0 ))s; stages done: $(tr '\n' ' ' < runs/$DONE_FILE)" | tee -a $OUT/log.txt
