"""Where one training update's time goes, stage by stage, at N learners (issue 25's CPU profile).

Each stage is its own program, jit(vmap) over N learners as `sra.sweep` runs them, on ML-Agents' config (20 envs x
1024-decision rollouts, 3 epochs x 40 minibatches of 512; `--quick`: 32-decision rollouts, 2 minibatches):

- `update`: one whole update, the training program itself (`compile_programs(config, N).chunk`, 1 update);
- `env`: the rollout's env steps alone (the training stack `wrap_for_training`, the loop's reset schedule, random
  actions), rollout_length decisions;
- `policy`: the rollout's network passes alone, per decision the loop's normalise + Gaussian sample (the actor) and,
  with `values_after_rollout`, the critic's two batched passes after the scan;
- `gae`: `ppo.compute_gae` over the [T, B] rollout;
- `sgd`: `ppo.update`, the epochs of minibatch steps on a [T x B] batch (random data of the right shapes);
- `rest`: update - env - policy - gae - sgd (the curricula, the normaliser update, the summaries, the scan's own
  overhead, and whatever the stages cost apart that they do not cost together).

Every stage is traced under `config.matmul_precision`, as the update is (`sra.config.pinned_precision`).
Times are medians of `repeats` runs after a warm-up (sra's timing discipline, bench.common). The numbers name the
device; they are for finding where the time goes, so the shares matter more than the absolute values.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Optional, Sequence

import jax
import jax.numpy as jnp

from bench import common, train_throughput
from sra import ppo, sweep
from sra import config as sra_config
from sra.envs.wrappers import wrap_for_training
from sra.loop import cached_trainer

LEARNERS = (1, 12)
QUICK_LEARNERS = (1, 2)
STAGES = ("update", "env", "policy", "gae", "sgd", "rest")


def _stage_programs(config: sra_config.Config):
    """(env_rollout, policy_rollout, gae, sgd): per-learner functions of the stages (vmapped by the caller)."""
    trainer = cached_trainer(config)
    env, nets = trainer.env, trainer.nets
    T, B = config.rollout_length, config.num_envs
    stack = wrap_for_training(env, B, action_ranges=any(c.action_ranges for c in trainer.curricula))
    episode_length = getattr(env, "fixed_episode_length", None) if config.scheduled_resets else None

    def env_rollout(env_state, key, update):
        def step(s, scanned):
            i, k = scanned
            action = jax.random.uniform(k, (B, env.action_size), minval=-1.0, maxval=1.0)
            scheduled = None if episode_length is None else (update * T + i + 1) % episode_length == 0
            nxt = stack.step(s, action, scheduled)
            return nxt, nxt.reward
        return jax.lax.scan(step, env_state, (jnp.arange(T, dtype=jnp.int32), jax.random.split(key, T)))

    def policy_rollout(learner, obs, key):
        """The loop's per-decision network work on a fixed observation batch [B, O] (the env is the other stage)."""
        def step(o, k):
            norm = ppo.normalize(nets, learner, o)
            raw, action, log_prob = ppo.sample_action(nets, learner.params, norm, k)
            out = {"raw": raw, "log_prob": log_prob}
            if not config.values_after_rollout:
                out["value"] = ppo.value(nets, learner.params, norm)
                out["next_value"] = ppo.value(nets, learner.params, norm + action.sum())
            return o + 1e-3 * action.sum(-1, keepdims=True), out
        o, traj = jax.lax.scan(step, obs, jax.random.split(key, T))
        if config.values_after_rollout:
            seen = jnp.broadcast_to(o, (T,) + o.shape)
            traj["value"] = ppo.value(nets, learner.params, ppo.normalize(nets, learner, seen))
            traj["next_value"] = ppo.value(nets, learner.params, ppo.normalize(nets, learner, seen + 1.0))
        return traj

    def gae(reward, value, next_value, done, hyper):
        return ppo.compute_gae(reward, value, next_value, done, done * 0.5, hyper.gamma, hyper.gae_lambda)

    def sgd(learner, batch, hyper, key):
        return ppo.update(nets, learner, batch, hyper, jnp.int32(0), key)

    # Each stage under the config's float32 matmul precision, as the training program traces itself (a GPU would
    # otherwise multiply the stages' networks in TF32 and the whole update in float32; before 2026-12-24 it did).
    return tuple(sra_config.pinned_precision(config, f) for f in (env_rollout, policy_rollout, gae, sgd))


