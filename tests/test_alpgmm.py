"""ALP-GMM (sra.goals.alpgmm): the jitted EM against scikit-learn, masking, the nearest-neighbour ALP against a
NumPy reference, ALP-weighted sampling, jit(vmap) over learners, the registry and the training loop (traced),
and validation. Tiny sizes; every program is compiled once per module."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sra import goals as G
from sra.goals import alpgmm as A
from sra.goals.samplers import _baseline_stats

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

LOWER, UPPER = np.zeros(2), np.ones(2)
CFG = A.AlpGmmConfig(n_components=3, em_iterations=5, window=16, history=12, bootstrap=4)
N = 10  # batch size of every update below


def _batch(seed, n=N, d=2):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 1, (n, d)).astype(np.float32), rng.uniform(-1, 0, n).astype(np.float32)


@pytest.fixture(scope="module")
def upd():
    return jax.jit(A.update)


@pytest.fixture(scope="module")
def state0():
    return A.init(CFG, LOWER, UPPER)


def _leaves_close(a, b, atol=0.0):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=atol, rtol=0)


# ------------------------------------------------------------------------------------------------ EM


def test_em_fit_matches_sklearn():
    """3 well-separated blobs in 3-D goal space with an ALP column, 16 masked garbage rows: the jitted fit
    (seeded, 100 EM iterations, full covariances) finds sklearn's means, weights and covariances, for 3 seeds."""
    mixture = pytest.importorskip("sklearn.mixture")
    rng = np.random.default_rng(0)
    centres, alps = np.array([[0.2, 0.2, 0.2], [0.8, 0.3, 0.5], [0.4, 0.8, 0.8]]), [0.1, 0.5, 0.02]
    pts = np.vstack([np.hstack([c + 0.04 * rng.standard_normal((80, 3)),
                                np.abs(a + 0.02 * rng.standard_normal((80, 1)))])
                     for c, a in zip(centres, alps)]).astype(np.float32)
    pts = pts[rng.permutation(len(pts))]
    x = np.vstack([pts, rng.uniform(50, 60, (16, 4)).astype(np.float32)])
    mask = np.arange(len(x)) < len(pts)
    sk = mixture.GaussianMixture(n_components=3, covariance_type="full", reg_covar=1e-6, random_state=0).fit(pts)
    fit = jax.jit(A.fit, static_argnums=(4, 5))
    for seed in range(3):
        g = fit(jax.random.PRNGKey(seed), x, mask, A.empty_gmm(3, 4), 100, 1e-6)
        means = np.asarray(g.means)
        match = [int(np.argmin(((means - m) ** 2).sum(1))) for m in sk.means_]
        assert sorted(match) == [0, 1, 2], (seed, means)
        np.testing.assert_allclose(means[match], sk.means_, atol=1e-3)
        np.testing.assert_allclose(np.asarray(g.weights)[match], sk.weights_, atol=1e-3)
        np.testing.assert_allclose(np.asarray(g.covs)[match], sk.covariances_, atol=1e-4)


# ------------------------------------------------------------------------------------------------ update


def test_masked_entries_change_nothing(upd, state0):
    """An update whose batch carries invalid rows equals the update with those rows left out (and valid=None
    equals an all-valid mask)."""
    s = upd(state0, *_batch(1), None, np.ones(N, bool))  # 10 attempts: past the bootstrap, fitted
    g, c = _batch(2)
    keep = np.array([1, 0, 1, 1, 0, 1, 0, 1, 1, 0], bool)  # 6 valid
    garbage_g, garbage_c = np.where(keep[:, None], g, 0.5), np.where(keep, c, 7.0)
    masked = upd(s, garbage_g, garbage_c, None, keep)
    without = upd(s, g[keep], c[keep], None, np.ones(6, bool))
    _leaves_close(masked, without)
    assert int(masked.n_seen) == 16 and int(masked.n_fits) == 2
    _leaves_close(upd(s, g, c, None, np.zeros(N, bool)), s)  # nothing valid: no insertion, no refit
    _leaves_close(upd(s, g, c), upd(s, g, c, None, np.ones(N, bool)))


def _ref_alps(goals, comps, batches, history):
    """ALPs of attempts fed in `batches` (lists of indices) as documented: the pool of an attempt is the last
    `history` attempts before its batch plus its batch's earlier ones; 0 while the pool holds < 6."""
    seen, out = [], {}
    for batch in batches:
        before = seen[-history:]
        for k, i in enumerate(batch):
            pool = before + batch[:k]
            if len(pool) < 6:
                out[i] = 0.0
            else:
                j = pool[int(np.argmin([np.sum((goals[i] - goals[p]) ** 2) for p in pool]))]
                out[i] = abs(comps[i] - comps[j])
        seen += batch
    return out


