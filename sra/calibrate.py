"""Calibration of the sequential reacher's presets: per-episode return, touches and penalty of fixed policies.

Before any learning claim, a preset's scale is checked against the original's numbers (docs/sequential_reacher.md):

- `random`: ML-Agents 0.17's untrained policy, a = clip(N(0, 1), ±3) / 3 per action dimension;
- `still`: no torque at all (standing still scores 0: the baseline a penalised learner can fall back to);
- `scripted`: reach the active target, then return to and hold the optimal (centering) position during the ISI:
  an operational-space PD controller at the hand with gravity compensation, mapped onto the four world-frame
  body torques by least squares and clipped to the action range.

`calibrate(preset, policy)` runs `envs` envs for `episodes` whole episodes with the movement penalty on from the
first decision and returns the per-episode means. `python -m sra.calibrate` prints the table for every preset.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
from typing import Callable, Dict

import jax
import jax.numpy as jnp
from mujoco import mjx

from sra import envs
from sra.envs.wrappers import wrap_for_training

POLICIES = ("random", "still", "scripted")

# The fidelity audit's measured random-policy rows (32 envs x 1000 decisions, penalty on; no carry-over, true hand):
# setting -> (return, touches, penalty) per episode.
FIDELITY_RANDOM = {
    "realtime": (0.50, 1.09, 0.32),
    "isi 833, penalty per physics step": (-0.69, 0.78, 1.27),
    "isi 4167, penalty per physics step": (-0.92, 0.50, 1.27),
}


@dataclasses.dataclass(frozen=True)
class Calibration:
    preset: str
    policy: str
    episodes: int
    ret: float
    touches: float
    penalty: float
    moved: float  # mean |Δhand| per decision

    def row(self) -> Dict[str, float]:
        return {"preset": self.preset, "policy": self.policy, "episodes": self.episodes, "return": self.ret,
                "touches": self.touches, "penalty": self.penalty, "moved": self.moved}


def _scripted(env, gain: float = 4.0, damping: float = 4.0) -> Callable:
    """The reach-and-centre controller for one env: action(state) -> [4]."""
    cfg = env.config
    m = env.mjx_model
    upper, fore, hand_site = env._upper, env._fore, env._hand
    optimal = jnp.asarray(cfg.optimal_position, jnp.float32)
    targets = jnp.asarray(cfg.targets(), jnp.float32)
    scale = cfg.torque_scale

    def act(state):
        d = state.pipeline_state
        hand = d.site_xpos[hand_site]
        in_isi = state.info["isi_left"] > 0
        goal = jnp.where(in_isi, optimal, targets[state.info["active"]])
        jacp, _ = mjx.jac(m, d, hand, fore)              # [nv, 3]: hand velocity per joint velocity
        v = jacp.T @ d.qvel
        force = gain * (goal - hand) - damping * v
        q_des = jacp @ force + d.qfrc_bias                 # generalized forces: task force + gravity/Coriolis
        _, jr_u = mjx.jac(m, d, d.xpos[upper], upper)     # [nv, 3] angular Jacobians of both bodies
        _, jr_f = mjx.jac(m, d, d.xpos[fore], fore)
        basis = jnp.concatenate([jr_u[:, :2], jr_f[:, :2]], axis=1)  # world x, y torques on each body
        tau = jnp.linalg.lstsq(basis, q_des)[0]
        return jnp.clip(tau / scale, -1.0, 1.0)

    return act


@functools.lru_cache(maxsize=None)
def _traced_fields(env_name: str) -> tuple:
    # torque_scale stays static: the scripted controller divides by the config's own value.
    return tuple(k for k in getattr(envs.make(env_name), "traced_params", ()) if k != "torque_scale")


def _static_and_traced(env_name: str, preset: str, overrides: dict):
    """The env config of (`preset`, `overrides`) split into what fixes the program (the fields that differ from the
    default preset and cannot be traced) and the values of its traced fields: every preset whose differences are
    traced fields (the reacher's three) runs in one compiled program per policy and size."""
    cfg = envs.make_config(env_name, preset, **overrides)
    base = envs.make_config(env_name)
    traced = _traced_fields(env_name)
    static = tuple(sorted((f.name, getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
                          if f.name not in traced and getattr(cfg, f.name) != getattr(base, f.name)))
    return static, {k: getattr(cfg, k) for k in traced}, cfg.episode_length


@functools.lru_cache(maxsize=None)
def _program(env_name: str, static: tuple, policy: str, num_envs: int, decisions: int):
    env = envs.make(env_name, **dict(static))
    batched = wrap_for_training(env, num_envs)
    scripted = jax.vmap(_scripted(env)) if policy == "scripted" else None

    def run(key, params):
        k_reset, key = jax.random.split(key)
        state = batched.reset(jax.random.split(k_reset, num_envs))
        if params:  # the preset's traced fields (AutoReset keeps them across episodes)
            state = jax.vmap(env.with_params, in_axes=(0, None))(state, params)

        def step(carry, _):
            state, key = carry
            key, k = jax.random.split(key)
            if policy == "random":
                action = jnp.clip(jax.random.normal(k, (num_envs, env.action_size)), -3.0, 3.0) / 3.0
            elif policy == "still":
                action = jnp.zeros((num_envs, env.action_size))
            else:
                action = scripted(state)
            state = batched.step(state, action)
            m = state.metrics
            done = state.done
            return (state, key), (done, m["ep_return"], m["ep_touches"], m["penalty"], m["displacement"])

        _, (done, ret, touches, penalty, moved) = jax.lax.scan(step, (state, key), None, length=decisions)
        n = done.sum()
        return {"episodes": n, "return": (ret * done).sum() / n, "touches": (touches * done).sum() / n,
                "penalty": penalty.sum() / n, "moved": moved.mean()}

    return env, jax.jit(run)


def calibrate(preset: str, policy: str = "random", envs_: int = 32, episodes: int = 3, seed: int = 0,
              env: str = "sequential_reacher", **overrides) -> Calibration:
    """Per-episode means of `policy` under env `preset` (+ overrides), the penalty on from the first decision
    (its coefficient is the preset's `move_penalty`), `envs_` envs x `episodes` episodes. The preset's traced
    fields are inputs of the program, so presets that differ only in those share it."""
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; valid: {', '.join(POLICIES)}")
    static, traced, length = _static_and_traced(env, preset, overrides)
    the_env, run = _program(env, static, policy, int(envs_), int(episodes) * length)
    params = the_env.encode_params(traced) if traced else {}
    out = jax.device_get(run(jax.random.PRNGKey(seed), {k: jnp.float32(v) for k, v in params.items()}))
    return Calibration(preset, policy, int(out["episodes"]), float(out["return"]), float(out["touches"]),
                       float(out["penalty"]), float(out["moved"]))


def table(presets=("paper", "unity", "realtime"), policies=POLICIES, **kw) -> list:
    return [calibrate(p, pol, **kw) for p in presets for pol in policies]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sra.calibrate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", default="paper,unity,realtime")
    ap.add_argument("--policies", default=",".join(POLICIES))
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--episodes", type=int, default=3)
    args = ap.parse_args(argv)
    print("| preset | policy | episodes | return / episode | touches / episode | penalty / episode | moved / decision |")
    print("|---|---|---|---|---|---|---|")
    for c in table(args.presets.split(","), args.policies.split(","), envs_=args.envs, episodes=args.episodes):
        print(f"| {c.preset} | {c.policy} | {c.episodes} | {c.ret:.3f} | {c.touches:.2f} | {c.penalty:.3f} | {c.moved:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
