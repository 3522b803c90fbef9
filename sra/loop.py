"""The one training loop: rollout -> curricula -> PPO update, in one `lax.scan`, for any env of the contract.

`make_train(config)` returns a `Trainer` of pure functions:

    init(hyper, key) -> TrainState
    run_chunk(state, hyper, num_updates, update0) -> (state, metrics)   # metrics: {name: [num_updates]}
    train(hyper, key) -> (state, metrics)                      # the whole budget in one call

`jax.vmap` any of them over a leading axis of (hyper, key) to run many learners as one program; a single run is a
vmap of size one. Metrics leave the program as fixed-size per-update summaries (`Trainer.metric_names`), never
per-step trajectories, so 800 learners x 6M steps need no more memory per learner than one run.

The loop knows no env and no task: the env declares its per-episode statistics and the inputs the loop may write
(sra.envs.base); curricula (sra.curricula: the movement-penalty onset, the goal sampler with the maturational
clock) are plug-ins composed here, each with its state in `TrainState.curricula[name]`, each writing into the env's
`info["loop"]` before every decision. Per update the loop reports, for every statistic the env declares, the mean
over the episodes that finished in the update (pooled statistics: the ratio of their sums), then the learner's and
the curricula's metrics. Traced env fields (`hyper.env`) are installed by `init` (`env.with_params`).

Scheduled resets (`config.scheduled_resets`, envs with a `fixed_episode_length` L): all of a learner's envs start
together and every episode lasts L decisions, so env steps g = u·T + i (update u, rollout step i) with
(g + 1) mod L = 0 are the only ones that end episodes. `run_chunk` takes the chunk's first update `update0` as an
unbatched argument (every learner of a program is at the same update), so the predicate is unbatched and
`AutoReset`'s `lax.cond` stays a cond under the learner vmap; without it the cond becomes a select that runs the
reset (and a select over the whole physics state) at every step. `reset_misses` counts envs done off the schedule
(only a NaN can do that; the host loop stops the run).
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Dict, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
from brax.envs.base import State
from brax.training.acme import running_statistics
from flax import struct

from sra import envs, ppo
from sra.config import Config, Hyper, pinned_precision
from sra.curricula import check_hyper as _check_curricula
from sra.curricula import curricula_for
from sra.envs.base import LOOP, episode_stats_of
from sra.envs.wrappers import ActionRange, Batched, wrap_for_training

LEARNER_METRICS = (
    "episodes", "reward_per_step", "learner_steps", "nonfinite_env", "reset_misses",
    "policy_loss", "value_loss", "policy_entropy", "approx_kl", "clip_fraction",
    "learning_rate", "clip_eps", "entropy_coef_now", "nonfinite_loss",
)
"""Per-update metrics of every run, besides the env's statistics and the curricula's metrics. `learning_rate`,
`clip_eps` and `entropy_coef_now` are the schedules' values at the update (the learner's `entropy_coef` is its
starting β, a column of the learner table)."""


@struct.dataclass
class TrainState:
    learner: ppo.Learner
    env_state: State
    key: jax.Array
    learner_steps: jax.Array  # int32 scalar: decisions summed over this learner's envs
    update: jax.Array         # int32 scalar: updates done
    episodes: jax.Array       # int32 scalar: episodes finished (the ML-Agents onset gating counts them)
    curricula: Dict[str, Any]  # name -> that curriculum's state


class Trainer(NamedTuple):
    config: Config
    env: Any
    nets: ppo.Networks
    init: Callable
    run_chunk: Callable
    train: Callable
    evaluate: Optional[Callable] = None
    """With a goal sampler: evaluate(state, hyper, goals [G, D]) -> {'eval_error', 'eval_closest': [G]}, the
    deterministic policy's final and closest distance of `env.achieved` to each goal over one episode."""
    curricula: Tuple = ()
    metric_names: Tuple[str, ...] = ()


def check_hyper(config: Config, hyper: Hyper) -> None:
    """Host-side check of the traced env, curriculum, goal and maturation parameters (any leading learner axis): a
    ValueError naming the value, before anything is compiled."""
    ppo.check_hyper(config, hyper)
    _check_curricula(config, hyper, envs.spec(config).env)


def make_env(config: Config):
    return envs.make(config.env, config.env_preset, **config.env_kwargs())


