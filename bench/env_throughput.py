"""Env decisions/s: the training stack `wrap_for_training(SequentialReacher, B)` against a bare `mjx.step`
loop of the same model at the same batch (DESIGN.md's practical ceiling).

Every program is one jitted `lax.scan` of T decisions; each decision draws uniform random actions [B, 4]
inside the scan. Programs:

- env: `wrap_for_training(env, B)`, one flat batch of B envs.
- bare: torques into `xfrc_applied`, then `substeps` (4) x (`mjx.step` + the env's swing-rate cap). No
  kinematics pass, task logic, observation or reset. (Without the cap, random torques drive the uncapped
  arm to NaN within a few hundred decisions, and a NaN benchmark measures nothing.)
- learners: B/20 learners x `wrap_for_training(env, 20)` under `jax.vmap`, the env as the training loop
  runs it. Under that vmap AutoReset's `lax.cond` becomes a select, so the reset is computed every step.
- reset every step: the env program with episode_length=1, so AutoReset's reset branch runs every decision.

`run_walker` does the same env-vs-bare comparison for the quadruped with joint actions (`walker`): bare is
the servo targets written to `ctrl`, then `substeps` (5) x `mjx.step`, no kinematics pass, reward, falls,
observation or reset.
"""

from __future__ import annotations

import functools
from typing import Dict, List, Optional, Sequence

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

import sra.envs as envs
from bench import common
from sra.envs.wrappers import wrap_for_training

BATCHES = (1024, 4096, 16384, 65536)
QUICK_BATCHES = (20, 40)  # = the quick train bench's N x 20 envs, so its env-only column reuses these programs
ENVS_PER_LEARNER = 20
VARIANTS_AT = 16384  # full runs: the learners and reset-every-step programs at the target's batch only


def _actions(key, shape):
    return jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)


def env_program(env, batch: int, decisions: int):
    """(init(key) -> state, run(state, key) -> state): `decisions` steps of the training stack, [B] envs."""
    w = wrap_for_training(env, batch)

    def run(state, key):
        def body(s, k):
            return w.step(s, _actions(k, (batch, env.action_size))), None
        return jax.lax.scan(body, state, jax.random.split(key, decisions))[0]

    return w.reset, run


def learners_program(env, batch: int, decisions: int):
    """As env_program, with the batch as [batch // 20 learners, 20 envs] under jax.vmap (state leaves [L, 20, ...])."""
    n = batch // ENVS_PER_LEARNER
    w = wrap_for_training(env, ENVS_PER_LEARNER)

    def init(key):
        return jax.vmap(w.reset)(jax.random.split(key, n))

    def run(state, key):
        def body(s, k):
            return jax.vmap(w.step)(s, _actions(k, (n, ENVS_PER_LEARNER, env.action_size))), None
        return jax.lax.scan(body, state, jax.random.split(key, decisions))[0]

    return init, run


def bare_program(env, batch: int, decisions: int):
    """(init(key) -> mjx.Data [B], run(data, key) -> data): the physics alone, same model and substeps."""
    m, mj, cfg = env.mjx_model, env.mj_model, env.config
    upper, fore = mj.body("upper_arm").id, mj.body("forearm").id
    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    data0 = mjx.put_data(mj, d)

    def init(key):
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape).copy(), data0)

    def cap(qvel):  # the env's swing-rate cap: |(qdot_x, qdot_y)| of each segment <= max_angular_velocity
        pairs = qvel.reshape(2, 2)
        norm = jnp.linalg.norm(pairs, axis=-1, keepdims=True)
        return (pairs * jnp.minimum(1.0, cfg.max_angular_velocity / jnp.maximum(norm, 1e-12))).reshape(4)

    def substep(d, _):
        d = mjx.step(m, d)
        return d.replace(qvel=cap(d.qvel)), None

    def decide(data, a):
        a = a * cfg.torque_scale
        xfrc = jnp.zeros((mj.nbody, 6), jnp.float32).at[upper, 3:5].set(a[:2]).at[fore, 3:5].set(a[2:])
        return jax.lax.scan(substep, data.replace(xfrc_applied=xfrc), None, length=cfg.substeps)[0]

    def run(data, key):
        def body(d, k):
            return jax.vmap(decide)(d, _actions(k, (batch, env.action_size))), None
        return jax.lax.scan(body, data, jax.random.split(key, decisions))[0]

    return init, run


def walker_bare_program(env, batch: int, decisions: int):
    """The walker's physics alone: targets centre + action x half-range into `ctrl`, `substeps` x `mjx.step`."""
    m, cfg = env.mjx_model, env.config
    data0 = env._init_data

    def init(key):
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape).copy(), data0)

    def decide(data, a):
        data = data.replace(ctrl=env._centre + env._half * a)
        return jax.lax.scan(lambda d, _: (mjx.step(m, d), None), data, None, length=cfg.substeps)[0]

    def run(data, key):
        def body(d, k):
            return jax.vmap(decide)(d, _actions(k, (batch, env.action_size))), None
        return jax.lax.scan(body, data, jax.random.split(key, decisions))[0]

    return init, run


WALKER_BATCHES = (1024, 16384)
QUICK_WALKER_BATCHES = (20,)