def test_alp_is_distance_to_nearest_earlier_competence(upd, state0):
    """ALP = |c − c of the nearest earlier goal| (0 for the first 6 attempts), against a NumPy reference, over a
    history that wraps (capacity 12) and a batch with invalid rows; the window holds [goal, ALP] in order."""
    g1, c1 = _batch(3)
    g2, c2 = _batch(4)
    valid2 = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1], bool)
    goals, comps = np.vstack([g1, g2]), np.concatenate([c1, c2])
    ref = _ref_alps(goals, comps, [list(range(10)), [10 + i for i in range(10) if valid2[i]]], CFG.history)
    s1 = upd(state0, g1, c1, None, np.ones(N, bool))
    np.testing.assert_allclose(np.asarray(A.alp(s1, g2, c2, valid2))[valid2], [ref[10 + i] for i in range(10)
                                                                                if valid2[i]], atol=1e-6)
    s2 = upd(s1, g2, c2, None, valid2)
    order = sorted(ref)  # the 18 valid attempts: the window (16) keeps the last 16, oldest at win_next
    win = np.roll(np.asarray(s2.win_points), -int(s2.win_next), axis=0)
    np.testing.assert_allclose(win[:, :2], goals[order[-16:]], atol=0)
    np.testing.assert_allclose(win[:, 2], [ref[i] for i in order[-16:]], atol=1e-6)
    assert np.all(win[:4, 2] == 0) and win[4, 2] > 0  # attempts 2..5 had < 6 earlier ones, attempt 6 has 6
    assert int(s2.hist_count) == 12 and int(s2.n_dropped) == 18 - 12
    assert A.stats(s2)["capacity_hits"] == 6 and A.stats(s2)["points_inserted"] == 18
    # A third batch looks back on the wrapped history: only the last 12 attempts.
    g3, c3 = _batch(5)
    goals, comps = np.vstack([goals, g3]), np.concatenate([comps, c3])
    ref = _ref_alps(goals, comps, [order, list(range(20, 30))], CFG.history)
    np.testing.assert_allclose(np.asarray(A.alp(s2, g3, c3)), [ref[i] for i in range(20, 30)], atol=1e-6)


# ------------------------------------------------------------------------------------------------ sampling


@pytest.fixture(scope="module")
def draw():
    return jax.jit(A.sample, static_argnums=2)


def _hand_fitted(alp_coords, weights=(0.1, 0.45, 0.45), n_seen=100):
    """A state whose mixture is set by hand: three tight components in the unit square, one wide."""
    s = A.init(CFG, LOWER, UPPER)
    means = np.array([[0.2, 0.2, 0], [0.8, 0.2, 0], [0.5, 0.8, 0]], np.float32)
    means[:, 2] = alp_coords
    covs = np.stack([np.diag([0.02**2, 0.02**2, 0.01**2])] * 2 + [np.diag([0.5**2, 0.5**2, 0.01**2])])
    return s.replace(weights=jnp.asarray(weights, jnp.float32), means=jnp.asarray(means),
                     covs=jnp.asarray(covs, jnp.float32), n_seen=jnp.asarray(n_seen, jnp.int32),
                     n_fits=jnp.asarray(1, jnp.int32))


def test_sampling_follows_alp_not_weight(draw):
    """Components are chosen by the ALP coordinate of their means, not by their weights: with component 0 the
    only one with ALP (and the smallest weight), ~80 % of goals land on it (the rest uniform, random_ratio 0.2);
    all ALPs 0 choose uniformly; before the bootstrap every goal is uniform. Goals always stay in the box."""
    n = 4000
    near = lambda goals, k: np.linalg.norm(goals - np.array([[0.2, 0.2], [0.8, 0.2]])[k], axis=1) < 0.1  # noqa: E731
    goals = np.asarray(draw(jax.random.PRNGKey(0), _hand_fitted([0.5, 0.0, 0.0]), n, None))
    assert np.all((goals >= LOWER) & (goals <= UPPER))
    assert 0.76 < near(goals, 0).mean() < 0.86 and near(goals, 1).mean() < 0.03
    flat = np.asarray(draw(jax.random.PRNGKey(1), _hand_fitted([0.0, 0.0, 0.0]), n, None))
    assert np.all((flat >= LOWER) & (flat <= UPPER))  # the wide component's draws are clipped into the box
    assert abs(near(flat, 0).mean() - near(flat, 1).mean()) < 0.05 and near(flat, 1).mean() > 0.2
    assert np.any(flat == 0.0) or np.any(flat == 1.0)
    early = np.asarray(draw(jax.random.PRNGKey(2), _hand_fitted([0.5, 0.0, 0.0], n_seen=CFG.bootstrap - 1), n, None))
    assert near(early, 0).mean() < 0.06
    np.testing.assert_allclose(np.asarray(A.component_probabilities(_hand_fitted([0.3, 0.1, 0.0]))), [0.75, 0.25, 0])


