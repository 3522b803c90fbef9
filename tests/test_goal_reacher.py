"""The goal-conditioned arm, goal samplers in the training loop, the maturational clock and the CLI.

Compiles: one wrapped env step (ActionRange + AutoReset), one masked/unmasked SAGG update pair, one training
program (2 learners, SAGG + maturation) that the in-process `train.py` run reuses."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sra.envs as envs
from sra import goals as G
from sra.envs.base import LOOP
from sra import sweep
from sra.config import preset
from sra.envs.goal_reacher import held_out_goals
from sra.envs.wrappers import wrap_for_training
from cli_helpers import train_main

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EPISODE = 3
B = 4


@pytest.fixture(scope="module")
def stack():
    env = envs.make("goal_reacher", episode_length=EPISODE)
    w = wrap_for_training(env, B, action_ranges=True)
    return env, w, jax.jit(w.reset), jax.jit(w.step)


def _write(state, **inputs):
    """Write loop inputs (info['loop']) as the training loop's curricula do."""
    loop = dict(state.info[LOOP], **{k: jnp.asarray(v, jnp.float32) for k, v in inputs.items()})
    return state.replace(info=dict(state.info, **{LOOP: loop}))


def test_goal_comes_from_goal_pending_and_stays_in_the_box(stack):
    env, w, reset, step = stack
    lo, hi = env.goal_lower, env.goal_upper
    s = reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (B, 35) and w.observation_size == 35
    first = np.asarray(s.info["goal"])
    assert np.all((first >= lo) & (first <= hi))
    np.testing.assert_allclose(s.obs[:, 26:29], first)
    pending = np.array([[1.0, 2.0, -5.0], [30.0, 0.0, 0.0], [0.0, -40.0, 9.0], [8.0, 0.0, -8.0]], np.float32)
    for t in range(EPISODE):
        s = step(_write(s, goal_pending=pending), jnp.zeros((B, 4)))
    # The decision that ended the episode reports the finished attempt; the reset started the pending goal.
    assert np.all(np.asarray(s.done) == 1) and np.all(np.asarray(s.metrics["attempt_done"]) == 1)
    np.testing.assert_allclose(s.metrics["goal"], first)
    expected = np.clip(pending, lo, hi)
    np.testing.assert_allclose(s.info["goal"], expected)
    np.testing.assert_allclose(s.obs[:, 26:29], expected)
    np.testing.assert_allclose(s.obs[:, 32:35], expected - np.asarray(s.obs[:, 29:32]), atol=1e-5)
    assert np.all(np.asarray(s.info["t"]) == 0)
    # Nobody writing goal_pending: the next episode's goal is a fresh uniform draw in the box, not a repeat.
    for t in range(EPISODE):
        s = step(s, jnp.zeros((B, 4)))
    nxt = np.asarray(s.info["goal"])
    assert np.all((nxt >= lo) & (nxt <= hi)) and not np.allclose(nxt, expected)
    # Many resets: every goal inside the box, and some beyond reach (the box includes unreachable space).
    goals = np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).info["goal"]))(
        jax.random.split(jax.random.PRNGKey(1), 2000)))
    assert np.all((goals >= lo) & (goals <= hi))
    frac = np.mean(np.linalg.norm(goals, axis=1) <= env.reach)
    assert 0.2 < frac < 0.35 and env.reach == pytest.approx(13.02)


