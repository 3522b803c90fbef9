"""The one training loop: rollout -> curriculum -> (goal-sampler update) -> PPO update, in one `lax.scan`.

`make_train(config)` returns a `Trainer` of pure functions:

    init(hyper, key) -> TrainState
    run_chunk(state, hyper, num_updates, update0) -> (state, metrics)   # metrics: {name: [num_updates]}
    train(hyper, key) -> (state, metrics)                      # the whole budget in one call

`jax.vmap` any of them over a leading axis of (hyper, key) to run many learners as one program; a single
run is a vmap of size one. Metrics leave the program as fixed-size per-update summaries (`METRICS`), never
per-step trajectories, so 800 learners x 6M steps need no more memory per learner than one run.

The curriculum: before every env step the env's `penalty_coef` is `hyper.penalty` once the learner's step
count (decisions summed over its envs, counted as ML-Agents did) has reached `hyper.onset`, else 0; with
`hyper.onset_gating` as ML-Agents 0.17 applied it (`penalty_coefficients`: after `min_lesson_length` finished
episodes, each env at its next episode start). `TrainState.episodes` counts the finished episodes.

Traced env fields (`hyper.env`, e.g. the reacher's ISI or hand observation): `init` writes them into every env's
`info["params"]` (`env.with_params`), where `AutoReset` keeps them, so learners of one program may run different
task variants.

Goal samplers (`config.goals` != 'none', a goal-conditioned env such as `goal_reacher`): the sampler's state
(sra.goals) lives in `TrainState.goals`, so vmapping over learners gives each its own tree. The tree is fixed
during a rollout, so the rollout draws its goals in one call at its start, one per env and decision
([rollout_length, num_envs, D], the same distribution as a draw before every step), and writes the step's row
into `info["goal_pending"]` before each env step; `AutoReset` keeps that key over a reset and the env's
`after_reset` hook makes it the new episode's goal. After the rollout the finished attempts' (goal, competence)
pairs, in time order, are compacted into a fixed buffer of num_envs × goals_per_episode × (⌈rollout_length /
episode_length⌉ + 1) entries with a validity mask (overflow is counted in `attempts_dropped`) and fed to the
sampler's masked `update` in the same jitted update as PPO. `goals='switch'` holds the three samplers of
`SWITCH_SAMPLERS` and each learner draws from the one its traced `hyper.goal_sampler` names; every learner's
outcomes also go into its own SAGG tree (for a uniform or fixed learner an observer, whose maps show where its
competence progressed).

The maturational clock (`config.maturation`, McSAGG): ψ lives in `TrainState.maturation`; before every step the
rollout writes the joint ranges r_i(ψ) (`sra.goals.joint_ranges`, shoulder rate > elbow rate) into
`info["joint_range"]`, which the `ActionRange` wrapper applies to the actions; after the rollout ψ grows with
the finished attempts' competence progress (`sra.goals.maturation_update`). `hyper.maturation` = 0 keeps the
ranges full while the clock still runs.

Scheduled resets (`config.scheduled_resets`, envs with a `fixed_episode_length` L): all of a learner's envs
start together and every episode lasts L decisions, so env steps g = u·T + i (update u, rollout step i) with
(g + 1) mod L = 0 are the only ones that end episodes. `run_chunk` takes the chunk's first update `update0`
as an unbatched argument (every learner of a program is at the same update), so the predicate is unbatched
and `AutoReset`'s `lax.cond` stays a cond under the learner vmap; without it the cond becomes a select that
runs the reset (and a select over the whole physics state) at every step. `reset_misses` counts envs done
off the schedule (only a NaN can do that; the host loop stops the run).

`goals='none'` runs exactly the program it ran before goals existed (the same keys, ops and results).
"""

from __future__ import annotations

import functools
import math
from typing import Any, Callable, Dict, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from brax.training.acme import running_statistics
from flax import struct

