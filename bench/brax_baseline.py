"""brax's PPO (`brax.training.agents.ppo.train`) on the same sra env and the same per-update budget.

Mapping of sra's `Config` to brax's arguments. sra's update buffer is num_envs x rollout_length decisions
(ML-Agents: 20 x 1024 = 20480), cut into num_minibatches = buffer / minibatch_size shuffled minibatches of
single transitions, `num_epochs` passes. brax's training step collects
batch_size x num_minibatches trajectories of `unroll_length` steps (running num_envs envs for
batch_size x num_minibatches / num_envs consecutive unrolls), i.e. batch_size x unroll_length x
num_minibatches env steps, then makes `num_updates_per_batch` passes of `num_minibatches` minibatches of
batch_size whole trajectories. With

    unroll_length = U (the largest divisor of gcd(rollout_length, minibatch_size) that is <= 32),
    batch_size = minibatch_size / U,   num_minibatches = sra's,   num_updates_per_batch = num_epochs,

one brax training step is one sra update: the same 20 x 1024 decisions per env (1024 / U unrolls back to
back), the same 40 minibatches of 512 transitions, the same 3 epochs, the same sequential depth. (U cannot be
1024: a minibatch would then be whole 1024-step trajectories, 20 per buffer, and 512 transitions would be
half of one.) What differs: brax's GAE restarts at every U-step segment (bootstrapping from V at its end),
its minibatches shuffle segments rather than transitions, its policy is a tanh-squashed Gaussian
(sra: a Gaussian clipped to +-3 and divided by 3), and its learning rate, epsilon and entropy stay constant
(sra decays them linearly over schedule_steps).

The env stack is sra's own (`AutoReset(Batched(EpisodeStats(env)))`) through `wrap_env_fn`, plus the
info fields brax reads: brax's AutoResetWrapper restores only the physics and the observation, so the
task's info (step counter, active target, ISI) would carry over into the next episode, and its cached first
state would replay one target sequence forever.

Timing: brax's `progress_fn` receives `training/sps` (env steps of one training epoch over that epoch's
wall-clock, measured by brax around a blocking call). The first epoch includes compilation, so
decisions/s is the median over the later epochs, and compile_s is the first epoch's time minus the median
epoch time. Evals are off (`run_evals=False`) in throughput mode.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import statistics
import time
from typing import Dict, List, Optional, Sequence

import flax.linen as nn
import jax
import numpy as np
from brax.envs.base import State, Wrapper
from jax.sharding import Mesh, NamedSharding, PartitionSpec

import sra.envs as envs
from bench import common
from sra import config as sra_config
from sra import sweep
from sra.envs.wrappers import AutoReset, Batched, EpisodeStats

MAX_UNROLL = 32


@contextlib.contextmanager
def _device_put_replicated_shim():
    """brax 0.14.2 calls `jax.device_put_replicated`, which jax >= 0.10 removed: restores it while brax
    runs here (the library never calls it), then removes it again. The copies are committed to `devices`
    with the sharding of brax's pmap outputs (mesh axis 'i'); uncommitted inputs would make the training
    epoch miss the compilation cache on its second call and compile twice."""
    if hasattr(jax, "device_put_replicated"):
        yield
        return
    if hasattr(jax, "device_put_sharded"):
        def shim(x, devices):
            return jax.device_put_sharded([x] * len(devices), devices)
    else:
        def shim(x, devices):
            sharding = NamedSharding(Mesh(np.asarray(devices), ("i",)), PartitionSpec("i"))
            return jax.tree.map(lambda a: jax.device_put(np.stack([np.asarray(a)] * len(devices)), sharding), x)
    jax.device_put_replicated = shim
    try:
        yield
    finally:
        del jax.device_put_replicated


class _BraxFields(Wrapper):
    """Adds the info fields brax's PPO and evaluator read, derived from sra's EpisodeStats, to sra's stack:
    steps [B] (decisions into the episode), episode_done [B], episode_metrics {sum_reward, length} [B]."""

    FIELDS = ("steps", "episode_done", "episode_metrics")

    def reset(self, rng: jax.Array) -> State:
        return self._add(self.env.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        inner = {k: v for k, v in state.info.items() if k not in self.FIELDS}  # sra's reset has none
        return self._add(self.env.step(state.replace(info=inner), action))

    @staticmethod
    def _add(s: State) -> State:
        m = s.metrics
        return s.replace(info=dict(s.info, steps=m["ep_length"], episode_done=s.done,
                                   episode_metrics={"sum_reward": m["ep_return"], "length": m["ep_length"]}))


def _wrap_env_fn(env, episode_length=None, action_repeat=1, randomization_fn=None):
    del episode_length, action_repeat, randomization_fn  # the sra env truncates itself
    return _BraxFields(AutoReset(Batched(EpisodeStats(env), 1)))  # Batched's count: keys set the batch


def brax_kwargs(config: sra_config.Config, hyper: sra_config.Hyper) -> Dict:
    """brax.training.agents.ppo.train arguments equivalent to sra's (config, hyper); see the module doc."""
    from brax.training.agents.ppo import networks as ppo_networks

    g = math.gcd(config.rollout_length, config.minibatch_size)
    unroll = max(u for u in range(1, min(g, MAX_UNROLL) + 1) if g % u == 0)
    h = jax.device_get(hyper)
    env_cfg = envs.make_config(config.env, config.env_preset, **config.env_kwargs())
    activation = {"swish": nn.swish, "relu": nn.relu, "tanh": nn.tanh, "elu": nn.elu}[config.activation]
    return dict(
        num_envs=config.num_envs, unroll_length=unroll, batch_size=config.minibatch_size // unroll,
        num_minibatches=config.num_minibatches, num_updates_per_batch=config.num_epochs,
        episode_length=env_cfg.episode_length, wrap_env_fn=_wrap_env_fn,
        learning_rate=float(h.learning_rate), entropy_cost=float(h.entropy_coef), discounting=float(h.gamma),
        gae_lambda=float(h.gae_lambda), clipping_epsilon=float(h.clip_eps),
        clipping_epsilon_value=float(h.clip_eps),
        vf_loss_coefficient=2.0 * float(h.value_coef),  # brax's value loss carries an extra factor 0.5
        normalize_observations=config.normalize_observations, normalize_advantage=True,
        max_grad_norm=config.max_grad_norm, reward_scaling=1.0,
        network_factory=functools.partial(
            ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=tuple(config.hidden_sizes),
            value_hidden_layer_sizes=tuple(config.hidden_sizes), activation=activation),
    )