def make_train(config: Config) -> Trainer:
    config = config.validate()
    env = make_env(config)
    # The curricula come first: whether the stack applies joint ranges is theirs to say (McSAGG's clock).
    curricula = curricula_for(config, env, config.num_envs, lambda s: batched.after_reset(s))
    batched = wrap_for_training(env, config.num_envs,
                                action_ranges=any(c.action_ranges for c in curricula))
    nets = ppo.make_networks(config, env.action_size)
    num_envs, horizon = config.num_envs, config.rollout_length
    episode_length = getattr(env, "fixed_episode_length", None) if config.scheduled_resets else None
    stats = [s for s in episode_stats_of(env) if s.name != "length"]
    names = metric_names(env, curricula)

    def init(hyper: Hyper, key: jax.Array) -> TrainState:
        k_net, k_env, k_run = jax.random.split(key, 3)
        learner = ppo.init_learner(nets, k_net, env.observation_size)
        env_state = batched.reset(jax.random.split(k_env, num_envs))
        if hyper.env:  # this learner's values of the env's traced fields (AutoReset keeps them)
            env_state = jax.vmap(env.with_params, in_axes=(0, None))(env_state, hyper.env)
        states, k_run, env_state = _init_curricula(curricula, hyper, k_run, env_state)
        return _strongly_typed(TrainState(learner, env_state, k_run, jnp.int32(0), jnp.int32(0), jnp.int32(0), states))

    def rollout(state: TrainState, key, hyper: Hyper, update):
        learner = state.learner
        plans, xs = {}, {}
        for c in curricula:
            plans[c.name], xs[c.name], key = c.start_rollout(state.curricula[c.name], key, hyper)

        def step(carry, scanned):
            env_state, key, steps, episodes = carry
            i, xs_t = scanned
            key, k_act = jax.random.split(key)
            ctx = {"steps": steps, "episodes": episodes}
            written = {c.name: c.before_step(state.curricula[c.name], plans[c.name], xs_t[c.name], env_state, ctx,
                                             hyper) for c in curricula}
            env_state = write_loop_inputs(env_state, written.values())
            norm_obs = ppo.normalize(nets, learner, env_state.obs)
            raw, action, log_prob = ppo.sample_action(nets, learner.params, norm_obs, k_act)
            scheduled = None
            if episode_length is not None:  # unbatched: from the update and step counters alone
                scheduled = (update * horizon + i + 1) % episode_length == 0
            nxt = batched.step(env_state, action, scheduled)
            out = _transition(env_state, nxt, raw, log_prob, scheduled, stats, config.values_after_rollout)
            if not config.values_after_rollout:
                # The value of the observation the action led to, before any auto-reset, bootstraps truncations.
                norm_next = ppo.normalize(nets, learner, nxt.info["final_obs"])
                if config.critic_one_pass:  # one [2B] pass: the same rows, one network call
                    both = ppo.value(nets, learner.params, jnp.concatenate([norm_obs, norm_next]))
                    out["value"], out["next_value"] = both[:num_envs], both[num_envs:]
                else:
                    out["value"] = ppo.value(nets, learner.params, norm_obs)
                    out["next_value"] = ppo.value(nets, learner.params, norm_next)
            out["curricula"] = {c.name: {"written": written[c.name], "record": c.record(nxt)} for c in curricula}
            episodes = episodes + nxt.done.sum().astype(jnp.int32)
            return (nxt, key, steps + num_envs, episodes), out

        scanned = (jnp.arange(horizon, dtype=jnp.int32), xs)
        carry = (state.env_state, key, state.learner_steps, state.episodes)
        (env_state, key, steps, episodes), traj = jax.lax.scan(step, carry, scanned, length=horizon,
                                                                 unroll=config.rollout_unroll)
        if config.values_after_rollout:  # [T, B] each, one batched pass per critic input
            traj["value"], traj["next_value"] = (ppo.value(nets, learner.params, ppo.normalize(nets, learner, o))
                                                 for o in (traj["obs"], traj.pop("final_obs")))
        return env_state, steps, episodes, traj, plans

    def one_update(state: TrainState, hyper: Hyper, update):
        learner = state.learner
        key, k_roll, k_upd = jax.random.split(state.key, 3)
        env_state, steps, episodes, traj, plans = rollout(state, k_roll, hyper, update)
        if config.normalize_observations:
            learner = learner.replace(normalizer=running_statistics.update(
                learner.normalizer, traj["obs"].reshape(-1, env.observation_size)))
        adv, ret = ppo.compute_gae(traj["reward"], traj["value"], traj["next_value"], traj["done"],
                                   traj["termination"], hyper.gamma, hyper.gae_lambda)
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731  [T, B, ...] -> [T*B, ...]
        batch = ppo.Batch(flat(traj["obs"]), flat(traj["raw"]), flat(traj["log_prob"]), flat(traj["value"]),
                          flat(adv), flat(ret))
        learner, learn_stats = ppo.update(nets, learner, batch, hyper, state.learner_steps, k_upd)
        metrics, states = _summarize(traj, learn_stats, steps, stats), {}
        for c in curricula:
            states[c.name], m = c.after_rollout(state.curricula[c.name], traj["curricula"][c.name], plans[c.name],
                                                {"steps": steps, "episodes": episodes}, hyper)
            metrics.update(m)
        metrics = {k: metrics[k] for k in names}
        return TrainState(learner, env_state, key, steps, state.update + 1, episodes, states), metrics

    def run_chunk(state: TrainState, hyper: Hyper, num_updates: int, update0):
        # update0 (= state.update) is passed unbatched (in_axes=None) so the reset schedule stays a real branch.
        updates = jnp.asarray(update0, jnp.int32) + jnp.arange(num_updates, dtype=jnp.int32)
        return jax.lax.scan(lambda s, u: one_update(s, hyper, u), state, updates)

    def train(hyper: Hyper, key: jax.Array):
        return run_chunk(init(hyper, key), hyper, config.num_updates, 0)

    evaluate = _evaluation(config, env, nets, curricula)
    pin = functools.partial(pinned_precision, config)
    return Trainer(config, env, nets, pin(init), pin(run_chunk), pin(train), evaluate and pin(evaluate), curricula,
                   names)


