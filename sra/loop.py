"""The one training loop: rollout -> curriculum -> (goal-sampler update) -> PPO update, in one `lax.scan`.

`make_train(config)` returns a `Trainer` of pure functions:

    init(hyper, key) -> TrainState
    run_chunk(state, hyper, num_updates) -> (state, metrics)   # metrics: {name: [num_updates]}
    train(hyper, key) -> (state, metrics)                      # the whole budget in one call

`jax.vmap` any of them over a leading axis of (hyper, key) to run many learners as one program; a single
run is a vmap of size one. Metrics leave the program as fixed-size per-update summaries (`METRICS`), never
per-step trajectories, so 800 learners x 6M steps need no more memory per learner than one run.

The curriculum: before every env step the env's `penalty_coef` is `hyper.penalty` once the learner's step
count (decisions summed over its envs, counted as ML-Agents did) has reached `hyper.onset`, else 0.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Dict, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import State
from brax.training.acme import running_statistics
from flax import struct

from sra import envs, ppo
from sra.config import Config, Hyper
from sra.envs.wrappers import wrap_for_training

# Per-update metrics (each a scalar per update and learner).
EPISODE_METRICS = {  # name -> the EpisodeStats metric averaged over episodes finished in the update
    "return": "ep_return",
    "touches": "ep_touches",
    "distance_moved": "ep_distance_moved",
    "distance_to_optimal": "ep_distance_to_optimal",
    "isi_distance_to_optimal": "ep_isi_distance_to_optimal",
}
METRICS = tuple(EPISODE_METRICS) + (
    "response_time",  # mean decisions from onset to touch, pooled over the touches of finished episodes
    "episodes", "reward_per_step", "penalty_coef", "lesson", "learner_steps", "nonfinite_env",
    "policy_loss", "value_loss", "policy_entropy", "approx_kl", "clip_fraction",
    "learning_rate", "clip_eps", "entropy_coef", "nonfinite_loss",
)


@struct.dataclass
class TrainState:
    learner: ppo.Learner
    env_state: State
    key: jax.Array
    learner_steps: jax.Array  # int32 scalar: decisions summed over this learner's envs
    update: jax.Array         # int32 scalar: updates done


class Trainer(NamedTuple):
    config: Config
    env: Any
    nets: ppo.Networks
    init: Callable
    run_chunk: Callable
    train: Callable


def make_env(config: Config):
    return envs.make(config.env, config.env_preset, **config.env_kwargs())


def make_train(config: Config) -> Trainer:
    config = config.validate()
    env = make_env(config)
    batched = wrap_for_training(env, config.num_envs)
    nets = ppo.make_networks(config, env.action_size)
    obs_size = env.observation_size
    num_envs, horizon = config.num_envs, config.rollout_length

    def init(hyper: Hyper, key: jax.Array) -> TrainState:
        k_net, k_env, k_run = jax.random.split(key, 3)
        learner = ppo.init_learner(nets, k_net, obs_size)
        env_state = batched.reset(jax.random.split(k_env, num_envs))
        state = TrainState(learner, env_state, k_run, jnp.int32(0), jnp.int32(0))
        # No weak-typed leaves (brax's normaliser has one): a restored checkpoint then has exactly the
        # types of a fresh state and reuses the compiled program.
        return jax.tree.map(lambda x: jnp.asarray(x).astype(jnp.asarray(x).dtype), state)

    def rollout(learner: ppo.Learner, env_state: State, key, steps, hyper: Hyper):
        def step(carry, _):
            env_state, key, steps = carry
            key, k_act = jax.random.split(key)
            coef = jnp.where(steps >= hyper.onset, hyper.penalty, 0.0)
            env_state = env_state.replace(
                info=dict(env_state.info, penalty_coef=jnp.full((num_envs,), coef, jnp.float32)))
            norm_obs = ppo.normalize(nets, learner, env_state.obs)
            raw, action, log_prob = ppo.sample_action(nets, learner.params, norm_obs, k_act)
            v = ppo.value(nets, learner.params, norm_obs)
            nxt = batched.step(env_state, action)
            # Value of the observation the action led to, before any auto-reset: bootstraps truncations.
            v_next = ppo.value(nets, learner.params, ppo.normalize(nets, learner, nxt.info["final_obs"]))
            truncation = nxt.info["truncation"]
            termination = nxt.done * (1.0 - truncation)
            out = dict(obs=env_state.obs, raw=raw, log_prob=log_prob, value=v, next_value=v_next,
                       reward=nxt.reward, done=nxt.done, termination=termination,
                       metrics={k: nxt.metrics.get(k, jnp.zeros_like(nxt.reward)) for k in _NEEDED_ENV_METRICS})
            return (nxt, key, steps + num_envs), out

        (env_state, key, steps), traj = jax.lax.scan(step, (env_state, key, steps), None, length=horizon)
        return env_state, key, steps, traj

    def one_update(state: TrainState, hyper: Hyper):
        learner = state.learner
        key, k_roll, k_upd = jax.random.split(state.key, 3)
        env_state, _, steps, traj = rollout(learner, state.env_state, k_roll, state.learner_steps, hyper)
        if config.normalize_observations:
            learner = learner.replace(normalizer=running_statistics.update(
                learner.normalizer, traj["obs"].reshape(-1, obs_size)))
        adv, ret = ppo.compute_gae(traj["reward"], traj["value"], traj["next_value"], traj["done"],
                                   traj["termination"], hyper.gamma, hyper.gae_lambda)
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731  [T, B, ...] -> [T*B, ...]
        batch = ppo.Batch(flat(traj["obs"]), flat(traj["raw"]), flat(traj["log_prob"]), flat(traj["value"]),
                          flat(adv), flat(ret))
        learner, stats = ppo.update(nets, learner, batch, hyper, state.learner_steps, k_upd)
        metrics = _summarize(traj, stats, steps, hyper)
        new_state = TrainState(learner, env_state, key, steps, state.update + 1)
        return new_state, metrics

    def run_chunk(state: TrainState, hyper: Hyper, num_updates: int):
        return jax.lax.scan(lambda s, _: one_update(s, hyper), state, None, length=num_updates)

    def train(hyper: Hyper, key: jax.Array):
        return run_chunk(init(hyper, key), hyper, config.num_updates)

    return Trainer(config, env, nets, init, run_chunk, train)


_NEEDED_ENV_METRICS = tuple(EPISODE_METRICS.values()) + ("ep_response_time_sum", "nonfinite")


def _summarize(traj, stats, steps, hyper: Hyper) -> Dict[str, jax.Array]:
    """Per-update scalars: episode statistics of the episodes finished during this update's rollout."""
    done = traj["done"]
    episodes = done.sum()
    per_episode = lambda x: (x * done).sum() / jnp.maximum(episodes, 1.0)  # noqa: E731
    m = traj["metrics"]
    out = {name: jnp.where(episodes > 0, per_episode(m[src]), jnp.nan) for name, src in EPISODE_METRICS.items()}
    touches = (m["ep_touches"] * done).sum()
    out["response_time"] = jnp.where(touches > 0, (m["ep_response_time_sum"] * done).sum() / touches, jnp.nan)
    lesson = (steps >= hyper.onset).astype(jnp.float32)
    loss_ok = jnp.isfinite(stats["policy_loss"]) & jnp.isfinite(stats["value_loss"])
    out.update(
        episodes=episodes,
        reward_per_step=traj["reward"].mean(),
        penalty_coef=lesson * hyper.penalty,
        lesson=lesson + 1.0,
        learner_steps=steps.astype(jnp.float32),
        nonfinite_env=m["nonfinite"].sum(),
        nonfinite_loss=(~loss_ok).astype(jnp.float32),
        **stats,
    )
    return {k: out[k] for k in METRICS}


@functools.lru_cache(maxsize=8)
def cached_trainer(config: Config) -> Trainer:
    """One Trainer (and so one set of compiled functions) per static config in a process."""
    return make_train(config)
