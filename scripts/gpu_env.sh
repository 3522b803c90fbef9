# Source on a GPU machine whose image has jax/flax/optax/orbax but not mujoco/mjx/brax:
#   pip download (on a machine with the registry) into .whl/, carry .whl, then `source scripts/gpu_env.sh`.
# See README "Notes: GPU machines without mujoco".
[ -d /tmp/site/mujoco ] || pip install -q --no-deps --no-index --target /tmp/site .whl/*.whl 2>&1 | grep -v -i warning
export PYTHONPATH=/tmp/site:$PWD${PYTHONPATH:+:$PYTHONPATH}
export XLA_PYTHON_CLIENT_PREALLOCATE=false
python -c "import jax, mujoco, brax, flax, optax, orbax.checkpoint; from mujoco import mjx; print('jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__)"
