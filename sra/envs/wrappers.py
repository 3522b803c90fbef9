"""Wrappers that turn a single-episode env into what a training loop steps.

`EpisodeStats` (per env) sums the per-decision signals the env declares (`episode_stats`, sra.envs.base) over each
episode, kept in `info["episode"]`, and reports the per-episode values in `metrics` as `ep_<name>` (plus
`ep_<name>_num` / `ep_<name>_den` for pooled statistics); on the decision that ends an episode they are the whole
episode's values. `AutoReset` (batched) restarts finished envs with a fresh `reset(rng)`, so every episode draws new
randomness (a new target sequence, a new goal); brax's and Playground's auto-resets restore a cached first state and
would replay the first episode's draws forever. `Batched` vmaps an env over a leading axis of envs.

Stack for training: `AutoReset(Batched(EpisodeStats(env)))` — see `wrap_for_training`.
"""

from __future__ import annotations

from typing import Optional, Sequence

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

from sra.envs.base import LOOP, episode_stats_of, signals_of


class EpisodeStats(Wrapper):
    """Accumulates the env's declared per-episode statistics (use under `Batched`)."""

    def __init__(self, env: Env):
        super().__init__(env)
        self.stats = episode_stats_of(env)
        self.signals = signals_of(self.stats)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        acc = {k: jnp.float32(0.0) for k in self.signals}
        info = dict(state.info, episode=acc)
        metrics = dict(state.metrics, **self._episode_metrics(acc))
        return state.replace(info=info, metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        acc = state.info["episode"]
        state = self.env.step(state, action)
        m = state.metrics
        zero = jnp.zeros_like(state.reward)
        step = {"reward": state.reward, "length": jnp.ones_like(state.reward)}
        acc = {k: acc[k] + step.get(k, m.get(k, zero)) for k in acc}
        info = dict(state.info, episode=acc)
        return state.replace(info=info, metrics=dict(m, **self._episode_metrics(acc)))

    def _episode_metrics(self, acc: dict) -> dict:
        out = {}
        for s in self.stats:
            if s.per is None:
                out[f"ep_{s.name}"] = acc[s.total]
            else:
                out[f"ep_{s.name}"] = acc[s.total] / jnp.maximum(acc[s.per], 1.0)
            if s.pooled:
                out[f"ep_{s.name}_num"] = acc[s.total]
                out[f"ep_{s.name}_den"] = acc[s.per]
        return out


class Batched(Wrapper):
    """vmaps `reset` over a [num_envs, 2] key array (or splits one key) and `step` over the batch."""

    def __init__(self, env: Env, num_envs: int):
        super().__init__(env)
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)

    def reset(self, rng: jax.Array) -> State:
        if rng.ndim == 1:
            rng = jax.random.split(rng, self.num_envs)
        return jax.vmap(self.env.reset)(rng)

    def step(self, state: State, action: jax.Array) -> State:
        return jax.vmap(self.env.step)(state, action)


class BatchOfOne(Batched):
    """`Batched` for one env, without `vmap`: the env is traced as it is and its leaves get a leading axis of 1.
    The same computation as `Batched(env, 1)` (sra-play's rollouts: bit for bit the same trajectories), traced in
    about 60 % of the time, which is what a first `sra-play` waits for."""

    def __init__(self, env: Env):
        super().__init__(env, 1)

    def reset(self, rng: jax.Array) -> State:
        return _lead(self.env.reset(jax.random.split(rng, 1)[0] if rng.ndim == 1 else rng[0]))  # as Batched does

    def step(self, state: State, action: jax.Array) -> State:
        return _lead(self.env.step(*jax.tree.map(lambda x: x[0], (state, action))))


def _lead(tree):
    return jax.tree.map(lambda x: x[None], tree)


KEEP = (LOOP, "truncation")
"""Info keys that `AutoReset` carries over a reset by default (absent keys are skipped): the sub-dict the training
loop writes, whole, and whether the finishing step hit the time limit."""