def measure(config: sra_config.Config, num_learners: int, repeats: int = 3) -> Dict:
    """Seconds per update of each stage at `num_learners` (medians), and the compile seconds of each."""
    env_rollout, policy_rollout, gae, sgd = _stage_programs(config)
    programs = sweep.compile_programs(config, num_learners)
    n = programs.padded
    learners = sweep.grid(sra_config.Hyper.create(), range(n))
    hyper = jax.device_put(learners.hyper, programs.sharding)
    state = programs.init(hyper, jax.device_put(learners.keys(), programs.sharding))
    T, B = config.rollout_length, config.num_envs
    obs_size = state.env_state.obs.shape[-1]
    k = jax.random.split(jax.random.PRNGKey(1), 4)
    keys = jax.vmap(lambda i: jax.random.fold_in(k[0], i))(jnp.arange(n))
    out: Dict = {"learners": n}

    def timed(name, fn, *args, chain=None):
        compiled, out[f"{name}_compile_s"] = common.compile_aot(fn, *args)
        if chain is None:
            sec, _ = common.time_repeats(lambda: compiled(*args), repeats)
        else:
            sec, _ = common.time_repeats(lambda: chain(compiled), repeats)
        out[f"{name}_s"] = sec

    # The whole update: the training program, chained (it donates its state).
    carry = {"state": state, "update": 0}

    def chunk_call(compiled):
        carry["state"], metrics = compiled(carry["state"], hyper, jnp.int32(carry["update"]))
        carry["update"] += 1
        return metrics
    compiled, out["update_compile_s"] = common.compile_aot(programs.chunk, state, hyper, 1, jnp.int32(0))
    out["update_s"], _ = common.time_repeats(lambda: chunk_call(compiled), repeats)
    state = carry["state"]

    env_state = state.env_state
    timed("env", jax.jit(jax.vmap(env_rollout, in_axes=(0, 0, None))), env_state, keys, jnp.int32(0))
    obs = jax.random.normal(k[1], (n, B, obs_size))
    timed("policy", jax.jit(jax.vmap(policy_rollout)), state.learner, obs, keys)
    r = jax.random.normal(k[2], (4, n, T, B))
    done = (r[3] > 2.0).astype(jnp.float32)
    timed("gae", jax.jit(jax.vmap(gae)), r[0], r[1], r[2], done, hyper)
    d = jax.random.normal(k[3], (n, T * B, obs_size + 5))
    act = d[..., obs_size:obs_size + state.learner.params.actor["params"]["log_std"].shape[-1]]
    batch = ppo.Batch(d[..., :obs_size], act, -jnp.abs(d[..., -1]), d[..., -2], d[..., -3], d[..., -4])
    timed("sgd", jax.jit(jax.vmap(sgd)), state.learner, batch, hyper, keys)
    out["rest_s"] = out["update_s"] - sum(out[f"{s}_s"] for s in STAGES[1:-1])
    return out


def run(quick: bool = False, learners: Optional[Sequence[int]] = None,
        variants: Optional[Sequence[str]] = None) -> List[Dict]:
    """The stage table at each learner count, for the default program or for named variants of
    `train_throughput.SWITCHES` (e.g. `--switches "analytic dynamics"`: where the hand-derived arm's time goes)."""
    base = train_throughput.bench_config(quick)
    switches = dict(train_throughput.SWITCHES)
    rows = []
    for variant in variants or ("default",):
        config = dataclasses.replace(base, **switches[variant])
        for n in learners or (QUICK_LEARNERS if quick else LEARNERS):
            m = measure(config, n)
            for stage in STAGES:
                rows.append(common.row(
                    "stages", variant=variant, learners=m["learners"], stage=stage,
                    rollout_length=config.rollout_length, minibatches=config.num_minibatches,
                    ms_per_update=1e3 * m[f"{stage}_s"], share=m[f"{stage}_s"] / m["update_s"],
                    compile_s=m.get(f"{stage}_compile_s")))
            print(f"stages {variant} N={m['learners']}: " + ", ".join(
                f"{s} {1e3 * m[f'{s}_s']:.0f} ms ({m[f'{s}_s'] / m['update_s']:.0%})" for s in STAGES), flush=True)
    return rows