def run_walker(quick: bool = False, batches: Optional[Sequence[int]] = None) -> List[Dict]:
    """The quadruped (`walker`, joint actions): env vs bare `mjx.step` at each batch, one row each."""
    batches = batches or (QUICK_WALKER_BATCHES if quick else WALKER_BATCHES)
    decisions, repeats = sizes(quick)
    env = envs.make("walker")
    rows = []
    for b in batches:
        e = measure(env_program, env, b, decisions, repeats)
        bare = measure(walker_bare_program, env, b, decisions, repeats)
        r = common.row("walker_env", batch=b, decisions=decisions, substeps=env.config.substeps,
                       env_decisions_per_s=e["decisions_per_s"], bare_decisions_per_s=bare["decisions_per_s"],
                       ratio_env_bare=e["decisions_per_s"] / bare["decisions_per_s"],
                       env_compile_s=e["compile_s"], bare_compile_s=bare["compile_s"],
                       peak_mib=common.mib(common.peak_bytes()))
        print(f"walker B={b}: env {r['env_decisions_per_s']:.3g}/s, bare {r['bare_decisions_per_s']:.3g}/s "
              f"(env/bare {r['ratio_env_bare']:.2f})", flush=True)
        rows.append(r)
    return rows


def measure(program, env, batch: int, decisions: int, repeats: int) -> Dict:
    """Decisions/s (envs x decisions per call, median of `repeats`), compile seconds, program memory."""
    init, run = program(env, batch, decisions)
    key = jax.random.PRNGKey(0)
    state = jax.jit(init)(key)
    envs_run = _num_envs(state)  # the learners program runs 20 x (batch // 20)
    compiled, compile_s = common.compile_aot(run, state, key)
    sec, _ = common.time_repeats(lambda: compiled(state, key), repeats)
    return {"decisions_per_s": envs_run * decisions / sec, "envs": envs_run, "seconds": sec,
            "compile_s": compile_s, "program_mib": common.mib(common.program_bytes(compiled))}


def _num_envs(state) -> int:
    """Envs in a state (qpos [..., nq]: every axis but the last is a batch axis)."""
    qpos = state.pipeline_state.qpos if hasattr(state, "pipeline_state") else state.qpos
    return int(qpos.size // qpos.shape[-1])


@functools.lru_cache(maxsize=None)
def env_only(batch: int, decisions: int, repeats: int) -> Dict:
    """The training stack's decisions/s at `batch` envs (cached: train_throughput reuses it)."""
    return measure(env_program, envs.make("sequential_reacher"), batch, decisions, repeats)


def sizes(quick: bool):
    """(decisions per timed call, repeats)."""
    return (64, 3) if quick else (256, 5)


def run(quick: bool = False, batches: Optional[Sequence[int]] = None, variants: Optional[bool] = None,
        decisions: Optional[int] = None, repeats: Optional[int] = None) -> List[Dict]:
    """One row per batch. `variants` (the learners and reset-every-step programs): at VARIANTS_AT by default,
    the first batch when quick (each program is one more compile)."""
    batches = batches or (QUICK_BATCHES if quick else BATCHES)
    decisions = decisions or sizes(quick)[0]
    repeats = repeats or sizes(quick)[1]
    env = envs.make("sequential_reacher")
    always_reset = envs.make("sequential_reacher", episode_length=1)
    rows = []
    for i, b in enumerate(batches):
        e = env_only(b, decisions, repeats)
        bare = measure(bare_program, env, b, decisions, repeats)
        r = common.row(
            "env", batch=b, decisions=decisions,
            env_decisions_per_s=e["decisions_per_s"], bare_decisions_per_s=bare["decisions_per_s"],
            ratio_env_bare=e["decisions_per_s"] / bare["decisions_per_s"],
            learners_x20_decisions_per_s=None, ratio_learners_env=None,
            reset_every_step_decisions_per_s=None, ratio_reset_every_step_env=None,
            env_compile_s=e["compile_s"], bare_compile_s=bare["compile_s"],
            env_program_mib=e["program_mib"], peak_mib=None)
        if variants if variants is not None else (i == 0 if quick else b == VARIANTS_AT):
            vm = measure(learners_program, env, b, decisions, repeats)["decisions_per_s"]
            forced = measure(env_program, always_reset, b, decisions, repeats)["decisions_per_s"]
            r.update(learners_x20_decisions_per_s=vm, ratio_learners_env=vm / e["decisions_per_s"],
                     reset_every_step_decisions_per_s=forced,
                     ratio_reset_every_step_env=forced / e["decisions_per_s"])
        r["peak_mib"] = common.mib(common.peak_bytes())
        print(f"env B={b}: env {r['env_decisions_per_s']:.3g}/s, bare {r['bare_decisions_per_s']:.3g}/s "
              f"(env/bare {r['ratio_env_bare']:.2f})"
              + ("" if r["ratio_learners_env"] is None else
                 f", as learners x20 {r['ratio_learners_env']:.2f}x env, "
                 f"reset every step {r['ratio_reset_every_step_env']:.2f}x env"), flush=True)
        rows.append(r)
    return rows