class AutoReset(Wrapper):
    """Restarts finished envs of a batch with a fresh `reset`, drawing new episode randomness.

    The returned state of a finished env carries the reset's physics, observation and info, and the
    finishing step's reward, done and metrics (so `ep_*` metrics there are the finished episode's).
    Info keys in `keep` survive the reset: `info["loop"]`, everything the training loop writes (the curricula's
    `penalty_coef`, a goal sampler's `goal_pending`, which the env's `after_reset` hook then makes the new episode's
    goal, the maturational clock's `joint_range`, the env's traced `params`); and `truncation`, which says whether
    the finishing step hit the time limit (a learner bootstraps there instead of stopping).
    An env with a `carry_over(prev, fresh)` method then says what of the finished episode runs on into the new one
    (the reacher's ISI in progress).
    `info["final_obs"]` is the observation the step produced before any reset, so a learner can bootstrap
    the value of a truncated episode from its real last state.
    When no env of the batch is done, a `lax.cond` skips the reset entirely. Under an outer vmap over
    learners a predicate computed from the (batched) `done` turns that cond into a select, which runs the
    reset and a select over the whole physics state at every step; `step(..., scheduled=pred)` with an
    unbatched predicate (the training loop's schedule for envs of fixed episode length) keeps it a cond.
    """

    def __init__(self, env: Env, keep: Sequence[str] = KEEP):
        super().__init__(env)
        self.keep = tuple(keep)
        # A goal-conditioned env starts a reset episode at the kept `goal_pending` through this hook.
        hook = getattr(self.env.unwrapped, "after_reset", None)
        self._after_reset = None if hook is None else jax.vmap(hook)
        # An env whose episodes share state across a reset (the reacher's ISI carry-over) says what carries.
        carry = getattr(self.env.unwrapped, "carry_over", None)
        self._carry_over = None if carry is None else jax.vmap(carry)

    def after_reset(self, state: State) -> State:
        """Apply the env's `after_reset` hook (if it has one) to every env of the batch: e.g. start every
        episode at `info['goal_pending']`."""
        return state if self._after_reset is None else self._after_reset(state)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        return state.replace(info=dict(state.info, final_obs=state.obs))

    def step(self, state: State, action: jax.Array, scheduled: Optional[jax.Array] = None) -> State:
        """scheduled: None = reset when any env is done; else a bool scalar saying that envs may be done at
        this step (only done envs are reset, and only when it is True: a done env outside the schedule is not
        reset, so the caller must check that `done` implies `scheduled`)."""
        state = self.env.step(state, action)
        state = state.replace(info=dict(state.info, final_obs=state.obs))

        def reset_done(state: State) -> State:
            keys = jax.vmap(lambda k: jax.random.split(k)[1])(state.info["rng"])
            fresh = self.env.reset(keys)
            fresh_info = dict(fresh.info, final_obs=state.obs)
            fresh_info.update({k: state.info[k] for k in self.keep if k in state.info})
            fresh = self.after_reset(fresh.replace(info=fresh_info))
            if self._carry_over is not None:
                fresh = self._carry_over(state, fresh)
            fresh_info = fresh.info
            done = state.done.astype(bool)

            def pick(new, old):
                return jnp.where(done.reshape(done.shape + (1,) * (old.ndim - done.ndim)), new, old)

            return state.replace(
                pipeline_state=jax.tree.map(pick, fresh.pipeline_state, state.pipeline_state),
                obs=pick(fresh.obs, state.obs),
                info=jax.tree.map(pick, fresh_info, state.info))

        pred = jnp.any(state.done > 0) if scheduled is None else scheduled
        return jax.lax.cond(pred, reset_done, lambda s: s, state)


def wrap_for_training(env: Env, num_envs: int, action_ranges: bool = False, unbatched_one: bool = False) -> Env:
    """The stack the training loop steps: `AutoReset(Batched(EpisodeStats(env), num_envs))`, with
    `ActionRange` innermost when `action_ranges` (the maturational clock). unbatched_one: where num_envs is 1, that
    one env as `BatchOfOne` (no vmap: faster to trace; sra-play's rollouts); with more envs it changes nothing."""
    if action_ranges:
        env = ActionRange(env)
    if unbatched_one and int(num_envs) == 1:
        return AutoReset(BatchOfOne(EpisodeStats(env)))
    return AutoReset(Batched(EpisodeStats(env), num_envs))


class ActionRange(Wrapper):
    """Limits each joint's command range (McSAGG's maturational constraint): a_d ← clip(a_d, −r_j, r_j) for
    every action dimension d of joint j, with r = `info["loop"]["joint_range"]` [J] (1.0 = the full range).

    The env declares which joint each action dimension drives in `action_joints` (the reacher: (0, 0, 1, 1),
    shoulder then elbow). `reset` opens every joint fully; the training loop writes r_j(ψ) before every step
    (`sra.goals.joint_ranges`) and `AutoReset` keeps it across resets."""

    def __init__(self, env: Env):
        super().__init__(env)
        joints = getattr(env.unwrapped, "action_joints", None)
        if joints is None:
            raise ValueError(f"{type(env.unwrapped).__name__} declares no `action_joints` (the joint each action "
                             "dimension drives), which the maturational action range needs")
        self.action_joints = tuple(int(j) for j in joints)
        self.num_joints = max(self.action_joints) + 1
        self._index = jnp.asarray(self.action_joints, jnp.int32)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        loop = dict(state.info.get(LOOP, {}), joint_range=jnp.ones((self.num_joints,), jnp.float32))
        return state.replace(info=dict(state.info, **{LOOP: loop}))

    def step(self, state: State, action: jax.Array) -> State:
        r = state.info[LOOP]["joint_range"][..., self._index]
        return self.env.step(state, jnp.clip(action, -r, r))
