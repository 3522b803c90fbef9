"""The contracts (ARCHITECTURE.md) on the smallest env: a point mass reaching goals. Shapes by `jax.eval_shape`
and chex, the env and the curricula through the trainer, a registered goal sampler, and a tiny study end to end."""

import os

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sra.envs as envs
from cli_helpers import train_main
from sra import goals as G
from sra import sweep
from sra.config import preset
from sra.envs.base import ATTEMPT_METRICS, LOOP, GoalTask, episode_stats_of
from sra.loop import cached_trainer

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


@pytest.fixture(scope="module")
def env():
    return envs.make("point_mass")


def test_env_contract_shapes(env):
    assert isinstance(env, GoalTask) and envs.is_goal_task("point_mass")
    key = jax.random.PRNGKey(0)
    s0 = jax.eval_shape(env.reset, key)
    s1 = jax.eval_shape(env.step, s0, jax.ShapeDtypeStruct((env.action_size,), jnp.float32))
    assert s0.obs.shape == (env.observation_size,) == (8,)
    assert s1.reward.shape == s1.done.shape == ()
    assert set(env.step_metrics) <= set(s1.metrics) and set(ATTEMPT_METRICS) <= set(s1.metrics)
    assert s1.metrics["goal"].shape == (env.goal_dim,) and s1.info[LOOP]["goal_pending"].shape == (2,)
    # reset and step return the same structure, shapes and dtypes (what a lax.scan carry needs).
    chex.assert_trees_all_equal_shapes_and_dtypes(s0, s1)
    assert {s.name for s in episode_stats_of(env)} == {"return", "length", "touches", "distance_to_goal"}


def test_env_physics_and_goals(env):
    s = jax.jit(env.reset)(jax.random.PRNGKey(1))
    s = env.with_goal(s, jnp.asarray([0.5, -0.25]))
    step = jax.jit(env.step)
    for _ in range(20):
        s = step(s, jnp.asarray([1.0, -1.0]))
    pos = np.asarray(env.achieved(s))
    assert pos[0] > 0.3 and pos[1] < -0.3  # pushed towards +x, -y
    np.testing.assert_array_equal(np.asarray(env.reachable(jnp.asarray([[0.9, 0.0], [1.2, 0.0]]))), [True, False])
    with pytest.raises(ValueError, match="reach must be > 0"):
        envs.make("point_mass", reach=0.0)


@pytest.mark.parametrize("env_name,goals", [("point_mass", "sagg"), ("sequential_reacher", "none")])
def test_trainer_contract_shapes(env_name, goals):
    """init and one chunk, traced only: the curricula's states and every declared metric, one scalar per update."""
    cfg, h = preset("tiny", env=env_name, goals=goals, total_steps=256)
    trainer = cached_trainer(cfg)
    state = jax.eval_shape(trainer.init, h, jax.random.PRNGKey(0))
    assert set(state.curricula) == {c.name for c in trainer.curricula}
    _, metrics = jax.eval_shape(lambda s: trainer.run_chunk(s, h, 2, 0), state)
    assert set(metrics) == set(trainer.metric_names) and len(metrics) == len(trainer.metric_names)
    assert all(m.shape == (2,) for m in metrics.values())
    names = {c.name for c in trainer.curricula}
    assert names == ({"goals"} if goals != "none" else {"penalty"})


def test_a_registered_sampler_trains():
    """ARCHITECTURE.md's "add a goal sampler": a sampler proposing only the origin, registered and trained."""
    def factory(lower, upper, targets=None, config=None, reachable=None):
        dim = np.asarray(lower).shape[0]
        return G.Sampler("origin", lambda: jnp.zeros(()), lambda key, s, n, p=None: jnp.zeros((n, dim)),
                         lambda s, g, c, p=None, valid=None: s, lambda s: {k: jnp.zeros((), jnp.int32) for k in (
                             "n_leaves", "n_splits", "capacity_hits", "points_inserted")})

    G.register_sampler("origin", factory)
    assert "origin" in G.sampler_names()
    cfg, h = preset("tiny", env="point_mass", goals="origin", total_steps=256)
    res = sweep.run(cfg, sweep.grid(h, [0]), None, progress=False)
    np.testing.assert_array_equal(res.metrics["goal_reachable_frac"], 1.0)
    with pytest.raises(ValueError, match="unknown goal sampler 'nope'.*origin"):
        preset("tiny", env="point_mass", goals="nope")


def test_tiny_study_end_to_end(tmp_path):
    out = tmp_path / "pm"
    assert train_main("--sweep", "point_mass_goals", "--seeds", "2", "--steps", "2560", "--out", str(out),
                      "--no-progress") == 0
    report = (out / "REPORT.md").read_text()
    assert "| SAGG-RIAC | 2 |" in report and "| uniform | 2 |" in report and "Welch t" in report
    m = np.load(out / "metrics.npz")
    assert m["goal_reachable_frac"].shape[0] == 4 and np.isfinite(m["competence"]).any()
    assert os.path.exists(out / "checkpoints")