from sra import envs, ppo
from sra import goals as G
from sra.config import SWITCH_SAMPLERS, Config, Hyper
from sra.envs.wrappers import ActionRange, Batched, wrap_for_training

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
    "episodes", "reward_per_step", "penalty_coef", "lesson", "learner_steps", "nonfinite_env", "reset_misses",
    "policy_loss", "value_loss", "policy_entropy", "approx_kl", "clip_fraction",
    "learning_rate", "clip_eps", "entropy_coef", "nonfinite_loss",
)
GOAL_METRICS = (  # with a goal sampler
    "goal_reachable_frac",     # fraction of the goals the sampler drew this rollout within the arm's reach
    "attempt_reachable_frac",  # the same over the goals of attempts finished this rollout
    "competence",              # mean competence of the attempts finished this rollout
    "attempts",                # attempts finished this rollout (fed to the sampler)
    "attempts_dropped",        # finished attempts beyond the fixed buffer (not fed)
    "goal_leaves", "goal_splits", "goal_capacity_hits", "goal_points",  # the tree after the update (cumulative)
)
MATURATION_METRICS = (  # with the maturational clock
    "psi",                     # ψ after the update
    "competence_progress",     # the clock's CP of this update
    "range_shoulder", "range_elbow",  # joint command ranges r_i(ψ) used in this rollout
)


@struct.dataclass
class TrainState:
    learner: ppo.Learner
    env_state: State
    key: jax.Array
    learner_steps: jax.Array  # int32 scalar: decisions summed over this learner's envs
    update: jax.Array         # int32 scalar: updates done
    goals: Any = None         # the goal sampler's state (a tuple over SWITCH_SAMPLERS with goals='switch')
    maturation: Any = None    # sra.goals.MaturationState with config.maturation
    episodes: Any = None      # int32 scalar: episodes finished (the ML-Agents onset gating counts them)


class Trainer(NamedTuple):
    config: Config
    env: Any
    nets: ppo.Networks
    init: Callable
    run_chunk: Callable
    train: Callable
    evaluate: Optional[Callable] = None
    """With a goal sampler: evaluate(state, hyper, goals [G, D]) -> {'eval_error', 'eval_closest': [G]}, the
    deterministic policy's final and closest distance of `env.achieved` (the arm's hand, the walker's outcome) to
    each goal over one episode."""


def sampler_params(hyper: Hyper) -> G.SaggParams:
    return G.SaggParams(hyper.goal_p_mode1, hyper.goal_p_mode2, hyper.goal_p_mode3, hyper.goal_sigma)


def maturation_params(hyper: Hyper) -> G.MaturationParams:
    return G.MaturationParams(rates=jnp.stack([hyper.mat_rate_shoulder, hyper.mat_rate_elbow], -1),
                              r_min=hyper.mat_r_min, psi0=hyper.mat_psi0, lam=hyper.mat_lam,
                              maxinc=hyper.mat_maxinc)


def joint_range(mat: G.MaturationState, hyper: Hyper) -> jax.Array:
    """[2] command ranges (shoulder, elbow) at the clock's ψ; full where `hyper.maturation` is 0."""
    p = maturation_params(hyper)
    r = G.joint_ranges(mat.psi, p.rates, p.r_min)
    return jnp.where(hyper.maturation > 0.5, r, jnp.ones_like(r))