def test_learns_where_progress_is():
    """End to end on a toy task: competence rises over time only in the left half (x < 0.5); after 8 rounds of
    10 attempts the mixture's draws go mostly there (uniform: 50 %; over 16 seeds this setup gave 82 % to 94 %)."""
    cfg = dataclasses.replace(CFG, n_components=4, window=32, history=64, em_iterations=10, bootstrap=16,
                              random_ratio=0.0)
    s = A.init(cfg, LOWER, UPPER)
    update, sample = jax.jit(A.update), jax.jit(A.sample, static_argnums=2)
    key = jax.random.PRNGKey(0)
    for t in range(8):
        key, k1, k2 = jax.random.split(key, 3)
        g = np.asarray(jax.random.uniform(k1, (N, 2)))
        noise = 0.02 * np.asarray(jax.random.normal(k2, (N,)))
        c = np.where(g[:, 0] < 0.5, -1.0 + 0.12 * t, -1.0) + noise
        s = update(s, g, c, None, np.ones(N, bool))
    goals = np.asarray(sample(jax.random.PRNGKey(9), s, 500, None))
    assert (goals[:, 0] < 0.5).mean() > 0.75


def test_warm_start_continues_from_the_previous_fit(upd, state0):
    """Default: every fit is seeded afresh (TeachMyAgent's warm_start=False), so it depends on the window and
    the key only; warm_start=True starts EM from the previous fit."""
    s1 = upd(state0, *_batch(6), None, np.ones(N, bool))
    g, c = _batch(7)
    cold = upd(s1, g, c, None, np.ones(N, bool))
    mask = np.arange(CFG.window) < int(cold.win_count)
    _, sub = jax.random.split(s1.key)
    fit = jax.jit(A.fit, static_argnums=(4, 5))
    fresh = fit(sub, cold.win_points, mask, A.empty_gmm(3, 3), CFG.em_iterations, CFG.reg_covar)
    _leaves_close(cold.gmm, fresh, atol=1e-5)
    warm_cfg = dataclasses.replace(CFG, warm_start=True)
    warm = jax.jit(A.update)(s1.replace(config=warm_cfg), g, c, None, np.ones(N, bool))
    resumed = fit(sub, cold.win_points, mask, s1.gmm, CFG.em_iterations, CFG.reg_covar)
    _leaves_close(warm.gmm, resumed, atol=1e-5)


# ------------------------------------------------------------------------------------------------ vmap, registry


def test_jit_vmap_over_two_learners(upd, state0):
    """jit(vmap(...)) over 2 learners with their own data: each learner's state equals its own unbatched update,
    and sampling gives [2, n, D] goals in the box."""
    states = jax.vmap(lambda _: A.init(CFG, LOWER, UPPER))(jnp.arange(2))
    b = [_batch(10), _batch(11)]
    g, c = np.stack([b[0][0], b[1][0]]), np.stack([b[0][1], b[1][1]])
    valid = np.ones((2, N), bool)
    vupd = jax.jit(jax.vmap(A.update, in_axes=(0, 0, 0, None, 0)))
    states = vupd(vupd(states, g, c, None, valid), g[::-1], c[::-1], None, valid)
    for i in range(2):
        alone = upd(upd(state0, g[i], c[i], None, valid[i]), g[1 - i], c[1 - i], None, valid[i])
        _leaves_close(jax.tree.map(lambda x: x[i], states), alone, atol=1e-5)
    assert not np.allclose(states.means[0], states.means[1])
    goals = jax.jit(jax.vmap(A.sample, in_axes=(0, 0, None, None)), static_argnums=2)(
        jax.random.split(jax.random.PRNGKey(0), 2), states, 64, None)
    assert goals.shape == (2, 64, 2) and np.all((np.asarray(goals) >= 0) & (np.asarray(goals) <= 1))


def test_registered_with_the_common_interface():
    assert "alpgmm" in G.SAMPLERS and "alpgmm" in G.sampler_names()
    s = G.make_sampler("alpgmm", LOWER, UPPER, None, G.SaggConfig(dim=2))
    assert s.kind == "alpgmm" and s.init().config == A.AlpGmmConfig()
    st = s.stats(s.init())
    assert set(st) == set(_baseline_stats(None)) and int(st["n_leaves"]) == 6
    assert all(v.shape == () and v.dtype == jnp.int32 for v in st.values())
    custom = A.make_factory(CFG)(LOWER, UPPER)
    assert custom.init().config == CFG
    goals = custom.sample(jax.random.PRNGKey(0), custom.init(), 8)  # params may be left out, as for the others
    assert goals.shape == (8, 2)