def _evaluation(config: Config, env, nets: ppo.Networks, curricula) -> Optional[Callable]:
    """With a curriculum that evaluates on fixed goals (one with an `evaluator`): evaluate(state, hyper, goals) with
    the deterministic policy (else None)."""
    owner = next((c for c in curricula if hasattr(c, "evaluator")), None)
    if owner is None:
        return None

    def act(learner, obs):
        return ppo.deterministic_action(nets, learner.params, ppo.normalize(nets, learner, obs))

    ranged = owner.action_ranges
    evaluate = owner.evaluator(act, lambda n: Batched(ActionRange(env) if ranged else env, n))
    return lambda state, hyper, points: evaluate(state.learner, state.curricula[owner.name], hyper, points)


def _init_curricula(curricula, hyper: Hyper, key, env_state: State):
    """Each curriculum's state at the learner's birth ({name: state}), the run key and env state they leave."""
    states = {}
    for c in curricula:
        states[c.name], key, env_state = c.init(hyper, key, env_state)
    return states, key, env_state


def _strongly_typed(tree):
    """No weak-typed leaves (brax's normaliser has one): a restored checkpoint then has exactly the types of a fresh
    state and reuses the compiled program."""
    return jax.tree.map(lambda x: jnp.asarray(x).astype(jnp.asarray(x).dtype), tree)


def write_loop_inputs(env_state: State, written) -> State:
    """`env_state` with each dict of `written` merged into `info['loop']` (what the env reads as its inputs)."""
    written = [w for w in written if w]
    if not written:  # nothing to write (a plain brax env has no info['loop'] at all)
        return env_state
    loop = dict(env_state.info.get(LOOP, {}))
    for w in written:
        loop.update(w)
    return env_state.replace(info=dict(env_state.info, **{LOOP: loop}))


def metric_names(env, curricula=()) -> Tuple[str, ...]:
    """The per-update metrics of a run: the env's statistics, the learner's, the curricula's."""
    stats = tuple(s.name for s in episode_stats_of(env) if s.name != "length")
    return stats + LEARNER_METRICS + sum((tuple(c.metrics) for c in curricula), ())


def _transition(env_state: State, nxt: State, raw, log_prob, scheduled, stats, keep_final_obs: bool) -> Dict[str, Any]:
    """What the update needs of one decision: the PPO transition and the env's episode statistics."""
    truncation = nxt.info["truncation"]
    zero = jnp.zeros_like(nxt.reward)
    needed = ["nonfinite"]
    for s in stats:
        needed += [f"ep_{s.name}_num", f"ep_{s.name}_den"] if s.pooled else [f"ep_{s.name}"]
    out = dict(obs=env_state.obs, raw=raw, log_prob=log_prob, reward=nxt.reward, done=nxt.done,
               termination=nxt.done * (1.0 - truncation), metrics={k: nxt.metrics.get(k, zero) for k in needed})
    if scheduled is not None:  # envs done off the schedule (AutoReset did not reset them)
        out["missed"] = nxt.done * (1.0 - scheduled)
    if keep_final_obs:  # the critic's pass over the pre-reset next observations comes after the rollout
        out["final_obs"] = nxt.info["final_obs"]
    return out


def _summarize(traj, learn_stats, steps, stats) -> Dict[str, jax.Array]:
    """Per-update scalars: the env's statistics over the episodes finished during this update's rollout, then the
    learner's."""
    done = traj["done"]
    episodes = done.sum()
    m = traj["metrics"]
    out = {}
    for s in stats:
        if s.pooled:
            den = (m[f"ep_{s.name}_den"] * done).sum()
            out[s.name] = jnp.where(den > 0, (m[f"ep_{s.name}_num"] * done).sum() / den, jnp.nan)
        else:
            out[s.name] = jnp.where(episodes > 0, (m[f"ep_{s.name}"] * done).sum() / jnp.maximum(episodes, 1.0),
                                    jnp.nan)
    loss_ok = jnp.isfinite(learn_stats["policy_loss"]) & jnp.isfinite(learn_stats["value_loss"])
    out.update(
        episodes=episodes,
        reward_per_step=traj["reward"].mean(),
        learner_steps=steps.astype(jnp.float32),
        nonfinite_env=m["nonfinite"].sum(),
        reset_misses=traj["missed"].sum() if "missed" in traj else jnp.float32(0.0),
        nonfinite_loss=(~loss_ok).astype(jnp.float32),
        **learn_stats,
    )
    return out


@functools.lru_cache(maxsize=8)
def cached_trainer(config: Config) -> Trainer:
    """One Trainer (and so one set of compiled functions) per static config in a process."""
    return make_train(config)
