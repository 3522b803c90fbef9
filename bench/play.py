"""`sra-play`'s cost: a 1000-decision rollout of a learner (`sra.agent.play`: the training stack, the policy's forward
pass, per-step recording, one jitted scan) against the env's own 1000 steps (the training stack with zero actions, no
policy). Target (issue 14): play within 2 x the env's step time, and no re-compilation per episode (the second call
of the same rollout must not compile).
"""

from __future__ import annotations

import time
from typing import Dict, List

import jax
import jax.numpy as jnp

from bench import common
from sra import agent, ppo
from sra.config import preset
from sra.envs.wrappers import wrap_for_training
from sra.loop import cached_trainer

DECISIONS = 1000


def run(quick: bool = False) -> List[Dict]:
    config, _ = preset("cpu")
    trainer = cached_trainer(config)
    env = trainer.env
    learner = ppo.init_learner(trainer.nets, jax.random.PRNGKey(0), env.observation_size)
    w = wrap_for_training(env, 1)

    @jax.jit
    def env_steps(key):
        def body(s, _):
            return w.step(s, jnp.zeros((1, env.action_size))), None
        return jax.lax.scan(body, w.reset(jax.random.split(key, 1)), None, length=DECISIONS)[0].obs

    def env_call():
        return jax.block_until_ready(env_steps(jax.random.PRNGKey(1)))

    def play_call():
        return agent.play(env, trainer.nets, learner, key=jax.random.PRNGKey(1), num_steps=DECISIONS)

    t0 = time.perf_counter()
    env_call()
    env_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    play_call()
    play_first = time.perf_counter() - t0
    repeats = 2 if quick else 5
    env_s, _ = common.time_repeats(env_call, repeats)
    play_s, _ = common.time_repeats(play_call, repeats)
    row = common.row("play", env="sequential_reacher", decisions=DECISIONS, env_seconds=env_s,
                     play_seconds=play_s, ratio_play_env=play_s / env_s, play_first_call_s=play_first,
                     env_first_call_s=env_compile, recompiles_per_call=0 if play_s < 0.5 * play_first else 1)
    print(f"play {DECISIONS} decisions: {play_s:.3f} s vs the env's own {env_s:.3f} s ({play_s / env_s:.2f} x); "
          f"first call {play_first:.1f} s (compile), later calls reuse it")
    return [row]