def test_outcome_and_competence_on_the_goal_and_far_away(stack):
    env, w, reset, step = stack
    s = reset(jax.random.PRNGKey(2))
    start = np.asarray(s.info["hand"][0])
    np.testing.assert_allclose(start, [0, 0, -13.02], atol=1e-5)
    with_qpos = jax.jit(jax.vmap(env.with_qpos))
    q = jnp.asarray([[0.6, -0.3, 0.4, 0.2]] * B, jnp.float32)
    hand_q = np.asarray(with_qpos(s, q).info["hand"][0])
    # env 0: goal where the hand will be placed; env 1: the hand moved farther from its goal than it started.
    goals = np.stack([hand_q, [0.0, 0.0, -2.0], [16.0, 16.0, 4.0], [5.0, 5.0, -5.0]]).astype(np.float32)
    s = jax.jit(jax.vmap(env.with_goal))(s, jnp.asarray(goals))
    # env 1's hand straight up, 15.02 from its goal (it started 11.02 away); envs 2, 3 hang at rest.
    q_far = q.at[1].set(jnp.asarray([np.pi, 0.0, 0.0, 0.0])).at[2].set(0.0).at[3].set(0.0)
    s = with_qpos(s, q_far)
    s = step(s, jnp.zeros((B, 4)))
    m = jax.device_get(s.metrics)
    assert m["competence"][0] > -0.01 and np.linalg.norm(m["outcome"][0] - hand_q) < 0.05
    assert m["touched"][0] == 1.0
    assert m["competence"][1] == pytest.approx(-1.0)  # never closer than the start: clipped at -1
    np.testing.assert_allclose(m["outcome"][1], start, atol=1e-5)
    assert m["competence"][2] == pytest.approx(-1.0, abs=1e-3)  # unreachable corner, the arm at rest
    for i in range(B):
        np.testing.assert_allclose(m["start"][i], start, atol=1e-5)
        expect = G.competence(goals[i], m["outcome"][i], m["start"][i])
        assert m["competence"][i] == pytest.approx(float(expect), abs=1e-6)
    np.testing.assert_allclose(m["reachable"], np.linalg.norm(goals, axis=1) <= env.reach)
    # The 'final' outcome and the clip, directly: a final hand farther away than the start is -1.
    assert float(G.competence(goals[1], np.array([0.0, 0.0, 13.0]), start)) == -1.0
    assert float(G.competence(goals[0], goals[0], start)) == 0.0


def test_action_range_limits_torque_shoulder_before_elbow(stack):
    env, w, reset, step = stack
    rates = jnp.asarray([2.0, 1.0])
    ranges = np.asarray(G.joint_ranges(jnp.asarray([0.05, 0.3, 0.6, 1.0]), rates))  # [4 psi, 2 joints]
    assert np.all(ranges[:, 0] >= ranges[:, 1]) and ranges[1, 0] > ranges[1, 1]  # the shoulder opens first
    np.testing.assert_allclose(ranges[2], [1.0, 0.6])
    s = reset(jax.random.PRNGKey(3))
    s = step(_write(s, joint_range=ranges), jnp.ones((B, 4)))
    xfrc = np.asarray(s.pipeline_state.xfrc_applied)
    upper, fore = env._upper, env._fore
    scale = env.config.torque_scale
    np.testing.assert_allclose(xfrc[:, upper, 3:5], scale * ranges[:, :1].repeat(2, 1), rtol=1e-6)
    np.testing.assert_allclose(xfrc[:, fore, 3:5], scale * ranges[:, 1:].repeat(2, 1), rtol=1e-6)
    # The range survives the auto-reset (the loop rewrites it every step anyway).
    for t in range(EPISODE):
        s = step(s, jnp.zeros((B, 4)))
    np.testing.assert_allclose(s.info[LOOP]["joint_range"], ranges)


def test_masked_update_inserts_only_valid_entries():
    cfg = G.SaggConfig(dim=2, max_leaves=8, g_max=10, zeta=4, n_candidates=3)
    rng = np.random.default_rng(0)
    goals = rng.random((40, 2)).astype(np.float32)
    comps = -rng.random(40).astype(np.float32)
    valid = rng.random(40) < 0.6
    lower, upper = np.zeros(2), np.ones(2)
    masked = jax.jit(lambda s, g, c, v: G.update(s, g, c, valid=v))(G.init(cfg, lower, upper), goals, comps, valid)
    plain = jax.jit(G.update)(G.init(cfg, lower, upper), goals[valid], comps[valid])
    for a, b in zip(jax.tree.leaves(masked), jax.tree.leaves(plain)):
        np.testing.assert_array_equal(a, b)
    assert int(masked.clock) == valid.sum() and int(masked.n_splits) > 0