def _train(config: sra_config.Config, hyper: sra_config.Hyper, num_timesteps: int, num_evals: int,
           seed: int, run_evals: bool, num_eval_envs: int = 128):
    """brax PPO; returns (list of (host time, step, metrics) from progress_fn, total wall seconds)."""
    from brax.training.agents.ppo import train as brax_ppo

    env = envs.make(config.env, config.env_preset, **config.env_kwargs())
    progress = []
    t0 = time.perf_counter()
    with _device_put_replicated_shim():
        brax_ppo.train(environment=env, num_timesteps=num_timesteps, num_evals=num_evals, seed=seed,
                       run_evals=run_evals, num_eval_envs=num_eval_envs,
                       progress_fn=lambda step, m: progress.append((time.perf_counter(), step, dict(m))),
                       **brax_kwargs(config, hyper))
    return progress, time.perf_counter() - t0


@functools.lru_cache(maxsize=None)
def throughput(config: sra_config.Config, epochs: int = 4, updates_per_epoch: int = 2) -> Dict:
    """One brax learner: `epochs` training epochs of `updates_per_epoch` updates (brax training steps).
    Cached: scaling.py reuses it for its N-times-sequential line."""
    progress, wall = _train(config, sra_config.Hyper.create(),
                            num_timesteps=epochs * updates_per_epoch * config.buffer_size,
                            num_evals=epochs + 1, seed=0, run_evals=False)
    sps = [float(m["training/sps"]) for _, _, m in progress]
    walltime = [float(m["training/walltime"]) for _, _, m in progress]
    epoch_s = np.diff([0.0] + walltime)
    steady = statistics.median(epoch_s[1:])
    return {"decisions_per_s": statistics.median(sps[1:]), "seconds_per_update": steady / updates_per_epoch,
            "compile_s": float(epoch_s[0] - steady), "wall_s": wall, "epochs": len(progress)}


def run(quick: bool = False) -> List[Dict]:
    """brax vs sra, one learner, the same config (train_throughput's)."""
    from bench import train_throughput

    config = train_throughput.bench_config(quick)
    b = throughput(config)
    s = train_throughput.measure(config, 1)
    kw = brax_kwargs(config, sra_config.Hyper.create())
    r = common.row(
        "brax", learners=1, num_envs=config.num_envs, rollout_length=config.rollout_length,
        unroll_length=kw["unroll_length"], batch_size=kw["batch_size"], num_minibatches=kw["num_minibatches"],
        epochs=config.num_epochs, brax_decisions_per_s=b["decisions_per_s"],
        sra_decisions_per_s=s["decisions_per_s"], ratio_sra_brax=s["decisions_per_s"] / b["decisions_per_s"],
        brax_seconds_per_update=b["seconds_per_update"],
        sra_seconds_per_update=s["seconds"] / train_throughput.UPDATES,
        brax_compile_s=b["compile_s"], sra_compile_s=s["compile_s"], peak_mib=common.mib(common.peak_bytes()))
    print(f"brax: {r['brax_decisions_per_s']:.3g} decisions/s vs sra {r['sra_decisions_per_s']:.3g}/s "
          f"(sra/brax {r['ratio_sra_brax']:.2f}); compile brax {r['brax_compile_s']:.1f}s, "
          f"sra {r['sra_compile_s']:.1f}s", flush=True)
    return [r]


# ------------------------------------------------------------------------------------------ reward parity
PARITY_STEPS = 2_000_000
QUICK_PARITY_STEPS = 5 * 640