def check_hyper(config: Config, hyper: Hyper) -> None:
    """Host-side check of the traced goal and maturation parameters (any leading learner axis): a ValueError
    naming the value, before anything is compiled."""
    h = jax.device_get(hyper)
    a = lambda x: np.asarray(x, np.float64)  # noqa: E731
    if h.env:
        traced = tuple(getattr(cached_trainer(config).env, "traced_params", ()))
        unknown = sorted(set(h.env) - set(traced))
        if unknown:
            raise ValueError(f"Hyper.env sets {unknown}, which env {config.env!r} cannot vary per learner; "
                             f"valid: {', '.join(traced) or 'none'}")
    if np.any(a(h.min_lesson_length) < 0) or np.any(~np.isin(a(h.onset_gating), (0.0, 1.0))):
        raise ValueError(f"Hyper.onset_gating must be 0 or 1 and min_lesson_length >= 0; got "
                         f"{np.unique(a(h.onset_gating)).tolist()}, {np.unique(a(h.min_lesson_length)).tolist()}")
    if config.goals != "none":
        G.SaggParams(a(h.goal_p_mode1), a(h.goal_p_mode2), a(h.goal_p_mode3), a(h.goal_sigma))
    if config.goals == "switch":
        which = a(h.goal_sampler)
        if np.any((which != np.round(which)) | (which < 0) | (which >= len(SWITCH_SAMPLERS))):
            raise ValueError(f"Hyper.goal_sampler={which.tolist()} must index {SWITCH_SAMPLERS} (0, 1 or 2)")
    if config.maturation:
        G.MaturationParams(rates=np.stack([a(h.mat_rate_shoulder), a(h.mat_rate_elbow)], -1), r_min=a(h.mat_r_min),
                           psi0=a(h.mat_psi0), lam=a(h.mat_lam), maxinc=a(h.mat_maxinc))


def penalty_coefficients(current: jax.Array, starting: jax.Array, steps, episodes, hyper: Hyper) -> jax.Array:
    """[num_envs] movement-penalty coefficients for the next decision (the curriculum's lesson 2), from each env's
    `current` coefficient, whether it is at an episode's first decision (`starting`), the learner's step count and
    its finished episodes.

    hyper.onset_gating = 0: every env has `hyper.penalty` from learner step `hyper.onset` on. 1: as ML-Agents 0.17
    applied its curriculum: the lesson changes only once `hyper.min_lesson_length` episodes have finished (and the
    onset is reached), and each env reads the new value at its next episode start (`OnEpisodeBegin` ->
    `SetResetParameters` in the original). ML-Agents 0.17 forced that start at once (its trainer controller resets
    every env on a lesson change: `reset_env_if_ready` -> `end_trainer_episodes`); with all envs' episodes aligned,
    as here, the two coincide whenever the change falls on an episode boundary (any onset that is a multiple of
    num_envs x episode length, e.g. all the paper's)."""
    on = steps >= hyper.onset
    gated = hyper.onset_gating > 0.5
    on = on & (~gated | (episodes >= hyper.min_lesson_length))
    target = jnp.broadcast_to(jnp.where(on, hyper.penalty, 0.0).astype(jnp.float32), current.shape)
    return jnp.where(gated & ~starting, current, target)


def make_env(config: Config):
    return envs.make(config.env, config.env_preset, **config.env_kwargs())


