"""Sequential reacher: physics, task logic, observation, wrappers and brax interoperability."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from scipy import optimize, stats

import sra.envs as envs
from sra.envs.base import LOOP, episode_stats_of
from sra.envs.wrappers import wrap_for_training

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


@pytest.fixture(scope="module")
def env():
    return envs.make("sequential_reacher")


@pytest.fixture(scope="module")
def fns(env):
    return jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="module")
def with_qpos(env):
    """The arm moved to (qpos, qvel), compiled once for the module (each eager call dispatches MJX's kinematics op
    by op)."""
    return jax.jit(env.with_qpos)


@pytest.fixture(scope="module")
def batched(env):
    w = wrap_for_training(env, 64)
    return w, jax.jit(w.reset)


def _ik(env, point):
    """qpos that puts the hand at `point` (CPU MuJoCo, least squares)."""
    m = env.mj_model
    d = mujoco.MjData(m)
    hand = m.site("hand").id

    def err(q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[hand] - point

    sol = optimize.least_squares(err, x0=np.array([0.5, 0.5, 0.5, 0.5]))
    assert np.linalg.norm(err(sol.x)) < 1e-4
    return sol.x


# ---------------------------------------------------------------------------------------------- shapes
def test_vmapped_reset_step_shapes_and_dtypes(batched):
    w, reset = batched
    s0 = reset(jax.random.PRNGKey(0))
    s1 = jax.eval_shape(w.step, s0, jnp.zeros((64, 4)))  # shapes and dtypes only: `rolled` compiles the step
    assert s0.obs.shape == (64, 37) and s1.obs.shape == (64, 37)
    assert w.observation_size == 37 and w.action_size == 4
    # Every leaf keeps its shape and dtype from reset to step (a changed dtype retraces a scan or breaks it).
    a = jax.tree.map(lambda x: (x.shape, x.dtype), s0)
    b = jax.tree.map(lambda x: (x.shape, x.dtype), s1)
    assert jax.tree.leaves(a) == jax.tree.leaves(b)
    assert s0.obs.dtype == jnp.float32 and s1.reward.dtype == jnp.float32


def test_observation_layout_at_reset(env, fns):
    reset, _ = fns
    s = reset(jax.random.PRNGKey(3))
    o = np.asarray(s.obs)
    np.testing.assert_allclose(o[0:3], [0, 0, -3.51], atol=1e-5)      # upper-arm centre, hanging down
    np.testing.assert_allclose(o[3:7], [1, 0, 0, 0], atol=1e-6)      # identity orientation
    np.testing.assert_allclose(o[13:16], [0, 0, -10.02], atol=1e-5)  # forearm centre
    np.testing.assert_allclose(o[29:32], [0, 0, -13.02], atol=1e-5)  # hand at full reach below
    active, nxt = int(s.info["active"]), int(s.info["next"])
    np.testing.assert_allclose(o[26:29], env.target_positions()[active], atol=1e-6)
    assert o[32:36].tolist() == np.eye(4)[nxt].tolist()
    assert o[36] == 0.0
    # Targets at (8 sin t, 8 cos t, -8), ~11.31 from the shoulder.
    np.testing.assert_allclose(np.linalg.norm(env.target_positions(), axis=1), math.hypot(8, 8), rtol=1e-6)


def test_body_velocities_match_mujoco(env, fns, with_qpos):
    """The observation's angular and centre-of-mass velocities equal MuJoCo's own (mj_objectVelocity)."""
    m = env.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    d.qpos[:] = rng.uniform(-1.5, 1.5, 4)
    d.qvel[:] = rng.uniform(-3, 3, 4)
    mujoco.mj_forward(m, d)
    s = with_qpos(fns[0](jax.random.PRNGKey(0)), d.qpos, d.qvel)
    o = np.asarray(s.obs)
    for body, base in (("upper_arm", 0), ("forearm", 13)):
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(body).id, res, 0)
        np.testing.assert_allclose(o[base + 7: base + 10], res[:3], atol=1e-4)   # angular, world
        np.testing.assert_allclose(o[base + 10: base + 13], res[3:], atol=1e-4)  # linear at the COM
        np.testing.assert_allclose(o[base + 3: base + 7], d.xquat[m.body(body).id], atol=1e-5)


# ---------------------------------------------------------------------------------------------- physics
@pytest.fixture(scope="module")
def rolled(batched):
    """One episode of the 64 batched envs under random actions (1000 decisions, one compiled scan): what the
    physics, time-limit and episode-statistics tests read."""
    w, reset = batched

    @jax.jit
    def roll(state, key):
        def body(s, k):
            s = w.step(s, jax.random.uniform(k, (64, 4), minval=-1.0, maxval=1.0))
            return s, (jnp.isfinite(s.obs).all(), s.done, s.info["truncation"], s.reward, s.metrics)
        return jax.lax.scan(body, state, jax.random.split(key, 1000))

    _, out = jax.device_get(roll(reset(jax.random.PRNGKey(1)), jax.random.PRNGKey(2)))
    return out


def test_no_nan_over_1000_random_decisions(rolled):
    finite, done, _, _, metrics = rolled
    assert bool(finite.all())
    assert float(metrics["nonfinite"].sum()) == 0.0
    # Only the time limit ends episodes: all 64 at decision 1000, none before.
    assert float(done[:-1].sum()) == 0.0 and float(done[-1].sum()) == 64.0


def test_torque_is_world_frame_body_torque(env, fns):
    """Action (a0, a1) on the upper arm is a torque 50·(a0, a1, 0) about the world x / y axes."""
    reset, step = fns
    s = reset(jax.random.PRNGKey(0))
    s = step(s, jnp.array([1.0, 0.0, 0.0, 0.0]))
    w = np.asarray(s.obs[7:10])
    assert w[0] > 0.1 and abs(w[1]) < 1e-3 * abs(w[0]) and abs(w[2]) < 1e-6
    s = step(reset(jax.random.PRNGKey(0)), jnp.array([0.0, -1.0, 0.0, 0.0]))
    w = np.asarray(s.obs[7:10])
    assert w[1] < -0.1 and abs(w[0]) < 1e-3 * abs(w[1])
    # Clipping: actions beyond [-1, 1] act like +-1.
    s2 = step(reset(jax.random.PRNGKey(0)), jnp.array([0.0, -7.0, 0.0, 0.0]))
    np.testing.assert_allclose(s2.obs, s.obs, atol=1e-6)


# ---------------------------------------------------------------------------------------------- reward
def _on_target(env, reset, with_qpos, n, key=0):
    s = reset(jax.random.PRNGKey(key))
    q = _ik(env, env.target_positions()[int(s.info["active"])])
    s = with_qpos(s, q, np.zeros(4))
    return s.replace(info=dict(s.info, n=jnp.int32(n), **{LOOP: dict(s.info[LOOP], penalty_coef=jnp.float32(0.0))}))


@pytest.mark.parametrize("n,expected", [(0, 1.0), (10, 0.995 ** 10), (71, 0.995 ** 71), (72, 0.7), (300, 0.7)])
def test_touch_reward_decays_to_floor(env, fns, with_qpos, n, expected):
    reset, step = fns
    s = step(_on_target(env, reset, with_qpos, n), jnp.zeros(4))
    assert float(s.metrics["touched"]) == 1.0
    assert float(s.reward) == pytest.approx(expected, rel=1e-5)
    assert float(s.metrics["response_time"]) == n + 1
    assert float(s.obs[36]) == 1.0  # the ISI started


@pytest.mark.parametrize("isi", [250, 42, 8])
def test_isi_lasts_its_configured_length(env, fns, with_qpos, isi):
    """Each ISI through the module's one compiled step: the env reads its ISI from the state's traced parameters
    (`with_params`; without them, the config's value), so a configured and a traced ISI are the same program."""
    from sra.envs.reacher import encode_params
    reset, step = fns
    s = _on_target(env, lambda key: env.with_params(reset(key), encode_params({"isi": isi})), with_qpos, 0)
    s = step(s, jnp.zeros(4))
    isi_decisions = envs.make("sequential_reacher", isi=isi).config.isi_decisions  # ceil(isi / 4 substeps)
    touched_target = int(s.info["active"])
    expected_next = int(s.info["next"])
    isi_flags = []
    for _ in range(isi_decisions + 3):
        s = step(s, jnp.zeros(4))
        isi_flags.append(float(s.obs[36]))
        if isi_flags[-1] == 1.0:
            # No reward during the ISI even though the hand still sits on the last target.
            assert float(s.reward) == 0.0
            np.testing.assert_allclose(s.obs[26:29], env.target_positions()[touched_target], atol=1e-6)
    # The step that touched started the ISI; it runs ceil(isi / 4) decisions in all.
    assert isi_flags.index(0.0) == isi_decisions - 1
    assert int(s.info["active"]) == expected_next != touched_target


def test_penalty_equals_coefficient_times_displacement(env, fns):
    """Each preset's values (every field a study may trace) through the module's one compiled step: the env reads
    them from the state's traced parameters, which a preset's config only sets the defaults of."""
    import dataclasses
    from sra.envs.reacher import TRACED_PARAMS, encode_params
    reset, step = fns
    action = jnp.array([0.8, -0.3, 0.5, 0.9])
    charged = {}
    for preset in ("realtime", "paper", "unity"):
        values = dataclasses.asdict(envs.make_config("sequential_reacher", preset))
        s = env.with_params(reset(jax.random.PRNGKey(0)), encode_params({k: values[k] for k in TRACED_PARAMS}))
        s = s.replace(info=dict(s.info, **{LOOP: dict(s.info[LOOP], penalty_coef=jnp.float32(0.25))}))
        s1 = step(s, action)
        disp = float(np.linalg.norm(np.asarray(env.hand_position(s1)) - np.asarray(env.hand_position(s))))
        assert disp > 0.01 and float(s1.metrics["touched"]) == 0.0
        charged[preset] = -float(s1.reward) / (0.25 * disp)
    # realtime: once per decision (the paper's "each time step" read as a decision); paper and unity: the code's
    # charge of the decision's displacement at each of its 4 physics steps.
    assert charged == pytest.approx({"realtime": 1.0, "paper": 4.0, "unity": 4.0}, rel=1e-4)


def test_truncation_at_decision_1000(rolled):
    _, done, trunc, _, _ = rolled
    assert float(done[:999].sum()) == 0.0 and bool(done[999].all())
    assert bool(trunc[999].all()) and float(trunc[:999].sum()) == 0.0  # brax: done with truncation=1 bootstraps,
    # it is not a terminal state


# ---------------------------------------------------------------------------------------------- sequences
def _draw_chain(env, key, n):
    """`n` successive (active, next) pairs of one episode through the env's own draw functions."""
    active, nxt, pos = env._first_targets(key)

    def body(carry, k):
        _, nxt, pos = carry
        a, b, p = env._advance(k, nxt, pos)
        return (a, b, p), a

    _, seq = jax.lax.scan(body, (active, nxt, pos), jax.random.split(jax.random.fold_in(key, 1), n))
    return jnp.concatenate([active[None], seq])


@pytest.mark.parametrize("probs", [None, (0.4, 0.3, 0.2, 0.1)])
def test_no_repeats_and_target_frequencies(probs):
    env = envs.make("sequential_reacher", target_probs=probs)
    seqs = np.asarray(jax.jit(jax.vmap(lambda k: _draw_chain(env, k, 200)))(
        jax.random.split(jax.random.PRNGKey(0), 200)))
    assert not np.any(seqs[:, 1:] == seqs[:, :-1]), "a target followed itself"
    p = np.full(4, 0.25) if probs is None else np.asarray(probs)
    # Transition probabilities: P(j | i) = p_j / (1 - p_i) for j != i.
    for i in range(4):
        following = seqs[:, 1:][seqs[:, :-1] == i]
        expected = np.where(np.arange(4) == i, 0.0, p / (1 - p[i]))
        counts = np.bincount(following, minlength=4)
        keep = expected > 0
        res = stats.chisquare(counts[keep], expected[keep] * counts.sum())
        assert res.pvalue > 1e-3, (i, counts, expected)
    # First targets follow p.
    first = np.bincount(seqs[:, 0], minlength=4)
    assert stats.chisquare(first, p * first.sum()).pvalue > 1e-3


def test_deterministic_sequence_repeats():
    seq = (0, 2, 1, 3, 2, 0, 3, 1, 0, 1)
    env = envs.make("sequential_reacher", sequence=seq)
    drawn = np.asarray(_draw_chain(env, jax.random.PRNGKey(5), 30))
    start = seq.index(int(drawn[0]))
    phase = [k for k in range(len(seq)) if all(seq[(k + j) % 10] == drawn[j] for j in range(31))]
    assert phase, f"{drawn} is not the cycle {seq}"
    del start


@pytest.fixture(scope="module")
def short_episodes():
    """4 envs whose episodes last 3 decisions, batched and auto-reset as the training loop steps them (one compiled
    step for both auto-reset tests)."""
    w = wrap_for_training(envs.make("sequential_reacher", episode_length=3), 4)
    return jax.jit(w.reset), jax.jit(w.step)


def test_autoreset_redraws_target_sequences(short_episodes):
    reset, step = short_episodes
    s = reset(jax.random.PRNGKey(0))
    firsts = [np.asarray(s.info["active"])]
    for _ in range(3 * 12):
        s = step(s, jnp.zeros((4, 4)))
        if bool(s.done.all()):
            firsts.append(np.asarray(s.info["active"]))
            assert float(s.metrics["ep_length"][0]) == 3.0  # metrics are the finished episode's
            assert int(s.info["t"][0]) == 0                  # physics/info are the new episode's
    firsts = np.stack(firsts)  # [episodes, envs]
    assert firsts.shape[0] == 13
    # brax's cached reset would give every episode of an env the same first target.
    assert all(len(set(firsts[:, e])) > 1 for e in range(4))


def test_autoreset_keeps_penalty_coefficient(short_episodes):
    reset, step = short_episodes
    s = reset(jax.random.PRNGKey(0))
    coef = jnp.array([0.5, 0.0, 0.25, 1.0], jnp.float32)
    s = s.replace(info=dict(s.info, **{LOOP: dict(s.info[LOOP], penalty_coef=coef)}))
    for _ in range(3):
        s = step(s, jnp.zeros((4, 4)))
    assert bool(s.done.all())
    np.testing.assert_allclose(s.info[LOOP]["penalty_coef"], coef)


def test_episode_statistics(rolled, env):
    """The episode statistics at the end of the 1000-decision episode against the per-decision values."""
    _, done, _, rewards, m = rolled
    last = {k: v[-1] for k, v in m.items()}
    np.testing.assert_allclose(last["ep_return"], rewards.sum(0), rtol=1e-5)
    np.testing.assert_allclose(last["ep_touches"], m["touched"].sum(0))
    np.testing.assert_allclose(last["ep_distance_moved"], m["displacement"].mean(0), rtol=1e-5)
    np.testing.assert_allclose(last["ep_distance_to_optimal"], m["dist_optimal"].mean(0), rtol=1e-5)
    isi = m["isi"]
    want = (m["dist_optimal"] * isi).sum(0) / np.maximum(isi.sum(0), 1)
    np.testing.assert_allclose(last["ep_isi_distance_to_optimal"], want, rtol=1e-5)
    assert m["touched"].sum() > 0 and isi.sum() > 0  # random arms touch now and then: the ISI terms are exercised
    assert {f"ep_{s.name}" for s in episode_stats_of(env)} <= set(last)


# ---------------------------------------------------------------------------------------------- registry
def test_registry_errors_name_the_valid_values():
    with pytest.raises(ValueError, match="unknown env 'reachr'.*sequential_reacher"):
        envs.make("reachr")
    with pytest.raises(ValueError, match="unknown preset 'papr'.*paper.*unity"):
        envs.make("sequential_reacher", preset="papr")
    with pytest.raises(ValueError, match="unknown field.*isii.*valid fields"):
        envs.make("sequential_reacher", isii=3)
    with pytest.raises(ValueError, match="repeats a target immediately"):
        envs.make("sequential_reacher", sequence=(0, 1, 1, 2))
    with pytest.raises(ValueError, match="wraps around"):
        envs.make("sequential_reacher", sequence=(0, 1, 2, 0))
    with pytest.raises(ValueError, match="summing to 1"):
        envs.make("sequential_reacher", target_probs=(0.5, 0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="move_penalty_per"):
        envs.make("sequential_reacher", move_penalty_per="second")


def test_sparse_mass_matrix_is_the_same_physics_to_float_rounding(env, fns):
    """`jacobian='sparse'` (MJX's own LDL factorisation instead of a library Cholesky and two triangular solves per
    physics step): from the same state, every decision's joint angles and velocities equal the default's to
    float32 rounding. Free-running trajectories of this chaotic arm part at that rounding's growth (measured:
    4e-7 after 10 random full-torque decisions, 6e-5 after 100), so the check is one decision at a time."""
    sparse = envs.make("sequential_reacher", jacobian="sparse")
    assert env.mj_model.opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO  # the default program is unchanged
    assert sparse.mj_model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    reset, step = fns
    step_sparse = jax.jit(sparse.step)
    template = jax.jit(sparse.reset)(jax.random.PRNGKey(0)).pipeline_state  # the sparse layout of mjx.Data
    state = reset(jax.random.PRNGKey(0))
    actions = jax.random.uniform(jax.random.PRNGKey(1), (30, env.action_size), minval=-1.0, maxval=1.0)
    for a in actions:
        data = state.pipeline_state
        same = state.replace(pipeline_state=template.replace(qpos=data.qpos, qvel=data.qvel, time=data.time))
        state, other = step(state, a), step_sparse(same, a)
        np.testing.assert_allclose(np.asarray(other.pipeline_state.qpos), np.asarray(state.pipeline_state.qpos),
                                   atol=1e-5, rtol=0)
        np.testing.assert_allclose(np.asarray(other.pipeline_state.qvel), np.asarray(state.pipeline_state.qvel),
                                   atol=1e-4, rtol=0)
        np.testing.assert_allclose(float(other.reward), float(state.reward), atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="jacobian must be one of auto, dense, sparse, got 'spars'"):
        envs.make("sequential_reacher", jacobian="spars")


def test_presets_are_the_frame_readings_and_the_old_values():
    paper, unity, realtime = (envs.make_config("sequential_reacher", p) for p in ("paper", "unity", "realtime"))
    # 250 and 50 rendered frames at 16.7 physics steps per frame (mlagents-learn's time_scale 20, 60 fps).
    assert (paper.isi, paper.isi_decisions) == (4167, 1042) and (unity.isi, unity.isi_decisions) == (833, 209)
    assert (realtime.isi, realtime.isi_decisions) == (250, 63)
    assert (paper.move_penalty_per, unity.move_penalty_per, realtime.move_penalty_per) == (
        "physics_step", "physics_step", "decision")
    assert (paper.isi_carry_over, unity.isi_carry_over, realtime.isi_carry_over) == (True, True, False)
    assert (paper.hand_obs, unity.hand_obs, realtime.hand_obs) == ("true", "constant", "true")
    assert paper.torque_scale == unity.torque_scale == realtime.torque_scale == 50.0
    from sra.envs.reacher import FRAME_PHYSICS_STEPS
    assert round(250 * FRAME_PHYSICS_STEPS) == 4167 and round(50 * FRAME_PHYSICS_STEPS) == 833


# ---------------------------------------------------------------------------------------------- brax
def test_brax_ppo_trains_on_the_env(monkeypatch):
    """brax's own wrappers and PPO drive the env (interop, not performance). The arm steps with its hand-derived
    dynamics here (`dynamics='analytic'`: the same `mjx.Data` state, a third of MJX's compile time per program,
    and brax compiles several): what brax relies on is the env's interface and state, not how its physics is
    computed; tests/test_hinge_chain.py checks that physics against MJX."""
    from brax.envs.wrappers import training as brax_training
    from brax.training.agents.ppo import train as brax_ppo

    # brax 0.14.2 calls jax.device_put_replicated, removed in jax 0.10: this shim (test only) restores it.
    if not hasattr(jax, "device_put_replicated"):
        def device_put_replicated(x, devices):
            return jax.tree.map(lambda a: jax.device_put_sharded([a] * len(devices), devices)
                                if hasattr(jax, "device_put_sharded") else jnp.stack([a] * len(devices)), x)
        monkeypatch.setattr(jax, "device_put_replicated", device_put_replicated, raising=False)

    env = envs.make("sequential_reacher", episode_length=20, dynamics="analytic")
    wrapped = brax_training.wrap(env, episode_length=20)
    s = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    assert s.obs.shape == (2, 37)

    @jax.jit
    def roll(s):
        def body(s, _):
            s = wrapped.step(s, jnp.zeros((2, 4)))
            return s, s.done
        return jax.lax.scan(body, s, None, length=45)

    _, done = roll(s)
    # brax's cached auto-reset does not reset the env's info; episodes must still end only at the limit.
    assert np.flatnonzero(np.asarray(done[:, 0])).tolist() == [19, 39]
    _, params, metrics = brax_ppo.train(
        environment=env, num_timesteps=640, episode_length=20, num_envs=8, batch_size=8,
        num_minibatches=2, unroll_length=5, num_updates_per_batch=1, num_evals=2, seed=0,
        normalize_observations=True)
    assert np.isfinite(float(metrics["eval/episode_reward"]))
    assert params is not None
