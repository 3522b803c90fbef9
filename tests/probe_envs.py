"""Probe envs that prove a PPO implementation correct (after rejax / Andy Jones' debugging probes).

Each has a known answer: the value of a constant rewarding state, the discount between two states,
the best action given the observation, and the bootstrap through a time limit.
"""

import dataclasses

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

import sra.envs as envs


class _Probe(Env):
    obs_dim = 2

    def __init__(self, config=None):
        self.config = config

    @property
    def observation_size(self):
        return self.obs_dim

    @property
    def action_size(self):
        return 1

    @property
    def backend(self):
        return "probe"

    def _state(self, obs, reward, done, truncation, info):
        info = dict(info, truncation=jnp.float32(truncation))
        return State(None, obs.astype(jnp.float32), jnp.float32(reward), jnp.float32(done), {}, info)

    def reset(self, rng):
        return self._state(self._obs(rng, 0), 0.0, 0.0, 0.0, {"rng": rng, "t": jnp.int32(0)})

    def _obs(self, rng, t):
        return jnp.array([1.0, 0.0])


class ConstantValue(_Probe):
    """One-step episodes, reward 1, terminal: V = 1."""

    def step(self, state, action):
        return self._state(state.obs, 1.0, 1.0, 0.0, state.info)


class Discount(_Probe):
    """Two states: obs (1, 0) gives 0, then obs (0, 1) gives 1 and terminates: V(s0) = gamma, V(s1) = 1."""

    def step(self, state, action):
        t = state.info["t"]
        obs = jnp.where(t == 0, jnp.array([0.0, 1.0]), jnp.array([1.0, 0.0]))
        reward = jnp.where(t == 0, 0.0, 1.0)
        info = dict(state.info, t=jnp.where(t == 0, 1, 0).astype(jnp.int32))
        return self._state(obs, reward, (t == 1).astype(jnp.float32), 0.0, info)


class BestAction(_Probe):
    """Obs is +-1 at random; reward 1 when the action's sign matches it: the policy mean follows the obs."""

    def _obs(self, rng, t):
        s = jnp.where(jax.random.bernoulli(rng), 1.0, -1.0)
        return jnp.array([s, 1.0])

    def step(self, state, action):
        rng, k = jax.random.split(state.info["rng"])
        reward = (jnp.sign(action[0]) == state.obs[0]).astype(jnp.float32)
        return self._state(self._obs(k, 0), reward, 1.0, 0.0, dict(state.info, rng=rng))


class TimeLimit(_Probe):
    """Reward 1 every step, episodes *truncated* every step: V = 1 / (1 - gamma) only if truncation
    bootstraps (a learner that treats the time limit as terminal learns V = 1)."""

    def step(self, state, action):
        return self._state(state.obs, 1.0, 1.0, 1.0, state.info)


@dataclasses.dataclass(frozen=True)
class ProbeConfig:
    def validate(self):
        return self


PROBES = {"probe_value": ConstantValue, "probe_discount": Discount, "probe_action": BestAction,
          "probe_timelimit": TimeLimit}
for _name, _cls in PROBES.items():
    envs.register(_name, _cls, ProbeConfig, {"paper": {}})