def test_maturation_grows_only_with_positive_progress():
    p = G.MaturationParams(rates=jnp.asarray([2.0, 1.0]), psi0=0.1, lam=1.0, maxinc=0.05)
    s0 = G.maturation_init(p, window=8)
    rising = jnp.asarray([-0.9, -0.8, -0.7, -0.6, -0.5, -0.4, -0.3, -0.2])
    falling = rising[::-1]
    up = G.maturation_update(s0, rising, p, valid=jnp.ones(8, bool))
    assert float(up.progress) > 0 and float(up.psi) == pytest.approx(0.15)  # capped by maxinc
    down = G.maturation_update(s0, falling, p, valid=jnp.ones(8, bool))
    assert float(down.progress) < 0 and float(down.psi) == pytest.approx(0.1)
    flat = G.maturation_update(s0, jnp.full(8, -0.5), p, valid=jnp.ones(8, bool))
    assert float(flat.psi) == pytest.approx(0.1)
    # No valid entry: nothing is pushed and ψ does not grow again from the old window.
    again = G.maturation_update(up, rising, p, valid=jnp.zeros(8, bool))
    assert float(again.psi) == float(up.psi) and int(again.count) == int(up.count)
    # Masked entries are skipped: pushing the valid half equals pushing it alone.
    mask = jnp.asarray([True, False] * 4)
    a = G.maturation_update(s0, rising, p, valid=mask)
    b = G.maturation_update(s0, rising[::2], p)
    np.testing.assert_allclose(a.recent, b.recent)
    assert float(a.psi) == pytest.approx(float(b.psi))


# ---------------------------------------------------------------------------------------------- the loop
STEPS = 6 * 128  # 6 updates of 4 envs x 32 decisions; 8-decision episodes: 16 attempts per update
# The loop's tests step the arm with its hand-derived dynamics (half MJX's compile time): they are about the goal
# curriculum, the sampler and the evaluation, not the physics (the env tests above keep MJX).


def _config():
    return preset("tiny", env="goal_reacher", goals="sagg", maturation=True, total_steps=STEPS,
                  env_overrides=(("episode_length", 8), ("dynamics", "analytic")))


@pytest.fixture(scope="module")
def run2():
    cfg, h = _config()
    learners = sweep.grid(h.replace(penalty=jnp.float32(0.0)), seeds=[0, 1])
    return cfg, sweep.run(cfg, learners, None, progress=False)


def test_loop_vmaps_learners_each_with_its_own_tree(run2):
    cfg, res = run2
    trees = res.state.curricula["goals"].sampler
    assert trees.bounds.shape[0] == 2
    m = res.metrics
    for k in ("goal_reachable_frac", "attempt_reachable_frac", "competence", "attempts", "goal_leaves",
              "goal_capacity_hits", "psi", "range_proximal", "range_distal"):
        assert m[k].shape == (2, cfg.num_updates), k
    assert np.all(m["goal_leaves"][:, -1] > 1)  # the tiny tree (g_max 10) has split
    assert not np.array_equal(np.asarray(trees.bounds[0]), np.asarray(trees.bounds[1]))
    assert not np.array_equal(np.asarray(trees.comp[0]), np.asarray(trees.comp[1]))
    assert np.all((m["goal_reachable_frac"] >= 0) & (m["goal_reachable_frac"] <= 1))
    assert np.all((m["competence"] >= -1) & (m["competence"] <= 0))
    # Goals drawn by the sampler stay inside the box.
    buf = jax.vmap(G.chronological)(trees)
    g = np.asarray(buf.goals)[np.asarray(buf.valid)]
    assert np.all((g >= trees.lower[0]) & (g <= trees.upper[0]))


