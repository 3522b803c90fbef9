"""sra.babbling: the goal-babbling environments, memory, models and strategies (issue 15)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sra import babbling as B
from sra.babbling import memory as M

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

N_ACTIONS, EVAL_EVERY, SEEDS = 60, 20, (0, 1)


@pytest.fixture(scope="module")
def arm():
    return B.make_arm("low_dimensional")


@pytest.fixture(scope="module")
def tests_s(arm):
    return arm.sample_reachable(jax.random.PRNGKey(12345), 16)


@pytest.fixture(scope="module")
def study(arm, tests_s):
    """Every strategy × 2 seeds, one program (one compile shared by the tests below)."""
    ev = B.both_errors(arm, tests_s, micro=2)
    return B.run_study(arm, B.STRATEGIES, ev, SEEDS, N_ACTIONS, EVAL_EVERY, record_tree=True)


# ------------------------------------------------------------------------------------------------ environments


def test_arm_forward_kinematics_by_hand():
    lengths = np.asarray([0.5, 0.3, 0.2])
    angles = np.asarray([0.3, -0.7, 1.1])
    a1, a2, a3 = 0.3, 0.3 - 0.7, 0.3 - 0.7 + 1.1
    by_hand = [0.5 * math.cos(a1) + 0.3 * math.cos(a2) + 0.2 * math.cos(a3),
               0.5 * math.sin(a1) + 0.3 * math.sin(a2) + 0.2 * math.sin(a3)]
    np.testing.assert_allclose(B.forward_kinematics(jnp.asarray(angles), jnp.asarray(lengths)), by_hand, rtol=1e-6)
    pts = B.joint_positions(jnp.asarray(angles), jnp.asarray(lengths))
    np.testing.assert_allclose(pts[0], [0, 0]); np.testing.assert_allclose(pts[-1], by_hand, rtol=1e-6)


def test_arm_presets_are_explautos():
    # explauto/environment/simple_arm/__init__.py: lengths l_i = l_{i-1}/ratio normalised; hd arms: 50 joints ±π/12
    np.testing.assert_allclose(B.arm_lengths(3, 3.0), np.asarray([9, 3, 1]) / 13)
    hd = B.make_arm("high_dim_high_s_range")
    assert hd.n_joints == 50 and hd.m_max == pytest.approx(math.pi / 12) and hd.s_lower == (-2.0, -2.0)
    np.testing.assert_allclose(hd.lengths, np.full(50, 1 / 50))
    # stretched arm: the hand at (1, 0); clipping of commands and of outcomes into their boxes
    assert np.allclose(hd.hand(jnp.zeros(50)), [1, 0], atol=1e-6)
    low = B.make_arm("low_dimensional", noise=0.0)
    assert np.allclose(low.hand(jnp.full(3, 9.0)), low.hand(jnp.full(3, math.pi / 3)))
    s = low.execute(jax.random.PRNGKey(0), jnp.asarray([math.pi / 3, math.pi / 3, math.pi / 3]))
    assert np.all(s >= low.s_lower_array) and np.all(s <= low.s_upper_array)


def test_arm_noise_and_test_set(arm):
    m = jnp.asarray([0.2, -0.1, 0.4])
    keys = jax.random.split(jax.random.PRNGKey(0), 4000)
    s = jax.vmap(arm.execute, (0, None))(keys, m)
    assert np.std(np.asarray(s) - np.asarray(arm.hand(m)), axis=0) == pytest.approx([0.02, 0.02], rel=0.1)
    t = arm.sample_reachable(jax.random.PRNGKey(1), 2000)
    assert bool(arm.reachable(t).all()) and 0.6 < float(jnp.mean(jnp.linalg.norm(t, axis=-1))) < 0.73  # E|r| = 2/3


def test_walker_outcome_is_the_primitive_env():
    """The outcome of a command is the primitive walker's step from its reset state (`outcome` steps `_rest`):
    `_rest`'s physics is a fresh episode's whatever the key (no reset noise; the key draws only the task's goal),
    and `execute` equals the env's own step from a reset of another key."""
    from sra.babbling.envs import WalkerOutcome
    w = WalkerOutcome()
    fresh = jax.jit(w.env.reset)(jax.random.PRNGKey(5))
    for a, b in zip(jax.tree.leaves(w._rest.pipeline_state), jax.tree.leaves(fresh.pipeline_state)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    m = jnp.concatenate([jnp.zeros(8), 0.8 * jnp.ones(8), jnp.linspace(-1, 1, 8)])
    execute = jax.jit(lambda m: w.execute(jax.random.PRNGKey(0), m))
    s = np.asarray(execute(m))
    direct = jax.jit(lambda s0, m: w.env.step(s0, m).metrics["outcome"])(fresh, m)  # the env itself, another key
    np.testing.assert_allclose(s, direct, atol=1e-5)  # deterministic: the key does not matter
    assert np.all((s >= w.s_lower_array) & (s <= w.s_upper_array)) and np.linalg.norm(s) > 0.05  # it moved
    assert w.m_dim == 24 and np.allclose(execute(jnp.zeros(24)), 0, atol=0.05)  # standing still: no outcome


# ------------------------------------------------------------------------------------------------ memory and models


def test_nearest_neighbour_matches_brute_force():
    rng = np.random.default_rng(0)
    mem = M.memory_init(64, 3, 2)
    pts_m, pts_s = rng.normal(size=(40, 3)), rng.normal(size=(40, 2))
    for m, s in zip(pts_m, pts_s):
        mem = M.memory_add(mem, m, s)
    for q in rng.normal(size=(10, 2)):
        i, d2 = M.nearest(mem, jnp.asarray(q, jnp.float32), "s")
        j = np.argmin(((pts_s - q) ** 2).sum(1))
        assert int(i) == j and float(d2) == pytest.approx(((pts_s[j] - q) ** 2).sum(), rel=1e-4, abs=1e-6)
        np.testing.assert_allclose(B.nn_inverse(mem, jnp.asarray(q, jnp.float32)), pts_m[j], rtol=1e-6)
    q = rng.normal(size=3)
    idx, _ = M.k_nearest(mem, jnp.asarray(q, jnp.float32), "m", 5)
    np.testing.assert_array_equal(np.asarray(idx), np.argsort(((pts_m - q) ** 2).sum(1))[:5])
    np.testing.assert_allclose(B.nn_forward(mem, jnp.asarray(q, jnp.float32)), pts_s[np.argmin(((pts_m - q) ** 2).sum(1))],
                               rtol=1e-6)


def test_first_argmin_is_argmin_with_ties_and_empty_slots_and_both_distance_forms_agree():
    d = jnp.asarray([3.0, 1.0, 2.0, 1.0, jnp.inf])
    assert int(M.first_argmin(d)) == int(jnp.argmin(d)) == 1  # the first of two equal minima
    assert int(M.first_argmin(jnp.full((5,), jnp.inf))) == 0  # an empty memory: index 0, as argmin
    rng = np.random.default_rng(1)
    for dim in (2, M.UNROLL_DIMS, M.UNROLL_DIMS + 1):  # the column-by-column sum and the row reduction
        mem = M.memory_init(32, dim, 2)
        pts = rng.normal(size=(20, dim)).astype(np.float32)
        for p in pts:
            mem = M.memory_add(mem, p, np.zeros(2))
        q = rng.normal(size=dim).astype(np.float32)
        d2 = np.asarray(M.sq_distances(mem, jnp.asarray(q), "m"))
        np.testing.assert_allclose(d2[:20], ((pts - q) ** 2).sum(1), rtol=1e-5)
        assert np.isinf(d2[20:]).all() and int(M.nearest(mem, jnp.asarray(q), "m")[0]) == np.argmin(d2)


def test_memory_capacity_is_respected_and_reported():
    mem = M.memory_init(4, 1, 1)
    for i in range(6):
        mem = M.memory_add(mem, [float(i)], [float(i)])
    st = M.stats(mem)
    assert (int(st["size"]), int(st["capacity"]), int(st["dropped"])) == (4, 4, 2)
    assert sorted(np.asarray(mem.m).ravel().tolist()) == [2.0, 3.0, 4.0, 5.0]  # the two oldest overwritten
    i, _ = M.nearest(mem, jnp.asarray([0.0]), "m")
    assert float(mem.m[i, 0]) == 2.0
    assert bool(jnp.isinf(M.nearest(M.memory_init(3, 1, 1), jnp.zeros(1), "s")[1]))  # empty: nothing is near
    kept = M.memory_add(mem, [9.0], [9.0], store=jnp.bool_(False))  # a return to a stored posture: not kept
    assert int(kept.n) == int(mem.n) and np.array_equal(kept.m, mem.m)


def test_local_linear_recovers_a_linear_map():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(2, 5)).astype(np.float32)
    b = np.asarray([0.3, -0.2], np.float32)
    mem = M.memory_init(32, 5, 2)
    for m in rng.normal(size=(20, 5)).astype(np.float32):
        mem = M.memory_add(mem, m, a @ m + b)
    centre = jnp.asarray(rng.normal(size=5), jnp.float32)
    lin = B.local_linear(mem, centre, k=12, ridge=0.0)
    np.testing.assert_allclose(lin.jacobian, a, atol=1e-3)
    np.testing.assert_allclose(lin.offset, a @ np.asarray(centre) + b, atol=1e-3)
    # one pseudo-inverse step reaches any target of the linear map exactly
    target = jnp.asarray([1.0, 2.0])
    step = B.pinv_step(lin.jacobian, target - lin.offset, damping=0.0)
    np.testing.assert_allclose(a @ np.asarray(centre + step) + b, target, atol=1e-3)


# ------------------------------------------------------------------------------------------------ strategies


def test_every_strategy_runs_under_jit_and_vmap(study, arm):
    assert set(study) == set(B.STRATEGIES)
    for name, r in study.items():
        assert r["error"].shape == (len(SEEDS), N_ACTIONS // EVAL_EVERY + 1), name
        assert np.all(np.isfinite(r["error"])) and np.all(np.isfinite(r["reach_error"])), name
        assert r["error"][:, -1].mean() < r["error"][:, 0].mean(), name  # it learned something
        size = r["stats"]["size"][:, -1]
        if name == "sagg_riac":  # its returns to stored postures are not stored again
            assert np.all((size > N_ACTIONS // 4) & (size <= N_ACTIONS)), size
        else:
            assert np.all(size == N_ACTIONS), name
        assert np.all(r["stats"]["dropped"] == 0), name
        goals, aimed = r["goals"], r["aimed"]
        assert goals.shape == (len(SEEDS), N_ACTIONS, 2)
        if name in ("motor", "mcmotor", "riac", "mcriac"):
            assert not aimed.any(), name
        else:
            assert aimed.any(), name
            g = goals[aimed]
            assert np.all(g >= arm.s_lower_array - 1e-6) and np.all(g <= arm.s_upper_array + 1e-6), name
    # the clock opens the motor ranges only as competence progresses; the full algorithm makes attempts
    assert np.all(study["mcsagg"]["stats"]["psi"] >= 0.1) and np.all(study["mcsagg"]["stats"]["psi"] <= 1.0)
    st = study["sagg_riac"]["stats"]
    assert (st["attempts"][:, -1] + st["explorations"][:, -1]).min() >= 1  # reaching ran: attempts ended or surprised


def test_strategy_by_seed_program_equals_separate_runs(study, arm, tests_s):
    ev = B.both_errors(arm, tests_s, micro=2)
    for name in ("goal", "sagg_riac"):
        s = B.make_strategy(name, arm)
        single = jax.jit(lambda k: B.run(arm, s, ev, k, N_ACTIONS, EVAL_EVERY))(jax.random.PRNGKey(SEEDS[1]))
        np.testing.assert_allclose(study[name]["error"][1], single["error"], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(study[name]["goals"][1], single["goals"], rtol=1e-5, atol=1e-6)


def test_maturation_bounds_commands():
    arm = B.make_arm("low_dimensional", noise=0.0)
    s = B.make_strategy("mcmotor", arm)
    st = s.init(jax.random.PRNGKey(0))
    mem = M.memory_init(8, 3, 2)
    ms = jax.vmap(lambda k: s.propose(k, st, mem).m)(jax.random.split(jax.random.PRNGKey(1), 500))
    r = np.asarray(jax.numpy.clip(0.1 * np.linspace(3.0, 1.0, 3), 0, 1)) * arm.m_max  # ψ0 = 0.1, rates 3 → 1
    assert np.all(np.abs(ms) <= r + 1e-6) and np.all(np.abs(ms).max(0) > 0.9 * r)


@pytest.mark.parametrize("call, match", [
    (lambda: B.make_arm("nope"), "unknown arm preset 'nope'; valid: low_dimensional"),
    (lambda: B.make_arm("low_dimensional", joints=3), "unknown PlanarArm field"),
    (lambda: B.PlanarArm(n_joints=0), "n_joints=0"),
    (lambda: B.PlanarArm(s_lower=(1.0, 1.0), s_upper=(0.0, 2.0)), "s_lower < s_upper"),
    (lambda: B.make_strategy("greedy", B.make_arm()), "unknown babbling strategy 'greedy'; valid: motor"),
    (lambda: B.StrategyConfig(competence="cosine"), "competence='cosine' is unknown"),
    (lambda: B.SaggRiacConfig(max_micro=0), "max_micro=0"),
    (lambda: B.check_budget(100, 30), "multiple of eval_every=30"),
    (lambda: B.check_budget(100, 10, capacity=1), "capacity=1"),
    (lambda: M.memory_init(0, 2, 2), "capacity=0"),
    (lambda: M.k_nearest(M.memory_init(4, 1, 1), jnp.zeros(1), "m", 5), "k=5"),
    (lambda: M.nearest(M.memory_init(4, 1, 1), jnp.zeros(1), "q"), "space='q' is unknown"),
])
def test_bad_parameters_give_clear_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_sagg_riac_fits_its_local_model_once_per_action(arm):
    # propose's local linear fit (on the memory before the pair is stored, at the current posture) is the one
    # learn's surprise test needs: it is carried in the Proposal, not refitted
    s = B.make_strategy("sagg_riac", arm)
    mem = M.memory_init(16, 3, 2)
    for k, m in zip(jax.random.split(jax.random.PRNGKey(2), 10), jax.random.uniform(jax.random.PRNGKey(3), (10, 3))):
        mem = M.memory_add(mem, m, arm.execute(k, m))
    st = s.init(jax.random.PRNGKey(0)).replace(fresh=jnp.bool_(False), goal=jnp.asarray([0.3, 0.5]))  # reaching
    prop = jax.jit(s.propose)(jax.random.PRNGKey(1), st, mem)
    lin = B.local_linear(mem, st.theta, 8, ridge=1e-3)  # k = 2·Dm + 2, the default ridge
    np.testing.assert_allclose(prop.expected, lin.offset + lin.jacobian @ (prop.m - st.theta), rtol=1e-5, atol=1e-6)
    learn = jax.jit(s.learn)
    assert int(learn(st, mem, prop, prop.expected).explorations) == 0  # landed where expected: no surprise
    assert int(learn(st, mem, prop, prop.expected + 0.5).explorations) == 1  # far from it: exploration phase
