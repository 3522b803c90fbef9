"""The quadruped: both envs' physics and contracts, and the goal evaluation on the primitive walker's outcome.

Compiles: one vmapped reset/step pair per env (B envs each). An MJX step of this model takes ~10 s to compile on
CPU, so every test of an env shares its fixture's pair. Training runs of both envs are checked elsewhere, on runs
those modules make anyway: the joint walker through falls and time limits in test_golden, the primitive walker's
goal bookkeeping through `train.py` in test_sagg_walker."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sra.envs as envs
from sra import goals as G
from sra.envs.base import LOOP
from sra.config import preset
from sra.envs.walker import heading, wrap_angle

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

B = 4
EPISODE = 20
# Primitives found by hill-climbing the outcome (rounded to one decimal): a forward gait (d ≈ +0.85 m) and a
# left turn on the spot (Δψ ≈ +1.9 rad).
FORWARD = [0.4, -0.4, -0.6, 0.4, 0.8, -0.6, -0.2, 0.3, 0.9, 0.9, 0.9, 0.8, -0.8, 0.3, 1.0, -0.3,
           -0.9, 0.9, -0.8, 0.2, -0.4, 0.4, -0.3, 0.2]
TURN = [-0.4, -0.5, -0.1, -1.0, 0.5, -0.4, -0.7, -0.3, -1.0, 1.0, -1.0, -0.4, 0.8, -0.5, -1.0, 1.0,
        0.3, 0.6, -1.0, -0.1, 0.2, 0.7, 0.2, 0.5]


@pytest.fixture(scope="module")
def walker():
    env = envs.make("walker", episode_length=EPISODE)
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="module")
def prim():
    env = envs.make("walker_primitives", episode_length=2)
    return env, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="module")
def gait_step(prim):
    """(state before, state after) one period of [zero action, zero amplitude with other phases, FORWARD, TURN]."""
    env, reset, step = prim
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), B))
    phases_only = np.zeros(24, np.float32)
    phases_only[16:] = np.linspace(-1, 1, 8)
    actions = jnp.asarray(np.stack([np.zeros(24), phases_only, FORWARD, TURN]), jnp.float32)
    return s0, step(s0, actions), actions


def _keys(seed=0):
    return jax.random.split(jax.random.PRNGKey(seed), B)


def _same_structure(a, b):
    sig = lambda s: jax.tree.leaves(jax.tree.map(lambda x: (x.shape, x.dtype), s))  # noqa: E731
    assert sig(a) == sig(b)


def _with_nan_qvel(state, i):
    data = state.pipeline_state
    return state.replace(pipeline_state=data.replace(qvel=data.qvel.at[i, 0].set(jnp.nan)))


# ---------------------------------------------------------------------------------------------- walker
def test_walker_shapes_and_reward_by_hand(walker):
    env, reset, step = walker
    s0 = reset(_keys())
    action = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (B, 8)), jnp.float32)
    s1 = step(s0, action)
    assert env.observation_size == 28 and env.action_size == 8
    assert s0.obs.shape == s1.obs.shape == (B, 28) and s1.obs.dtype == jnp.float32
    _same_structure(s0, s1)  # a changed shape or dtype would break the training loop's scan
    # Reset noise: every env starts in a different posture, all inside the joint ranges.
    q = np.asarray(s0.pipeline_state.qpos[:, 7:])
    assert not np.allclose(q[0], q[1])
    assert np.all(q >= env.mj_model.jnt_range[1:, 0]) and np.all(q <= env.mj_model.jnt_range[1:, 1])
    # Reward = x velocity + alive - control cost, from the torso before and after.
    cfg = env.config
    dx = np.asarray(env.torso_position(s1)[:, 0] - env.torso_position(s0)[:, 0])
    expect = cfg.forward_reward_weight * dx / env.dt + cfg.healthy_reward - cfg.ctrl_cost_weight * np.sum(
        np.asarray(action) ** 2, axis=1)
    np.testing.assert_allclose(s1.reward, expect, rtol=1e-4, atol=1e-5)
    # The targets were applied: each servo's ctrl is its joint's centre + action x half range.
    lo, hi = env.mj_model.jnt_range[1:].T
    np.testing.assert_allclose(s1.pipeline_state.ctrl, (lo + hi) / 2 + np.asarray(action) * (hi - lo) / 2, rtol=1e-6)
    # Observation: height, and the up axis in the torso frame (unit length, ~vertical when standing).
    np.testing.assert_allclose(s1.obs[:, 0], env.torso_position(s1)[:, 2], rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(s1.obs[:, 1:4], axis=1), 1.0, rtol=1e-5)


def test_walker_stands_still_under_zero_action_until_truncation(walker):
    env, reset, step = walker
    s = s0 = reset(_keys(1))
    for t in range(EPISODE):
        s = step(s, jnp.zeros((B, 8)))
        if t < EPISODE - 1:
            assert not np.any(np.asarray(s.done)), t
    assert np.all(np.asarray(s.done) == 1) and np.all(np.asarray(s.info["truncation"]) == 1)
    assert np.all(np.asarray(s.metrics["fallen"]) == 0)
    z = np.asarray(env.torso_position(s)[:, 2])
    assert np.all(z > 0.4)
    moved = np.linalg.norm(np.asarray(env.torso_position(s)[:, :2] - env.torso_position(s0)[:, :2]), axis=1)
    assert np.all(moved < 0.05)


def test_walker_flipped_terminates_and_nan_is_reported(walker):
    env, reset, step = walker
    s = reset(_keys(2))
    data = s.pipeline_state
    # env 0 upside down (180° about x) at the floor: a fall, which terminates (no truncation).
    flipped = jnp.asarray([0.0, 0.0, 0.3, 0.0, 1.0, 0.0, 0.0], jnp.float32)
    s = s.replace(pipeline_state=data.replace(qpos=data.qpos.at[0, :7].set(flipped)))
    s = _with_nan_qvel(s, 1)
    out = step(s, jnp.zeros((B, 8)))
    m = jax.device_get(out.metrics)
    np.testing.assert_array_equal(m["fallen"], [1, 0, 0, 0])
    np.testing.assert_array_equal(m["nonfinite"], [0, 1, 0, 0])
    np.testing.assert_array_equal(out.done, [1, 1, 0, 0])
    np.testing.assert_array_equal(out.info["truncation"], [0, 0, 0, 0])
    assert out.reward[0] == pytest.approx(float(m["forward_velocity"][0] - m["ctrl_cost"][0]))  # no alive bonus
    # The NaN reaches neither the reward, nor the observation, nor any metric.
    assert np.all(np.isfinite(out.reward)) and np.all(np.isfinite(out.obs))
    assert np.all(np.asarray(out.obs[1]) == 0) and float(out.reward[1]) == 0.0
    assert all(np.all(np.isfinite(v)) for v in m.values())
    assert not np.all(np.isfinite(np.asarray(out.pipeline_state.qpos[1])))  # the physics really went NaN


# ---------------------------------------------------------------------------------------------- primitives
def test_primitive_shapes_and_layout(prim, gait_step):
    env, reset, step = prim
    s0, s1, actions = gait_step
    assert env.observation_size == 28 and env.action_size == 24 and env.goal_dim == 2
    assert s0.obs.shape == s1.obs.shape == (B, 28)
    _same_structure(s0, s1)
    np.testing.assert_allclose(s0.obs[:, 26:28], s0.info["goal"])
    lo, hi = env.goal_lower, env.goal_upper
    assert np.all((np.asarray(s0.info["goal"]) >= lo) & (np.asarray(s0.info["goal"]) <= hi))
    # The rest posture is deterministic: every env starts from the same physics state.
    np.testing.assert_array_equal(s0.pipeline_state.qpos[0], s0.pipeline_state.qpos[3])
    # Targets: zero action -> the joints' centres; a period of the primitive with the joints' ranges respected.
    q = np.asarray(env.primitive_targets(jnp.asarray(FORWARD)))
    assert q.shape == (env.config.period_substeps, 8) == (100, 8)
    jr = env.mj_model.jnt_range[1:]
    assert np.all(q >= jr[:, 0] - 1e-6) and np.all(q <= jr[:, 1] + 1e-6)
    np.testing.assert_allclose(env.primitive_targets(jnp.zeros(24)), np.broadcast_to(jr.mean(1), (100, 8)), atol=1e-6)
    assert env.dt == pytest.approx(1.0)


def test_outcome_is_the_torso_displacement_and_heading_change(prim, gait_step):
    env, _, _ = prim
    s0, s1, _ = gait_step
    torso = env._torso
    xmat0, xmat1 = np.asarray(s0.pipeline_state.xmat[:, torso]), np.asarray(s1.pipeline_state.xmat[:, torso])
    psi0 = np.arctan2(xmat0[:, 1, 0], xmat0[:, 0, 0])
    psi1 = np.arctan2(xmat1[:, 1, 0], xmat1[:, 0, 0])
    move = np.asarray(env.torso_position(s1)[:, :2] - env.torso_position(s0)[:, :2])
    forward = move[:, 0] * np.cos(psi0) + move[:, 1] * np.sin(psi0)
    turn = (psi1 - psi0 + np.pi) % (2 * np.pi) - np.pi  # every turn here is below π, so the wrap is exact
    outcome = np.asarray(s1.metrics["outcome"])
    np.testing.assert_allclose(outcome[:, 0], forward, atol=1e-4)
    np.testing.assert_allclose(outcome[:, 1], turn, atol=1e-4)
    np.testing.assert_allclose(s1.info["outcome"], outcome)
    np.testing.assert_allclose(s1.metrics["displacement"], np.linalg.norm(move, axis=1), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(heading(jnp.asarray(xmat0[0])), psi0[0], atol=1e-6)
    assert float(wrap_angle(jnp.float32(3 * np.pi / 2))) == pytest.approx(-np.pi / 2)


def test_zero_amplitude_stays_and_a_gait_walks(prim, gait_step):
    env, _, _ = prim
    _, s1, _ = gait_step
    out = np.asarray(s1.metrics["outcome"])
    assert np.all(np.abs(out[:2]) < 0.01), out[:2]  # zero amplitude: the phases do nothing
    np.testing.assert_allclose(out[0], out[1], atol=1e-6)
    assert out[2, 0] > 0.6 and abs(out[2, 1]) < 0.7, out[2]  # the gait walks forward
    assert out[3, 1] > 1.2 and abs(out[3, 0]) < 0.3, out[3]  # the turn turns
    assert np.all(np.asarray(s1.metrics["fallen"]) == 0)
    # Both lie inside the documented reachable ellipse; the fixed targets too; Y's corners do not.
    assert np.all(np.asarray(env.reachable(jnp.asarray(out))))
    assert np.all(np.asarray(env.reachable(jnp.asarray(env.fixed_targets()))))
    assert not np.any(np.asarray(env.reachable(jnp.asarray([env.goal_lower, env.goal_upper]))))
    goals = np.asarray(jax.vmap(env.uniform_goal)(jax.random.split(jax.random.PRNGKey(5), 4000)))
    assert np.all((goals >= env.goal_lower) & (goals <= env.goal_upper))
    assert 0.21 < np.mean(np.asarray(env.reachable(jnp.asarray(goals)))) < 0.29  # π·1·2 / (4·2π) = 25%


def test_competence_zero_on_the_outcome_negative_elsewhere(prim, gait_step):
    env, _, step = prim
    s0, s1, actions = gait_step
    outcome = np.asarray(s1.metrics["outcome"])
    # Replay the same primitives from the same start, aiming envs 2, 3 at their own outcomes.
    goals = np.asarray(s0.info["goal"]).copy()
    goals[:2] = [[0.5, 0.5], [1.0, -1.0]]
    goals[2:] = outcome[2:]
    s = jax.jit(jax.vmap(env.with_goal))(s0, jnp.asarray(goals))
    np.testing.assert_allclose(s.obs[:, 26:28], goals)
    r = step(s, actions)
    m = jax.device_get(r.metrics)
    np.testing.assert_allclose(m["outcome"], outcome)  # deterministic
    assert np.all(m["competence"][2:] == 0.0) and np.all(m["touched"][2:] == 1) and np.all(m["dist"][2:] == 0)
    assert np.all(m["competence"][:2] < 0)
    for i in range(B):
        expect = float(G.competence(goals[i], outcome[i], np.zeros(2)))
        assert m["competence"][i] == pytest.approx(expect, abs=1e-6)
        assert float(r.reward[i]) == m["competence"][i]
    # Standing still is exactly as good as the start: the normalised competence is clipped at -1.
    assert m["competence"][1] == pytest.approx(-1.0, abs=0.02)
    np.testing.assert_array_equal(m["start"], 0.0)
    np.testing.assert_array_equal(m["attempt_done"], 1.0)


def test_goals_flow_from_goal_pending_and_the_last_one_stays(prim, gait_step):
    env, _, step = prim
    s0, _, _ = gait_step
    pending = jnp.asarray([[0.3, 0.1], [5.0, -9.0], [-0.2, 0.0], [0.0, 1.0]], jnp.float32)
    s = s0.replace(info=dict(s0.info, **{LOOP: dict(s0.info[LOOP], goal_pending=pending)}))
    s1 = step(s, jnp.zeros((B, 24)))
    # Decision 1 of 2 ended an attempt; the pending goal (clipped into Y) is the next one, and a new draw waits.
    assert not np.any(np.asarray(s1.done))
    np.testing.assert_allclose(s1.metrics["goal"], s0.info["goal"])
    np.testing.assert_allclose(s1.info["goal"], np.clip(pending, env.goal_lower, env.goal_upper))
    np.testing.assert_allclose(s1.obs[:, 26:28], s1.info["goal"])
    assert not np.allclose(s1.info[LOOP]["goal_pending"], pending)
    s2 = step(s1.replace(info=dict(s1.info, **{LOOP: dict(s1.info[LOOP], goal_pending=pending)})), jnp.zeros((B, 24)))
    # Decision 2 ends the episode as a termination (nothing is bootstrapped past the last attempt); the written
    # pending goal stays for AutoReset's after_reset.
    assert np.all(np.asarray(s2.done) == 1) and np.all(np.asarray(s2.info["truncation"]) == 0)
    np.testing.assert_allclose(s2.info[LOOP]["goal_pending"], pending)
    np.testing.assert_allclose(s2.metrics["goal"], s1.info["goal"])
    restarted = jax.vmap(env.after_reset)(s2)
    np.testing.assert_allclose(restarted.info["goal"], s1.info["goal"])
    np.testing.assert_array_equal(restarted.info["outcome"], 0.0)
    assert env.fixed_episode_length == 2 and env.config.goals_per_episode == 2


def test_primitive_nan_is_reported_and_contained(prim, gait_step):
    env, _, step = prim
    s0, _, actions = gait_step
    out = step(_with_nan_qvel(s0, 2), actions)
    m = jax.device_get(out.metrics)
    np.testing.assert_array_equal(m["nonfinite"], [0, 0, 1, 0])
    np.testing.assert_array_equal(m["attempt_done"], [1, 1, 0, 1])  # the sampler never sees it
    np.testing.assert_array_equal(out.done, [0, 0, 1, 0])
    assert all(np.all(np.isfinite(v)) for v in m.values())
    assert np.all(np.isfinite(out.obs)) and np.all(np.asarray(out.obs[2]) == 0)
    np.testing.assert_array_equal(m["outcome"][2], 0.0)  # as if it had not moved: competence of the start
    assert float(out.reward[2]) == pytest.approx(float(G.competence(s0.info["goal"][2], jnp.zeros(2), jnp.zeros(2))))


# ---------------------------------------------------------------------------------------------- config
@pytest.mark.parametrize("name, field, value, words", [
    ("walker", "substeps", 0, ("substeps", ">= 1")),
    ("walker", "min_up", 2.0, ("min_up", "[-1, 1]")),
    ("walker", "dt", -0.01, ("dt", "> 0")),
    ("walker_primitives", "omega", 1000.0, ("omega", "at least 4")),
    ("walker_primitives", "amplitude_range", 1.5, ("amplitude_range", "[0, 1]")),
    ("walker_primitives", "goal_lower", (-1.0, 0.0, 0.0), ("goal_lower", "2-D")),
    ("walker_primitives", "goal_upper", (-3.0, 1.0), ("goal_upper", "(-3.0, 1.0)")),
    ("walker_primitives", "competence", "bogus", ("competence", "bogus", "normalized")),
    ("walker", "goal_lower", (0.0, 0.0), ("goal_lower", "valid fields")),  # the joint task has no goals
])
def test_config_errors_name_the_value(name, field, value, words):
    with pytest.raises(ValueError) as e:
        envs.make_config(name, **{field: value})
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_presets_and_goal_mode_checks():
    assert envs.make_config("walker_primitives", "chained").episode_length == 5
    assert {"walker", "walker_primitives"} <= set(envs.names())
    with pytest.raises(ValueError, match="needs a goal-conditioned env"):
        preset("tiny", env="walker", goals="sagg")


# ---------------------------------------------------------------------------------------------- the loop
def test_evaluation_reads_the_walkers_outcome(prim):
    """`Trainer.evaluate` compares goals with the env's `achieved` (the walker's outcome, not an arm's hand): a
    policy set to the forward gait must score |goal - that gait's outcome|, replayed here by hand."""
    from sra import ppo
    from sra.loop import cached_trainer
    env, reset, step = prim
    cfg, h = preset("tiny", env="walker_primitives", goals="sagg")
    tr = cached_trainer(cfg)
    state = jax.jit(tr.init)(h, jax.random.PRNGKey(0))
    # The actor's last layer outputs the forward gait whatever the observation (clip(raw, +-3) / 3 = FORWARD).
    actor = jax.tree.map(lambda x: x, state.learner.params.actor)
    last = actor["params"]["MLP_0"]["Dense_2"]
    actor["params"]["MLP_0"]["Dense_2"] = {"kernel": jnp.zeros_like(last["kernel"]),
                                           "bias": 3.0 * jnp.asarray(FORWARD, jnp.float32)}
    learner = state.learner.replace(params=state.learner.params.replace(actor=actor))
    state = state.replace(learner=learner)
    goals = jnp.asarray(tr.env.fixed_targets())
    ev = jax.jit(tr.evaluate)(state, h, goals)

    s = jax.vmap(env.with_goal)(reset(jax.random.split(jax.random.PRNGKey(0), B)), goals)
    action = ppo.deterministic_action(tr.nets, learner.params, ppo.normalize(tr.nets, learner, s.obs))
    np.testing.assert_allclose(action, np.broadcast_to(FORWARD, (B, 24)), atol=1e-6)
    outcome = np.asarray(step(s, action).info["outcome"])
    assert outcome[0, 0] > 0.5  # the gait walks: a zero 'achieved' could not pass the checks below
    want = np.linalg.norm(np.asarray(goals) - outcome, axis=-1)
    np.testing.assert_allclose(ev["eval_error"], want, rtol=1e-3, atol=1e-4)
    # One period from rest: the closest distance is the smaller of doing nothing (|goal|) and the outcome's.
    np.testing.assert_allclose(ev["eval_closest"], np.minimum(want, np.linalg.norm(goals, axis=-1)), rtol=1e-3,
                               atol=1e-4)