def make_train(config: Config) -> Trainer:
    config = config.validate()
    env = make_env(config)
    goal_mode, maturation = config.goals != "none", config.maturation
    if goal_mode and not getattr(env, "goal_conditioned", False):
        raise ValueError(f"goals={config.goals!r} needs a goal-conditioned env (goal_reacher); env {config.env!r} "
                         "has no goals. Use goals='none' for it.")
    batched = wrap_for_training(env, config.num_envs, action_ranges=maturation)
    nets = ppo.make_networks(config, env.action_size)
    obs_size = env.observation_size
    num_envs, horizon = config.num_envs, config.rollout_length
    episode_length = getattr(env, "fixed_episode_length", None) if config.scheduled_resets else None
    if goal_mode:
        samplers = _make_samplers(config, env)
        goal_dim = env.goal_dim
        # At most goals_per_episode attempts per episode, and ⌈T / L⌉ + 1 episodes touch a rollout of T.
        capacity = num_envs * env.config.goals_per_episode * (math.ceil(horizon / env.config.episode_length) + 1)

    def init_goals():
        return tuple(s.init() for s in samplers) if config.goals == "switch" else samplers[0].init()

    def sample_goals(key, goal_state, n: int, hyper: Hyper) -> jax.Array:
        params = sampler_params(hyper)
        if config.goals != "switch":
            return samplers[0].sample(key, goal_state, n, params)
        draws = jnp.stack([s.sample(key, st, n, params) for s, st in zip(samplers, goal_state)])
        which = jnp.clip(jnp.round(hyper.goal_sampler).astype(jnp.int32), 0, len(samplers) - 1)
        return draws[which]

    def update_goals(goal_state, goals, comps, valid, hyper: Hyper):
        params = sampler_params(hyper)
        if config.goals != "switch":
            return samplers[0].update(goal_state, goals, comps, params, valid)
        return tuple(s.update(st, goals, comps, params, valid) for s, st in zip(samplers, goal_state))

    def goal_stats(goal_state):
        return samplers[0].stats(goal_state[0] if config.goals == "switch" else goal_state)

    def penalty_coefs(env_state: State, steps, episodes, hyper: Hyper) -> jax.Array:
        starting = env_state.info["episode"]["length"] == 0  # EpisodeStats: no decision taken in this episode
        return penalty_coefficients(env_state.info["penalty_coef"], starting, steps, episodes, hyper)

    def init(hyper: Hyper, key: jax.Array) -> TrainState:
        k_net, k_env, k_run = jax.random.split(key, 3)
        learner = ppo.init_learner(nets, k_net, obs_size)
        env_state = batched.reset(jax.random.split(k_env, num_envs))
        if hyper.env:  # this learner's values of the env's traced fields (AutoReset keeps them)
            env_state = jax.vmap(env.with_params, in_axes=(0, None))(env_state, hyper.env)
        state = TrainState(learner, env_state, k_run, jnp.int32(0), jnp.int32(0), episodes=jnp.int32(0))
        if goal_mode:
            k_run, k_goal = jax.random.split(k_run)
            goal_state = init_goals()
            # The first episodes' goals come from the sampler too (an empty tree draws uniformly).
            first = sample_goals(k_goal, goal_state, num_envs, hyper)
            env_state = batched.after_reset(env_state.replace(info=dict(env_state.info, goal_pending=first)))
            mat = G.maturation_init(maturation_params(hyper), config.maturation_window) if maturation else None
            state = TrainState(learner, env_state, k_run, jnp.int32(0), jnp.int32(0), goal_state, mat, jnp.int32(0))
        # No weak-typed leaves (brax's normaliser has one): a restored checkpoint then has exactly the
        # types of a fresh state and reuses the compiled program.
        return jax.tree.map(lambda x: jnp.asarray(x).astype(jnp.asarray(x).dtype), state)

    def rollout(learner: ppo.Learner, env_state: State, key, steps, episodes, hyper: Hyper, update, goal_state=None,
                mat=None):
        pending = ranges = None
        if goal_mode:
            key, k_goal = jax.random.split(key)
            pending = sample_goals(k_goal, goal_state, horizon * num_envs, hyper).reshape(horizon, num_envs, -1)
        if maturation:
            ranges = jnp.broadcast_to(joint_range(mat, hyper), (num_envs, 2))

        def step(carry, xs):
            env_state, key, steps, episodes = carry
            i, pending_t = xs
            key, k_act = jax.random.split(key)
            written = {"penalty_coef": penalty_coefs(env_state, steps, episodes, hyper)}
            if goal_mode:
                written["goal_pending"] = pending_t
            if maturation:
                written["joint_range"] = ranges
            env_state = env_state.replace(info=dict(env_state.info, **written))
            norm_obs = ppo.normalize(nets, learner, env_state.obs)
            raw, action, log_prob = ppo.sample_action(nets, learner.params, norm_obs, k_act)
            scheduled = None
            if episode_length is not None:  # unbatched: from the update and step counters alone
                scheduled = (update * horizon + i + 1) % episode_length == 0
            nxt = batched.step(env_state, action, scheduled)
            truncation = nxt.info["truncation"]
            termination = nxt.done * (1.0 - truncation)
            out = dict(obs=env_state.obs, raw=raw, log_prob=log_prob,
                       reward=nxt.reward, done=nxt.done, termination=termination,
                       metrics={k: nxt.metrics.get(k, jnp.zeros_like(nxt.reward)) for k in _NEEDED_ENV_METRICS})
            if scheduled is not None:  # envs done off the schedule (AutoReset did not reset them)
                out["missed"] = nxt.done * (1.0 - scheduled)
            # The value of the observation the action led to, before any auto-reset, bootstraps truncations.
            if config.values_after_rollout:
                out["final_obs"] = nxt.info["final_obs"]
            else:
                out["value"] = ppo.value(nets, learner.params, norm_obs)
                out["next_value"] = ppo.value(nets, learner.params,
                                              ppo.normalize(nets, learner, nxt.info["final_obs"]))
            if goal_mode:
                out["attempt"] = {k: nxt.metrics[k] for k in ("goal", "competence", "attempt_done", "reachable")}
            out["penalty_coef"] = written["penalty_coef"]
            episodes = episodes + nxt.done.sum().astype(jnp.int32)
            return (nxt, key, steps + num_envs, episodes), out

        xs = (jnp.arange(horizon, dtype=jnp.int32), pending)
        (env_state, key, steps, episodes), traj = jax.lax.scan(step, (env_state, key, steps, episodes), xs,
                                                               length=horizon)
        if config.values_after_rollout:  # [T, B] each, one batched pass per critic input
            traj["value"] = ppo.value(nets, learner.params, ppo.normalize(nets, learner, traj["obs"]))
            traj["next_value"] = ppo.value(nets, learner.params, ppo.normalize(nets, learner, traj.pop("final_obs")))
        if goal_mode:
            traj["pending"] = pending
        if maturation:
            traj["ranges"] = ranges[0]
        return env_state, key, steps, episodes, traj

    def learn_goals(state: TrainState, traj, hyper: Hyper):
        """Feed the rollout's finished attempts to the sampler (and the clock); returns (goals, maturation,
        metrics)."""
        att = traj["attempt"]
        g = att["goal"].reshape(-1, goal_dim)  # [T * B, D], time-major: the buffer keeps time order
        c = att["competence"].reshape(-1)
        done = att["attempt_done"].reshape(-1) > 0
        n = done.sum()
        slot = jnp.where(done, jnp.cumsum(done) - 1, capacity)  # beyond the buffer: dropped
        buf_g = jnp.zeros((capacity, goal_dim), g.dtype).at[slot].set(g, mode="drop")
        buf_c = jnp.zeros((capacity,), c.dtype).at[slot].set(c, mode="drop")
        valid = jnp.arange(capacity) < n
        goal_state = update_goals(state.goals, buf_g, buf_c, valid, hyper)
        per_attempt = lambda x: jnp.where(n > 0, (x * done).sum() / jnp.maximum(n, 1), jnp.nan)  # noqa: E731
        st = goal_stats(goal_state)
        metrics = {
            "goal_reachable_frac": env.reachable(traj["pending"]).mean(),
            "attempt_reachable_frac": per_attempt(att["reachable"].reshape(-1)),
            "competence": per_attempt(c),
            "attempts": n,
            "attempts_dropped": jnp.maximum(n - capacity, 0),
            "goal_leaves": st["n_leaves"], "goal_splits": st["n_splits"],
            "goal_capacity_hits": st["capacity_hits"], "goal_points": st["points_inserted"],
        }
        mat = state.maturation
        if maturation:
            mat = G.maturation_update(mat, buf_c, maturation_params(hyper), valid)
            metrics.update(psi=mat.psi, competence_progress=mat.progress, range_shoulder=traj["ranges"][0],
                           range_elbow=traj["ranges"][1])
        return goal_state, mat, {k: jnp.asarray(v, jnp.float32) for k, v in metrics.items()}

    def one_update(state: TrainState, hyper: Hyper, update):
        learner = state.learner
        key, k_roll, k_upd = jax.random.split(state.key, 3)
        env_state, _, steps, episodes, traj = rollout(learner, state.env_state, k_roll, state.learner_steps,
                                                      state.episodes, hyper, update, state.goals, state.maturation)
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
        if not goal_mode:
            return TrainState(learner, env_state, key, steps, state.update + 1, episodes=episodes), metrics
        goal_state, mat, goal_metrics = learn_goals(state, traj, hyper)
        metrics.update(goal_metrics)
        return TrainState(learner, env_state, key, steps, state.update + 1, goal_state, mat, episodes), metrics

    def run_chunk(state: TrainState, hyper: Hyper, num_updates: int, update0):
        """`num_updates` (static) updates from update `update0`: an int32 scalar equal to `state.update`, passed
        unbatched (`in_axes=None` under the learner vmap) so the reset schedule stays a real branch."""
        updates = jnp.asarray(update0, jnp.int32) + jnp.arange(num_updates, dtype=jnp.int32)
        return jax.lax.scan(lambda s, u: one_update(s, hyper, u), state, updates)

    def train(hyper: Hyper, key: jax.Array):
        return run_chunk(init(hyper, key), hyper, config.num_updates, 0)

    def evaluate(state: TrainState, hyper: Hyper, goals: jax.Array) -> Dict[str, jax.Array]:
        n = goals.shape[0]
        ev = Batched(ActionRange(env) if maturation else env, n)
        s = ev.reset(jax.random.split(jax.random.PRNGKey(0), n))  # the arm starts at rest whatever the key
        s = jax.vmap(env.with_goal)(s, goals)
        written = {"goal_pending": goals}  # a touch that retargets keeps the same goal
        if maturation:
            written["joint_range"] = jnp.broadcast_to(joint_range(state.maturation, hyper), (n, 2))
        learner = state.learner

        def body(carry, _):
            s, best = carry
            s = s.replace(info=dict(s.info, **written))
            action = ppo.deterministic_action(nets, learner.params, ppo.normalize(nets, learner, s.obs))
            s = ev.step(s, action)
            return (s, jnp.minimum(best, jnp.linalg.norm(env.achieved(s) - goals, axis=-1))), None

        start = jnp.linalg.norm(env.achieved(s) - goals, axis=-1)
        (s, best), _ = jax.lax.scan(body, (s, start), None, length=env.config.episode_length)
        return {"eval_error": jnp.linalg.norm(env.achieved(s) - goals, axis=-1), "eval_closest": best}

    return Trainer(config, env, nets, init, run_chunk, train, evaluate if goal_mode else None)


