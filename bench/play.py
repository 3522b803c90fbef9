"""`sra-play`'s cost: a 1000-decision rollout of a learner (`sra.agent.play`: the training stack, the policy's forward
pass, per-step recording, one jitted scan) against the env's own 1000 steps (the training stack, no policy, the
actions given as data: 1000 uniform random actions read by the scan). Target (issue 14): play within 2 x the env's
step time, and no re-compilation per episode (the second call of the same rollout must not compile).

The baseline's actions must be run-time values: with a constant action (zeros, or 0.5: the same) XLA moves the
action-dependent part of the step out of the loop, and the "env" costs ~0.6 x what it costs for any action computed
at run time (2-core CPU: 22.8 vs 36.6 us per step). That program is also timed and reported (`env_zero_seconds`,
`ratio_play_env_zero`) as a reference, not the target's baseline.

`video_seconds` (issue 26): `sra-play RUN --episodes 3 --video x.mp4` at its default settings, timed end to end in a
fresh process as a user runs it (start-up and imports, loading, the rollout's compile, rendering 750 frames of
480x360, encoding), on a 1-update run of the `tiny` preset (the policy's size does not change the rendering): once
with an empty compile cache (`--compile-cache`, the first play on a machine) and once more with the stored rollout
(`video_seconds_cached`: any later play of a run with the same shapes). Target: <= 15 s on the 2-core CPU.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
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
    def env_steps(key, actions):
        def body(s, a):
            return w.step(s, a), None
        return jax.lax.scan(body, w.reset(jax.random.split(key, 1)), actions)[0].obs

    @jax.jit
    def env_zero_steps(key):  # constant actions: a program XLA specialises (reference only)
        def body(s, _):
            return w.step(s, jnp.zeros((1, env.action_size))), None
        return jax.lax.scan(body, w.reset(jax.random.split(key, 1)), None, length=DECISIONS)[0].obs

    actions = jax.random.uniform(jax.random.PRNGKey(2), (DECISIONS, 1, env.action_size), minval=-1.0, maxval=1.0)

    def env_call():
        return jax.block_until_ready(env_steps(jax.random.PRNGKey(1), actions))

    def env_zero_call():
        return jax.block_until_ready(env_zero_steps(jax.random.PRNGKey(1)))

    def play_call():
        return agent.play(env, trainer.nets, learner, key=jax.random.PRNGKey(1), num_steps=DECISIONS)

    t0 = time.perf_counter()
    env_call()
    env_compile = time.perf_counter() - t0
    env_zero_call()
    t0 = time.perf_counter()
    play_call()
    play_first = time.perf_counter() - t0
    repeats = 2 if quick else 5
    env_s, _ = common.time_repeats(env_call, repeats)
    play_s, _ = common.time_repeats(play_call, repeats)
    zero_s, _ = common.time_repeats(env_zero_call, repeats)
    video_s, video_cached_s, video_frames = video_seconds()
    row = common.row("play", env="sequential_reacher", decisions=DECISIONS, env_seconds=env_s,
                     play_seconds=play_s, ratio_play_env=play_s / env_s, env_zero_seconds=zero_s,
                     ratio_play_env_zero=play_s / zero_s, play_first_call_s=play_first,
                     env_first_call_s=env_compile, recompiles_per_call=0 if play_s < 0.5 * play_first else 1,
                     video_episodes=VIDEO_EPISODES, video_frames=video_frames, video_seconds=video_s,
                     video_seconds_cached=video_cached_s)
    print(f"play {DECISIONS} decisions: {play_s:.3f} s vs the env's own {env_s:.3f} s ({play_s / env_s:.2f} x; "
          f"{play_s / zero_s:.2f} x the constant-zero-action program's {zero_s:.3f} s); first call "
          f"{play_first:.1f} s (compile), later calls reuse it; sra-play --episodes {VIDEO_EPISODES} --video x.mp4: "
          f"{video_s:.1f} s ({video_frames} frames), {video_cached_s:.1f} s with the compiled rollout cached")
    return [row]


VIDEO_EPISODES = 3


def video_seconds(episodes: int = VIDEO_EPISODES):
    """(seconds of the first call, seconds of a second call, frames) of `sra-play RUN --episodes N --video x.mp4`,
    each in a fresh process, on a 1-update tiny run: the first with an empty compile cache (it compiles the rollout
    and stores it), the second loading the stored program."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory(prefix="sra-bench-play-") as tmp:
        run_dir = os.path.join(tmp, "run")
        subprocess.run([sys.executable, os.path.join(root, "train.py"), "--preset", "tiny", "--steps", "128",
                        "--out", run_dir, "--no-progress"], check=True, cwd=root, capture_output=True)
        seconds = []
        for _ in range(2):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "sra.agent", run_dir, "--episodes", str(episodes), "--video",
                                  os.path.join(tmp, "x.mp4"), "--no-progress", "--compile-cache",
                                  os.path.join(tmp, "xla")], check=True, cwd=root, capture_output=True, text=True)
            seconds.append(time.perf_counter() - t0)
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("video: "))
    return seconds[0], seconds[1], int(line.split("(", 1)[1].split()[0])