def test_sampler_gets_exactly_the_finished_episodes(run2):
    cfg, res = run2
    m = res.metrics
    per_update = cfg.num_envs * cfg.rollout_length // 8
    np.testing.assert_array_equal(m["attempts"], per_update)
    np.testing.assert_array_equal(m["attempts"], m["episodes"])
    np.testing.assert_array_equal(m["goal_points"], np.cumsum(m["episodes"], axis=1))
    np.testing.assert_array_equal(np.asarray(res.state.curricula["goals"].sampler.clock), m["episodes"].sum(1))
    assert np.all(m["attempts_dropped"] == 0)


def test_maturation_in_the_loop(run2):
    cfg, res = run2
    m = res.metrics
    psi = np.concatenate([np.full((2, 1), 0.1), m["psi"]], axis=1)
    grew = np.diff(psi, axis=1) > 0
    assert np.all(np.diff(psi, axis=1) >= 0)
    assert np.all(m["competence_progress"][grew] > 0) and np.all(~grew[m["competence_progress"] <= 0])
    assert np.all(m["range_proximal"] >= m["range_distal"])
    np.testing.assert_allclose(m["range_proximal"][:, 0], 0.2, rtol=1e-6)  # 2 x psi0
    np.testing.assert_allclose(m["range_distal"][:, 1:], np.minimum(1.0, m["psi"][:, :-1]), rtol=1e-5)


def test_evaluation_on_held_out_goals(run2):
    cfg, res = run2
    from sra.sweep import compile_programs
    programs = compile_programs(cfg, 2)
    env = envs.make("goal_reacher", episode_length=8)
    goals = held_out_goals(env, 4)
    assert np.all(np.linalg.norm(goals, axis=1) <= env.reach - 1.0)
    hyper = jax.device_put(res.learners.hyper, programs.sharding)
    ev = jax.device_get(programs.evaluate(res.state, hyper, jnp.asarray(goals)))
    assert ev["eval_error"].shape == (2, 4)
    assert np.all(ev["eval_closest"] <= ev["eval_error"] + 1e-5)
    # Success-any is the closest distance within the touch radius; time near is a fraction of the episode.
    np.testing.assert_array_equal(ev["eval_success"], (ev["eval_closest"] <= env.success_radius).astype(np.float32))
    assert np.all((ev["eval_time_near"] >= 0) & (ev["eval_time_near"] <= 1))
    assert np.all(ev["eval_time_near"][ev["eval_success"] == 0] == 0)


def test_evaluation_counts_a_goal_at_the_hand_as_success(run2):
    """Hand-made: a goal at the resting hand is touched at once and stays near for a still arm."""
    cfg, res = run2
    from sra.sweep import compile_programs
    programs = compile_programs(cfg, 2)
    env = envs.make("goal_reacher", episode_length=8)
    rest = np.asarray(env.achieved(jax.jit(env.reset)(jax.random.PRNGKey(0))))
    far = np.array([0.0, 0.0, 3.9], np.float32)  # above the shoulder: no policy gets there from rest in 8 decisions
    hyper = jax.device_put(res.learners.hyper, programs.sharding)
    ev = jax.device_get(programs.evaluate(res.state, hyper, jnp.asarray(np.stack([rest, far]))))
    np.testing.assert_array_equal(ev["eval_success"], [[1, 0], [1, 0]])
    assert np.all(ev["eval_time_near"][:, 1] == 0) and np.all(ev["eval_time_near"][:, 0] > 0)


@pytest.mark.parametrize("name", ["goal_reacher", "point_mass"])
def test_held_out_goals_are_fixed_reachable_and_not_trivial(name):
    env = envs.make(name)
    goals = env.held_out_goals(64)
    assert goals.shape == (64, env.goal_dim)
    np.testing.assert_array_equal(goals, env.held_out_goals(64))  # seeded: the same set every time
    assert np.all(np.asarray(env.reachable(jnp.asarray(goals))))
    assert np.all((goals >= env.goal_lower) & (goals <= env.goal_upper))
    start = np.asarray(env.achieved(jax.jit(env.reset)(jax.random.PRNGKey(3))))
    assert np.all(np.linalg.norm(goals - start, axis=1) > env.success_radius)
    assert len(np.unique(goals, axis=0)) == 64
    # Never drawn in training: no training draw (uniform or oracle, any key) lands on a held-out goal.
    state = G.uniform_init(env.goal_lower, env.goal_upper)
    for kind in ("uniform", "reachable"):
        sampler = G.make_sampler(kind, env.goal_lower, env.goal_upper, env.fixed_targets(), reachable=env.reachable)
        drawn = np.asarray(sampler.sample(jax.random.PRNGKey(0), sampler.init(), 4096))
        assert not np.any(np.all(drawn[:, None, :] == goals[None], axis=-1))
    del state


