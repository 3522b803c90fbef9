#!/bin/bash
# The code under the GPU image's JAX (0.11.x; CI and the CPU machines resolve 0.10.x), in one device-tool call
# (<= 10 min), the quicker part first; each part writes its log as it runs, so a timeout keeps what was done.
#   gpu    a `tiny` train.py run and a tiny critical-period sweep on the GPU, an eager env reset   -> $OUT/gpu.log,
#          sweep.log
#   suite  the whole test suite on the machine's CPUs under that JAX (JAX_PLATFORMS=cpu, -n 14; the render tests
#          skip without an OpenGL backend)                                                         -> $OUT/suite.log
#   bash scripts/gpu_jax011.sh   (carry .whl, which holds pytest, pytest-xdist, execnet, pluggy and iniconfig too;
#   the tree and .whl fill the call's 64 MiB, so where the image lacks matplotlib the figure tests fail on its import)
T0=$(date +%s); BUDGET=${BUDGET:-570}
left() { echo $((T0 + BUDGET - $(date +%s))); }
source scripts/gpu_env.sh
export PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee $OUT/gpu.log
python -c "import importlib.util as u, jax, pytest; print('jax', jax.__version__, 'pytest', pytest.__version__, 'Tracer', jax.core.Tracer, 'missing:', [m for m in ('matplotlib', 'scipy', 'sklearn', 'tqdm', 'filelock', 'imageio_ffmpeg', 'nbclient', 'chex') if u.find_spec(m) is None])" 2>&1 | tee -a $OUT/gpu.log
for part in ${PARTS:-gpu suite}; do
  cap=$(left); [ $cap -lt 30 ] && { echo "skipped (no time): $part" | tee -a $OUT/gpu.log; continue; }
  echo "== $(date +%T) $part (cap ${cap}s)" | tee -a $OUT/gpu.log
  case $part in
  gpu)
    timeout $cap python -c "
import jax
from sra import envs
for name in envs.names():
    env = envs.make(name)
    state = env.reset(jax.random.PRNGKey(0))  # eager: MjxTask.reset's tracer check runs on concrete keys
    print(name, 'eager reset on', jax.tree.leaves(state)[0].devices())
" 2>&1 | grep -v -e "Failed to import warp" -e "Failed to import mujoco_warp" | tee -a $OUT/gpu.log
    timeout $cap python train.py --preset tiny --out runs/jax011_tiny --no-progress 2>&1 | tail -n 6 | tee -a $OUT/gpu.log
    timeout $cap python train.py --sweep critical_period --preset tiny --seeds 2 --out runs/jax011_sweep \
      --no-progress > $OUT/sweep.log 2>&1; tail -n 3 $OUT/sweep.log | tee -a $OUT/gpu.log
    echo "warnings printed by the sweep: $(grep -c Warning $OUT/sweep.log)" | tee -a $OUT/gpu.log ;;
  suite)
    JAX_PLATFORMS=cpu timeout -k 20 $cap python -m pytest -n 14 -p no:cacheprovider -q -rfE --durations=25 \
      2>&1 | tee $OUT/suite.log | tail -n 60 ;;
  esac
done