def _make_samplers(config: Config, env) -> list:
    tree = G.SaggConfig(dim=env.goal_dim, max_leaves=config.goal_max_leaves, g_max=config.goal_g_max,
                        zeta=config.goal_zeta, n_candidates=config.goal_candidates,
                        competence=env.config.competence)
    kinds = SWITCH_SAMPLERS if config.goals == "switch" else (config.goals,)
    return [G.make_sampler(k, env.goal_lower, env.goal_upper, env.fixed_targets(), tree) for k in kinds]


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
    # Lesson 2's share of the envs: with the ML-Agents gating, those whose last decision carried the penalty.
    gated_share = (traj["penalty_coef"][-1] > 0).mean()
    lesson = jnp.where((hyper.onset_gating > 0.5) & (hyper.penalty > 0), gated_share,
                       (steps >= hyper.onset).astype(jnp.float32))
    loss_ok = jnp.isfinite(stats["policy_loss"]) & jnp.isfinite(stats["value_loss"])
    out.update(
        episodes=episodes,
        reward_per_step=traj["reward"].mean(),
        penalty_coef=lesson * hyper.penalty,
        lesson=lesson + 1.0,
        learner_steps=steps.astype(jnp.float32),
        nonfinite_env=m["nonfinite"].sum(),
        reset_misses=traj["missed"].sum() if "missed" in traj else jnp.float32(0.0),
        nonfinite_loss=(~loss_ok).astype(jnp.float32),
        **stats,
    )
    return {k: out[k] for k in METRICS}


@functools.lru_cache(maxsize=8)
def cached_trainer(config: Config) -> Trainer:
    """One Trainer (and so one set of compiled functions) per static config in a process."""
    return make_train(config)