def test_train_py_goal_reacher_end_to_end(tmp_path, run2, capsys):
    out = tmp_path / "run"
    rc = train_main("--env", "goal_reacher", "--goals", "sagg", "--maturation", "--preset", "tiny",
                     "--steps", str(STEPS), "--env-set", "episode_length=8", "--env-set", "dynamics=analytic",
                     "--seeds", "2", "--penalty", "0",
                     "--out", str(out), "--no-progress")
    assert rc == 0, capsys.readouterr().err[-2000:]
    assert "goals within reach" in capsys.readouterr().out
    with np.load(out / "metrics.npz") as data:
        assert data["goal_reachable_frac"].shape == (2, 6)
        np.testing.assert_array_equal(data["attempts"], run2[1].metrics["attempts"])
    assert train_main("--goals", "sagg", "--preset", "tiny") == 2  # the sequential reacher has no goals
    assert "needs a goal-conditioned env" in capsys.readouterr().err


def test_reward_terms_on_a_hand_made_state():
    """touch_reward once, near_reward on every decision within the radius, dense distance, each its own field."""
    env = envs.make("goal_reacher", episode_length=10, touch_reward=1.0, near_reward=0.25, distance_coef=0.1,
                    move_penalty=0.0)
    with_goal, step = jax.jit(env.with_goal), jax.jit(env.step)  # compiled: eager MJX dispatches op by op
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    hand = np.asarray(s.info["hand"])
    goal = hand + np.array([0.0, 0.5, 0.0], np.float32)   # within the touch radius (2.0) of the resting hand
    s = with_goal(s, jnp.asarray(goal))
    s1 = step(s, jnp.zeros(4))
    d1 = float(np.linalg.norm(np.asarray(s1.info["hand"]) - goal))
    np.testing.assert_allclose(float(s1.reward), 1.0 + 0.25 - 0.1 * d1, rtol=1e-5)
    s2 = step(s1, jnp.zeros(4))  # still near, already touched: no second bonus
    d2 = float(np.linalg.norm(np.asarray(s2.info["hand"]) - goal))
    np.testing.assert_allclose(float(s2.reward), 0.25 - 0.1 * d2, rtol=1e-5)
    far = with_goal(s2, jnp.asarray([0.0, 0.0, 3.0]))
    s3 = step(far, jnp.zeros(4))
    d3 = float(np.linalg.norm(np.asarray(s3.info["hand"]) - np.array([0.0, 0.0, 3.0])))
    np.testing.assert_allclose(float(s3.reward), -0.1 * d3, rtol=1e-5)
    with pytest.raises(ValueError, match="near_reward"):
        envs.make("goal_reacher", near_reward=-1.0)


