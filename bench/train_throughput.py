"""sra training decisions/s for N learners x 20 envs as one program, next to the env alone at N x 20 envs.

The program is the one `sra.sweep.run` uses: `compile_programs(config, N).chunk`, i.e.
jit(vmap(run_chunk)) over learners, here a chunk of `UPDATES` updates of num_envs x rollout_length
decisions each (ML-Agents' config: 2 x 20 x 1024). Decisions/s is summed over learners:
N x buffer x UPDATES / median chunk seconds. Compile is timed ahead of time (lower + compile).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Dict, List, Optional, Sequence

import jax

from bench import common, env_throughput
from sra import config as sra_config
from sra import sweep
from sra.loop import cached_trainer

LEARNERS = (1, 8, 64, 512)
QUICK_LEARNERS = (1, 2)
UPDATES = 2


def bench_config(quick: bool) -> sra_config.Config:
    """ML-Agents' learner; quick cuts the rollout to 32 decisions (buffer 20 x 32, 2 minibatches of 320)."""
    if quick:
        return sra_config.preset("mlagents", rollout_length=32, minibatch_size=320)[0]
    return sra_config.preset("mlagents")[0]


@functools.lru_cache(maxsize=None)
def measure(config: sra_config.Config, num_learners: int, updates: int = UPDATES, repeats: int = 3) -> Dict:
    """Times `updates` updates of `num_learners` learners (cached: scaling.py reuses the same points).

    Returns decisions_per_s (summed over learners), seconds (median per chunk), compile_s (chunk program),
    program_mib (XLA's arguments + outputs + temporaries), peak_mib (process peak so far; GPU only).
    """
    programs = sweep.compile_programs(config, num_learners)
    n = programs.padded  # = num_learners on one device
    learners = sweep.grid(sra_config.Hyper.create(), range(n))
    hyper = jax.device_put(learners.hyper, programs.sharding)
    keys = jax.device_put(learners.keys(), programs.sharding)
    state = programs.init(hyper, keys)
    update0 = jax.numpy.int32(0)
    chunk, compile_s = common.compile_aot(programs.chunk, state, hyper, updates, update0)
    carry = {"state": state, "update": 0}

    def call():  # the chunk donates its state: chain it, and the update counter with it
        carry["state"], metrics = chunk(carry["state"], hyper, jax.numpy.int32(carry["update"]))
        carry["update"] += updates
        return metrics

    sec, _ = common.time_repeats(call, repeats)
    jax.block_until_ready(carry["state"])
    return {"learners": n, "decisions_per_s": n * config.buffer_size * updates / sec, "seconds": sec,
            "compile_s": compile_s, "program_mib": common.mib(common.program_bytes(chunk)),
            "peak_mib": common.mib(common.peak_bytes())}


def measure_unvmapped(config: sra_config.Config, updates: int = UPDATES, repeats: int = 3) -> Dict:
    """One learner through jit(run_chunk), no learner vmap: the cost of the learner vmap itself (with
    `scheduled_resets` off, also of the reset select the vmap makes of AutoReset's cond)."""
    trainer = cached_trainer(config)
    hyper = sra_config.Hyper.create()
    carry = {"state": jax.jit(trainer.init)(hyper, jax.random.PRNGKey(0))}
    chunk, _ = common.compile_aot(jax.jit(trainer.run_chunk, static_argnums=2, donate_argnums=0),
                                  carry["state"], hyper, updates, jax.numpy.int32(0))
    carry["update"] = 0

    def call():
        carry["state"], metrics = chunk(carry["state"], hyper, jax.numpy.int32(carry["update"]))
        carry["update"] += updates
        return metrics

    sec, _ = common.time_repeats(call, repeats)
    return {"decisions_per_s": config.buffer_size * updates / sec, "seconds": sec}


def run(quick: bool = False, learners: Optional[Sequence[int]] = None) -> List[Dict]:
    """One row per N. Full runs add, at N = 1, the same learner without the learner vmap
    (`unvmapped_decisions_per_s`): what the learner vmap costs a single run."""
    config = bench_config(quick)
    decisions, repeats = env_throughput.sizes(quick)
    rows = []
    for n in learners or (QUICK_LEARNERS if quick else LEARNERS):
        t = measure(config, n)
        e = env_throughput.env_only(t["learners"] * config.num_envs, decisions, repeats)
        r = common.row(
            "train", learners=t["learners"], envs_per_learner=config.num_envs,
            rollout_length=config.rollout_length, minibatch_size=config.minibatch_size,
            epochs=config.num_epochs, updates=UPDATES,
            train_decisions_per_s=t["decisions_per_s"], env_only_decisions_per_s=e["decisions_per_s"],
            ratio_train_env=t["decisions_per_s"] / e["decisions_per_s"],
            seconds_per_update=t["seconds"] / UPDATES, compile_s=t["compile_s"],
            program_mib=t["program_mib"], peak_mib=t["peak_mib"], unvmapped_decisions_per_s=None)
        if n == 1 and not quick:
            r["unvmapped_decisions_per_s"] = measure_unvmapped(config)["decisions_per_s"]
        print(f"train N={n}: {r['train_decisions_per_s']:.3g} decisions/s, env alone "
              f"{r['env_only_decisions_per_s']:.3g}/s (ratio {r['ratio_train_env']:.2f}), "
              f"compile {r['compile_s']:.1f}s", flush=True)
        rows.append(r)
    return rows


