"""The env contract (sra/envs/base.py), checked for every registered env: a new env passes these without a test
of its own. One jitted program per env steps the training loop's stack (`wrap_for_training`: auto-reset, episode
statistics, batched; 2 learners x 2 envs under jit(vmap), as the loop runs it) with random actions for more than
two episodes, and records what the loop and the renderer read; every test below reads that one recording.
"""

import jax
import numpy as np
import pytest

from sra import agent, envs, render
from sra.envs.base import LOOP, episode_stats_of, loop_inputs_of
from sra.envs.wrappers import wrap_for_training

BATCH = 2
LEARNERS = 2
SHORT = 5
"""Decisions per episode for the test (an env's episode_length is cut to this, so auto-resets happen)."""


def short_env(name):
    env = envs.make(name)
    length = getattr(env.config, "episode_length", None)
    return envs.make(name, episode_length=SHORT) if length is not None and length > SHORT else env


@pytest.fixture(scope="module", params=envs.names())
def recorded(request):
    env = short_env(request.param)
    stack = wrap_for_training(env, BATCH)
    length = getattr(env.config, "episode_length", SHORT)
    steps = 2 * length + 1

    def run(key):
        k_reset, k_run = jax.random.split(key)
        first = stack.reset(jax.random.split(k_reset, BATCH))

        def step(s, k):
            action = jax.random.uniform(k, (BATCH, env.action_size), minval=-1.0, maxval=1.0)
            nxt = stack.step(s, action)
            out = {"obs": nxt.obs, "reward": nxt.reward, "done": nxt.done, "truncation": nxt.info["truncation"],
                   "metrics": nxt.metrics, "qpos": s.pipeline_state.qpos,
                   "scene": jax.vmap(env.render_scene)(s)}
            return nxt, out

        last, out = jax.lax.scan(step, first, jax.random.split(k_run, steps))
        return first, last, out

    # Two learners x BATCH envs under jit(vmap(...)), as the training loop runs the stack; the tests read learner 0
    # and check that the other learner's randomness differs.
    first, last, out = jax.device_get(jax.jit(jax.vmap(run))(jax.random.split(jax.random.PRNGKey(0), LEARNERS)))
    assert not np.array_equal(out["reward"][0], out["reward"][1]), request.param
    learner0 = lambda tree: jax.tree.map(lambda x: x[0], tree)  # noqa: E731
    return request.param, env, length, learner0(first), learner0(last), learner0(out)


def test_reset_and_step_shapes(recorded):
    name, env, _, first, last, out = recorded
    assert first.obs.shape == (BATCH, env.observation_size) and first.obs.dtype == np.float32, name
    assert out["obs"].shape[1:] == (BATCH, env.observation_size), name
    assert out["reward"].shape[1:] == out["done"].shape[1:] == (BATCH,), name
    assert np.isfinite(out["obs"]).all() and np.isfinite(out["reward"]).all(), name
    # The step's state has the reset's structure (lax.scan and the auto-reset's lax.cond need it).
    assert jax.tree.structure(first) == jax.tree.structure(last), name


def test_info_holds_what_the_loop_and_wrappers_read(recorded):
    name, env, _, first, _, _ = recorded
    for key in ("rng", "truncation", LOOP):
        assert key in first.info, f"{name}: info lacks {key!r}"
    declared = loop_inputs_of(env)
    for key, default in declared.items():
        got = np.asarray(first.info[LOOP][key])
        assert got.shape[1:] == np.shape(default), f"{name}: info['loop'][{key!r}] {got.shape} vs {np.shape(default)}"
    for key in getattr(env, "step_metrics", ()):
        assert key in first.metrics, f"{name}: reset lacks the declared step metric {key!r}"
        assert np.isfinite(first.metrics[key]).all(), f"{name}: {key} at reset"


def test_auto_reset_starts_a_new_episode_after_each_done(recorded):
    name, env, length, _, _, out = recorded
    done = out["done"] > 0
    ep_length = out["metrics"]["ep_length"]
    assert done.sum(axis=0).min() >= 2, f"{name}: fewer than 2 episodes ended in {len(done)} decisions"
    for b in range(BATCH):
        expected = 1.0
        for t in range(len(done)):
            assert ep_length[t, b] == expected, f"{name}: env {b} decision {t}: length {ep_length[t, b]}"
            expected = 1.0 if done[t, b] else expected + 1.0
    assert (ep_length[done] <= length).all(), name
    if env.fixed_episode_length:
        assert (ep_length[done] == env.fixed_episode_length).all(), name
    assert (done | (out["truncation"] == 0)).all(), f"{name}: a truncation without done"


def test_declared_episode_statistics_are_finite(recorded):
    name, env, _, _, _, out = recorded
    done = out["done"] > 0
    stats = [s.name for s in episode_stats_of(env)]
    assert {"return", "length"} <= set(stats), name
    for s in stats:
        values = out["metrics"][f"ep_{s}"][done]
        assert values.size and np.isfinite(values).all(), f"{name}: ep_{s} = {values}"
    # The return is the sum of the episode's rewards.
    r = out["reward"][:, 0]
    ends = np.flatnonzero(done[:, 0])
    np.testing.assert_allclose(out["metrics"]["ep_return"][ends[0], 0], r[: ends[0] + 1].sum(), rtol=1e-5,
                               atol=1e-5, err_msg=name)


def test_renders_a_frame_that_is_not_blank(gl, recorded):
    name, env, _, _, _, out = recorded
    traj = agent.Trajectory(out["qpos"][:, 0], out["reward"][:, 0], out["done"][:, 0] > 0,
                            {k: np.asarray(v)[:, 0] for k, v in out["scene"].items()}, {})
    frame = render.frames(env, traj, 64, 48, steps=[1])[0]
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8, name
    assert frame.std() > 5.0, f"{name}: a blank frame (std {frame.std():.2f})"