def test_trains_in_the_loop_traced():
    """The curriculum drives it inside the trainer (init and one chunk, traced): alone and under 'switch'."""
    from sra.config import preset
    from sra.loop import cached_trainer
    for goals, extra in (("alpgmm", {}), ("switch", {"switch_samplers": ("sagg", "alpgmm")})):
        cfg, h = preset("tiny", env="point_mass", goals=goals, total_steps=256, **extra)
        trainer = cached_trainer(cfg)
        state = jax.eval_shape(trainer.init, h, jax.random.PRNGKey(0))
        _, metrics = jax.eval_shape(lambda s: trainer.run_chunk(s, h, 2, 0), state)
        assert metrics["goal_points"].shape == (2,)


# ------------------------------------------------------------------------------------------------ validation


@pytest.mark.parametrize("field, value, message", [
    ("n_components", 0, "n_components=0 must be an integer >= 1"),
    ("em_iterations", 2.5, "em_iterations=2.5 must be an integer >= 1"),
    ("window", 2, "window=2 must be >= n_components=3"),
    ("history", 0, "history=0 must be an integer >= 1"),
    ("bootstrap", -1, "bootstrap=-1 must be an integer >= 0"),
    ("random_ratio", 1.5, "random_ratio=1.5 must be a number in [0, 1]"),
    ("reg_covar", 0.0, "reg_covar=0.0 must be a finite number > 0"),
    ("warm_start", "yes", "warm_start='yes' must be True or False"),
])
def test_bad_config_raises_one_line(field, value, message):
    with pytest.raises(ValueError, match=re.escape(message)) as err:
        dataclasses.replace(CFG, **{field: value})
    assert "\n" not in str(err.value) and str(err.value).startswith(f"AlpGmmConfig.{field}=")
    assert CFG.validate() is None


# ------------------------------------------------------------------------------------------------ float32 numerics
def test_psd_cholesky_is_the_plain_factor_where_that_works_and_finite_where_it_does_not():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(5, 4, 4)).astype(np.float32)
    pd = jnp.asarray(a @ np.swapaxes(a, 1, 2) + np.eye(4, dtype=np.float32))
    np.testing.assert_array_equal(np.asarray(A.psd_cholesky(pd)), np.asarray(jnp.linalg.cholesky(pd)))
    # Variance ~50 in three directions and, in a fourth, a hair below 0: what float32 rounding (~1e-7 x 50 per
    # entry) makes of a covariance whose fourth variance is reg_covar (1e-6). The plain factor is NaN.
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    flat = jnp.asarray((q * np.array([80.0, 60.0, 40.0, -1e-4])) @ q.T, jnp.float32)
    assert not np.isfinite(np.asarray(jnp.linalg.cholesky(flat))).all()
    chol = np.asarray(A.psd_cholesky(flat), np.float64)
    assert np.isfinite(chol).all()
    np.testing.assert_allclose(chol @ chol.T, np.asarray(flat, np.float64), atol=2e-3)


def test_a_window_squeezed_onto_faces_and_arcs_never_gives_nan_goals():
    """The goal box of the arm, with goals piled on its faces (clipped draws) and on an arc: the window's
    components lie on planes and lines, where float32 covariances stop being positive definite. Before
    `psd_cholesky` the mixture went NaN within 1,200 attempts for 4 of these 10 seeds (3 of them below), and every
    goal sampled from it was NaN: a learner's observations, then its PPO loss (issue 22's GPU run, ALP-GMM seed 4,
    update 440)."""
    cfg = A.AlpGmmConfig()
    lo, hi = np.array([-16.0, -16.0, -20.0]), np.array([16.0, 16.0, 4.0])
    upd, draw = jax.jit(A.update), jax.jit(A.sample, static_argnums=2)
    for seed in (0, 4, 5):
        rng = np.random.default_rng(seed)
        n = 1200
        g = rng.uniform(lo, hi, (n, 3)).astype(np.float32)
        g[rng.random(n) < 0.6, 2] = 4.0
        g[rng.random(n) < 0.4, 0] = 16.0
        t, arc = rng.uniform(0, 2 * np.pi, n), rng.random(n) < 0.5
        g[arc] = np.stack([12 * np.cos(t[arc]), 12 * np.sin(t[arc]), np.full(arc.sum(), -3.0)], -1)
        c = (-rng.random(n) * 0.01 - 0.9).astype(np.float32)
        state = A.init(cfg, lo, hi)
        for i in range(0, 780, 60):
            state = upd(state, jnp.asarray(g[i:i + 60]), jnp.asarray(c[i:i + 60]))
            goals = np.asarray(draw(jax.random.PRNGKey(i), state, 256))
            assert np.isfinite(goals).all() and (goals >= lo - 1e-6).all() and (goals <= hi + 1e-6).all(), (seed, i)
        assert all(np.isfinite(np.asarray(x)).all() for x in (state.weights, state.means, state.covs)), seed
        assert int(state.n_fits) > 0