FIX_LEARNERS = (1, 512)
QUICK_FIX_LEARNERS = (2,)
FIXES = (  # (variant, Config fields): each row adds one change to the one above
    ("plain", {"scheduled_resets": False, "values_after_rollout": False}),
    ("+ scheduled resets", {"scheduled_resets": True, "values_after_rollout": False}),
    ("+ values after rollout", {"scheduled_resets": True, "values_after_rollout": True}),
)


def run_fixes(quick: bool = False, learners: Optional[Sequence[int]] = None) -> List[Dict]:
    """Before/after of the profiled fixes (sra.loop), one change at a time, in one process:
    `scheduled_resets` (AutoReset's cond on an unbatched schedule instead of the batched `done`, which under the
    learner vmap is a select that runs the reset and a select over the physics state at every step) and
    `values_after_rollout` (the critic's two passes per step moved out of the sequential rollout into one
    batched pass). The quick config's 32-decision rollouts get 32-decision episodes so that resets happen."""
    config = bench_config(quick)
    if quick:
        config = dataclasses.replace(config, env_overrides=(("episode_length", 32),))
    rows = []
    for n in learners or (QUICK_FIX_LEARNERS if quick else FIX_LEARNERS):
        base = None
        for variant, fields in FIXES:
            t = measure(dataclasses.replace(config, **fields), n)
            base = base or t["decisions_per_s"]
            r = common.row("fixes", learners=t["learners"], variant=variant, envs_per_learner=config.num_envs,
                           rollout_length=config.rollout_length,
                           episode_length=dict(config.env_overrides).get("episode_length", 1000),
                           decisions_per_s=t["decisions_per_s"], vs_plain=t["decisions_per_s"] / base,
                           seconds_per_update=t["seconds"] / UPDATES, compile_s=t["compile_s"])
            print(f"fixes N={n} {variant}: {r['decisions_per_s']:.3g} decisions/s (x{r['vs_plain']:.2f})",
                  flush=True)
            rows.append(r)
    return rows


SWITCH_LEARNERS = (1, 12)
SWITCHES = (  # (variant, Config fields): each alone against the default, then all together
    ("default", {}),
    ("sparse mass matrix", {"env_overrides": (("jacobian", "sparse"),)}),  # MJX's LDL instead of cuSOLVER's
    ("analytic dynamics", {"env_overrides": (("dynamics", "analytic"),)}),  # sra.envs.hinge_chain, not mjx.step
    ("critic one pass", {"critic_one_pass": True}),
    ("rollout unroll 2", {"rollout_unroll": 2}),
    ("rollout unroll 4", {"rollout_unroll": 4}),
    ("sgd unroll 4", {"sgd_unroll": 4}),
    ("all", {"critic_one_pass": True, "rollout_unroll": 4, "sgd_unroll": 4}),
    # Not a same-results switch: float32 matmuls on tensor cores (TF32, products ~1e-3 apart), only to measure what
    # pinning 'highest' precision costs where the SGD's arithmetic is the floor (1024 learners on a GPU).
    ("analytic dynamics + tf32 matmuls", {"env_overrides": (("dynamics", "analytic"),),
                                          "matmul_precision": "tensorfloat32"}),
)


def run_switches(quick: bool = False, learners: Optional[Sequence[int]] = None,
                 variants: Optional[Sequence[str]] = None) -> List[Dict]:
    """The speed switches of issue 25 (`Config.critic_one_pass`, `rollout_unroll`, `sgd_unroll`: the same math,
    tests/test_loop.py; the env's `jacobian='sparse'` and `dynamics='analytic'`: the same physics to float rounding,
    tests/test_envs.py and tests/test_hinge_chain.py),
    each against the first variant (default: the default program) in one process on one device."""
    config = bench_config(quick)
    chosen = [(v, f) for v, f in SWITCHES if variants is None or v in variants]
    if variants is not None:
        chosen.sort(key=lambda vf: list(variants).index(vf[0]))
    rows = []
    for n in learners or ((2,) if quick else SWITCH_LEARNERS):
        base = None
        for variant, fields in chosen:
            t = measure(dataclasses.replace(config, **fields), n)
            base = base or t["decisions_per_s"]
            r = common.row("switches", learners=t["learners"], variant=variant, envs_per_learner=config.num_envs,
                           rollout_length=config.rollout_length, decisions_per_s=t["decisions_per_s"],
                           vs_default=t["decisions_per_s"] / base, seconds_per_update=t["seconds"] / UPDATES,
                           compile_s=t["compile_s"])
            print(f"switches N={n} {variant}: {r['decisions_per_s']:.3g} decisions/s (x{r['vs_default']:.2f}), "
                  f"compile {r['compile_s']:.1f}s", flush=True)
            rows.append(r)
    return rows