def parity_config(quick: bool) -> sra_config.Config:
    from bench import train_throughput

    config = train_throughput.bench_config(quick)
    if quick:  # episodes short enough to finish inside the tiny budget
        config = sra_config.preset("mlagents", rollout_length=32, minibatch_size=320,
                                   env_overrides=(("episode_length", 64),))[0]
    return config


PARITY_VARIANTS = {  # name -> Config fields on top of parity_config (the ML-Agents learner)
    "mlagents": {},
    "brax": sra_config.PRESETS["brax"][0],  # brax PPO's loss conventions, all four
    "tanh": {"action_transform": "tanh"},
    "entropy-sum": {"entropy_reduce": "sum"},
    "minibatch-adv": {"advantage_norm": "minibatch"},
    "constant": {"schedule": "constant"},
}


def parity(quick: bool = False, seeds: Sequence[int] = range(5), steps: Optional[int] = None,
           num_evals: int = 10, variants: Sequence[str] = ("mlagents",), with_brax: bool = True) -> List[Dict]:
    """Final mean episode return +- SD over seeds, both trainers, same env and learner-step budget; one row
    per sra variant (PARITY_VARIANTS: which of brax's conventions sra's PPO takes), brax run once.

    sra: `sweep.run` of grid(hyper, seeds) (all seeds in one program); a learner's final return is the mean
    of metrics['return'] (training episodes, stochastic policy) over its last 10% of updates
    (`sra_return_*`), and over the episodes of its last update alone (`sra_last_*`, the nearer match to
    brax's end-of-training eval).
    brax: one run per seed; its final return is eval/episode_reward of the last eval (num_eval_envs=128
    fresh episodes of the final policy, stochastic as in training). with_brax=False leaves its columns
    empty (for ablations of sra alone against an earlier brax row).
    """
    unknown = sorted(set(variants) - set(PARITY_VARIANTS))
    if unknown:
        raise ValueError(f"unknown parity variant(s) {unknown}; valid: {', '.join(PARITY_VARIANTS)}")
    base = parity_config(quick)
    steps = steps or (QUICK_PARITY_STEPS if quick else PARITY_STEPS)
    base = dataclasses.replace(base, total_steps=steps).validate()
    hyper = sra_config.Hyper.create()
    seeds = [int(s) for s in seeds]

    brax_final, brax_wall = None, None
    if with_brax:
        # brax rounds its budget up to whole epochs of whole training steps: make epochs divide sra's updates.
        updates = base.num_updates
        epochs = max(d for d in range(1, min(num_evals, updates) + 1) if updates % d == 0)
        brax_final, brax_wall = [], 0.0
        for s in seeds:
            progress, wall = _train(base, hyper, num_timesteps=updates * base.buffer_size, num_evals=epochs + 1,
                                    seed=s, run_evals=True, num_eval_envs=16 if quick else 128)
            assert progress[-1][1] == updates * base.buffer_size, progress[-1][1]
            brax_final.append(float(progress[-1][2]["eval/episode_reward"]))
            brax_wall += wall
        brax_final = np.asarray(brax_final)
        print(f"parity brax: {np.mean(brax_final):.2f} +- {np.std(brax_final, ddof=1):.2f} ({brax_wall:.0f}s)",
              flush=True)

    rows = []
    for variant in variants:
        config = dataclasses.replace(base, **PARITY_VARIANTS[variant]).validate()
        t0 = time.perf_counter()
        res = sweep.run(config, sweep.grid(hyper, seeds), None, progress=False)
        sra_wall = time.perf_counter() - t0
        ret = np.asarray(res.metrics["return"])  # [L, U]
        tail = max(1, ret.shape[1] // 10)
        sra_final = np.nanmean(ret[:, -tail:], axis=1)
        sra_last = ret[:, -1]
        r = common.row(
            "parity", variant=variant, steps=config.num_updates * config.buffer_size, seeds=len(seeds),
            updates=config.num_updates,
            sra_return_mean=float(np.mean(sra_final)), sra_return_sd=float(np.std(sra_final, ddof=1)),
            sra_last_mean=float(np.nanmean(sra_last)), sra_last_sd=float(np.nanstd(sra_last, ddof=1)),
            brax_return_mean=None if brax_final is None else float(np.mean(brax_final)),
            brax_return_sd=None if brax_final is None else float(np.std(brax_final, ddof=1)),
            sra_wall_s=sra_wall, brax_wall_s=brax_wall,
            sra_returns=[round(float(x), 3) for x in sra_final],
            sra_last_returns=[round(float(x), 3) for x in sra_last],
            brax_returns=None if brax_final is None else [round(float(x), 3) for x in brax_final])
        print(f"parity sra[{variant}] ({r['steps']} steps, {len(seeds)} seeds): {r['sra_return_mean']:.2f} +- "
              f"{r['sra_return_sd']:.2f} (last update {r['sra_last_mean']:.2f} +- {r['sra_last_sd']:.2f}; "
              f"{sra_wall:.0f}s) per seed {r['sra_returns']}", flush=True)
        rows.append(r)
    return rows