def test_hand_velocity_observation_on_a_hand_made_state():
    """`hand_velocity_obs` appends the hand's world velocity: the derivative of the hand's position along the
    joint velocities (a finite difference of forward kinematics), and nothing changes without it."""
    env = envs.make("goal_reacher", hand_velocity_obs=True)
    plain = envs.make("goal_reacher")
    assert env.observation_size == 38 and plain.observation_size == 35
    qpos, qvel = np.array([0.3, -0.4, 0.8, 0.2]), np.array([0.7, -1.1, 0.5, 1.3])
    moved = jax.jit(env.with_qpos)  # compiled: eager MJX kinematics dispatches op by op
    s = moved(jax.jit(env.reset)(jax.random.PRNGKey(0)), qpos, qvel)
    eps = 1e-3
    ahead = moved(s, qpos + eps * qvel, qvel)
    numeric = (np.asarray(env.hand_position(ahead)) - np.asarray(env.hand_position(s))) / eps
    got = np.asarray(s.obs[35:38])
    np.testing.assert_allclose(got, numeric, rtol=2e-2, atol=2e-2)
    assert np.linalg.norm(got) > 1.0  # a real velocity, not zeros
    p = jax.jit(plain.with_qpos)(jax.jit(plain.reset)(jax.random.PRNGKey(0)), qpos, qvel)
    np.testing.assert_allclose(np.asarray(s.obs[:35]), np.asarray(p.obs), rtol=1e-6, atol=1e-6)


def test_maturation_opens_any_number_of_joint_groups():
    """An env with three joint groups gets three ranges, proximal first, and one range metric per group; the
    arm's two groups keep exactly the two declared rates."""
    from sra.config import Hyper
    from sra.curricula import GoalCurriculum, group_rates, joint_range, range_metric_names
    from sra.envs.goal_reacher import GoalReacher

    np.testing.assert_array_equal(np.asarray(group_rates(2.0, 1.0, 2)), [2.0, 1.0])
    np.testing.assert_array_equal(np.asarray(group_rates(2.0, 1.0, 1)), [2.0])
    np.testing.assert_allclose(np.asarray(group_rates(3.0, 1.0, 5)), [3.0, 2.5, 2.0, 1.5, 1.0])
    assert range_metric_names(3) == ("range_proximal", "range_group1", "range_distal")
    with pytest.raises(ValueError, match="joint group"):
        group_rates(2.0, 1.0, 0)

    class ThreeGroups(GoalReacher):
        action_joints = (0, 1, 2, 2)  # shoulder yaw, shoulder pitch, the elbow's two: three groups

    cfg, hyper = preset("tiny", env="goal_reacher", goals="uniform", maturation=True)
    env = ThreeGroups(envs.make("goal_reacher").config)
    cur = GoalCurriculum(cfg, env, B, lambda s: s)
    assert cur.groups == 3
    assert {"range_proximal", "range_group1", "range_distal"} <= set(cur.metrics)
    hyper = Hyper.create(**{**hyper.flat(), "mat_psi0": 0.3})
    state, _, _ = cur.init(hyper, jax.random.PRNGKey(0), wrap_for_training(env, B, action_ranges=True).reset(
        jax.random.split(jax.random.PRNGKey(1), B)))
    r = np.asarray(joint_range(state.maturation, hyper, 3))
    np.testing.assert_allclose(r, [0.6, 0.45, 0.3], rtol=1e-6)  # clip(k_j psi) with k = 2, 1.5, 1
    plan, _, _ = cur.start_rollout(state, jax.random.PRNGKey(2), hyper)
    assert plan["ranges"].shape == (B, 3)
    np.testing.assert_allclose(np.asarray(plan["ranges"]), np.broadcast_to(r, (B, 3)))
    # The action range opens three ranges at reset and clips each action dimension by its group's.
    from sra.envs.wrappers import ActionRange
    wrapped = ActionRange(env)
    assert wrapped.num_joints == 3
    s = wrapped.reset(jax.random.PRNGKey(3))
    np.testing.assert_array_equal(np.asarray(s.info[LOOP]["joint_range"]), [1.0, 1.0, 1.0])
    wrapped.env = type("Echo", (), {"step": staticmethod(lambda state, action: action)})()  # what reaches the env
    s = _write(s, joint_range=r)
    np.testing.assert_allclose(np.asarray(wrapped.step(s, -jnp.ones(4))), [-0.6, -0.45, -0.3, -0.3], rtol=1e-6)
    off = cur.inputs_at(state, s, None, Hyper.create(**{**hyper.flat(), "maturation": 0.0}))
    np.testing.assert_array_equal(np.asarray(off["joint_range"]), 1.0)
