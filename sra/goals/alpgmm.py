"""ALP-GMM (Portelas, Colas, Hofmann & Oudeyer 2019): goals from a Gaussian mixture fitted to recent
(goal, absolute learning progress) points, each component chosen in proportion to its learning progress. Pure,
jittable and vmappable like the other samplers (`sra.goals.samplers.Sampler`); its state lives in the training
state, so vmapping training over learners gives each learner its own mixture.

The algorithm, as the reference implementation (TeachMyAgent's `teachers/algos/alp_gmm.py`) runs it:

- **ALP** of a finished attempt at goal g with competence c: |c − c'|, with c' the competence of the attempt
  whose goal was nearest to g (Euclidean) among all earlier attempts; 0 while at most 5 earlier attempts exist
  (TeachMyAgent's `if len(self.alp_knn) > 5`).
- **Fit**: a Gaussian mixture over the points [g, ALP] (D + 1 dimensions) of the last `window` attempts.
- **Sample**: with probability `random_ratio`, or before `bootstrap` attempts have been seen, a goal uniform in
  the box; otherwise a component chosen with probability proportional to the ALP coordinate of its mean
  (uniformly if every such coordinate is 0), a draw from that component's goal marginal, clipped to the box.

What a jittable version fixes (docs/sagg.md, "ALP-GMM", says how this differs from TeachMyAgent):

- **Fixed K** (`AlpGmmConfig.n_components`) and **full covariances**, where TeachMyAgent fits K = 2..10 and keeps
  the lowest AIC. Full, as TeachMyAgent's `covariance_type='full'`: a component can lean in goal space (a
  diagonal band of progress) and tie its ALP to its position; with K = 6 and the goal spaces here (D ≤ 3) the
  P × P Choleskys cost little.
- **A fixed number of EM iterations** (`em_iterations`) per `update`, on the window, from a **seeded init** at
  every fit, as TeachMyAgent's default (`warm_start=False`: each sklearn fit starts afresh from k-means).
  Seeding: k-means++ (D² sampling, from the state's PRNG key) picks K centres among the window's points, and one
  hard assignment of the window to the nearest centre gives each component its weight, mean and covariance (the
  window's per-coordinate variance where fewer than D + 2 points are assigned). With `warm_start=True` EM starts
  from the previous fit instead, and only components holding less than one point's worth of the window are
  re-seeded (k-means++ against the live means). EM is sklearn's: log-sum-exp responsibilities, Nk + 10·eps, a
  covariance regulariser `reg_covar` (1e-6) on the diagonal, weights normalised by their sum; a component with
  under 1e-3 points of responsibility keeps its mean and covariance. The mixture is refitted at every `update`
  that brings a valid attempt once `bootstrap` attempts have been seen (TeachMyAgent: every 250 attempts).
- **Ring buffers**: the nearest-neighbour history holds the last `history` attempts (TeachMyAgent: all of them)
  and the window the last `window` [g, ALP] points. Within one `update`, an attempt's neighbours are the history
  as it was before the batch plus the batch's earlier valid attempts, in order; ties go to the history.

Arrays of `AlpGmmState` (H = history, W = window, K = n_components, P = D + 1):
    hist_goals [H, D], hist_comp [H]   ring buffer of past attempts: goal, competence
    hist_next, hist_count []           next slot to write, slots filled (≤ H)
    win_points [W, P]                  ring buffer of the last W points [goal, ALP]
    win_next, win_count []
    weights [K], means [K, P], covs [K, P, P]   the mixture (weights all 0 before the first fit)
    n_seen []      valid attempts inserted so far
    n_dropped []   attempts the history has lost to its capacity
    n_fits []      EM fits so far
    key [2]        PRNG key of the seeding (split at every fit; the same for every learner at init, whose
                   seedings differ through their data)
    lower, upper [D]
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax import lax
from jax.scipy.linalg import solve_triangular

from sra.goals.tree import _box, compact

MIN_HISTORY = 6
"""An attempt's ALP is 0 unless at least this many earlier attempts exist (TeachMyAgent: `len(alp_knn) > 5`)."""

ALP_CHUNK = 128
"""Rows of the nearest-neighbour distance matrix computed at once (memory [ALP_CHUNK, history] per learner)."""

DEAD_MASS = 1.0
"""A component whose weight × (points in the window) is below this is re-seeded before a fit."""

KEEP_MASS = 1e-3
"""An M-step leaves the mean and covariance of a component with less responsibility than this unchanged."""


@dataclasses.dataclass(frozen=True)
class AlpGmmConfig:
    """Static settings of ALP-GMM. Frozen and hashable: it rides in the state's treedef, so a change recompiles.
    Defaults follow TeachMyAgent's `ALPGMM.__init__` where it has a counterpart."""

    n_components: int = 6
    """K, fixed (TeachMyAgent selects K in 2..10 by AIC; 6 is that range's middle)."""
    em_iterations: int = 30
    """EM iterations per fit (sklearn's `max_iter` is 100 with a stop at tol=1e-3, which on six synthetic
    windows of 250 points with K = 6 came after 12 to 31 iterations from this seeding)."""
    window: int = 250
    """W, the most recent [goal, ALP] points the mixture is fitted to (TeachMyAgent's `fit_rate` = 250)."""
    history: int = 4096
    """Past attempts kept for the nearest-neighbour ALP (TeachMyAgent's `alp_max_size` = None: all of them)."""
    random_ratio: float = 0.2
    """Share of goals drawn uniformly in the box after the bootstrap (TeachMyAgent's `random_task_ratio`)."""
    bootstrap: int = 250
    """Attempts seen before the mixture is fitted and used (TeachMyAgent's `nb_bootstrap`, = `fit_rate`)."""
    reg_covar: float = 1e-6
    """Added to every covariance's diagonal (sklearn's `reg_covar`)."""
    seed: int = 0
    """Seed of the PRNG key the seeding of components draws from."""
    warm_start: bool = False
    """Start each fit from the previous one (re-seeding only dead components) instead of a fresh seeding
    (TeachMyAgent's `warm_start`, default False)."""

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise a one-line ValueError naming the first bad value and what is valid."""
        for name, low in (("n_components", 1), ("em_iterations", 1), ("window", 1), ("history", 1),
                          ("bootstrap", 0), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"AlpGmmConfig.{name}={v!r} must be an integer >= {low}")
        if self.window < self.n_components:
            raise ValueError(f"AlpGmmConfig.window={self.window!r} must be >= n_components={self.n_components} "
                             "(each component is seeded on a point of the window)")
        r = self.random_ratio
        if isinstance(r, bool) or not isinstance(r, (int, float, np.floating)) or not 0.0 <= r <= 1.0:
            raise ValueError(f"AlpGmmConfig.random_ratio={r!r} must be a number in [0, 1]")
        c = self.reg_covar
        if isinstance(c, bool) or not isinstance(c, (int, float, np.floating)) or not (math.isfinite(c) and c > 0):
            raise ValueError(f"AlpGmmConfig.reg_covar={c!r} must be a finite number > 0")
        if not isinstance(self.warm_start, (bool, np.bool_)):
            raise ValueError(f"AlpGmmConfig.warm_start={self.warm_start!r} must be True or False")


class Gmm(NamedTuple):
    """A Gaussian mixture with full covariances: weights [K], means [K, P], covs [K, P, P]."""

    weights: jax.Array
    means: jax.Array
    covs: jax.Array


@struct.dataclass
class AlpGmmState:
    """See the module docstring for every array's meaning and shape."""

    hist_goals: jax.Array
    hist_comp: jax.Array
    hist_next: jax.Array
    hist_count: jax.Array
    win_points: jax.Array
    win_next: jax.Array
    win_count: jax.Array
    weights: jax.Array
    means: jax.Array
    covs: jax.Array
    n_seen: jax.Array
    n_dropped: jax.Array
    n_fits: jax.Array
    key: jax.Array
    lower: jax.Array
    upper: jax.Array
    config: AlpGmmConfig = struct.field(pytree_node=False)

    @property
    def gmm(self) -> Gmm:
        return Gmm(self.weights, self.means, self.covs)


def empty_gmm(k: int, p: int, dtype=jnp.float32) -> Gmm:
    """K unfitted components in P dimensions: weight 0 (so the first fit seeds them all), unit covariances."""
    return Gmm(jnp.zeros((k,), dtype), jnp.zeros((k, p), dtype), jnp.broadcast_to(jnp.eye(p, dtype=dtype), (k, p, p)))


def init(config: AlpGmmConfig, lower, upper) -> AlpGmmState:
    """An empty history, window and mixture over the goal box lower, upper: [D]."""
    config.validate()
    lower, upper = _box(lower, upper)
    d, dt = lower.shape[0], lower.dtype
    zero = jnp.zeros((), jnp.int32)
    gmm = empty_gmm(config.n_components, d + 1, dt)
    return AlpGmmState(
        hist_goals=jnp.zeros((config.history, d), dt), hist_comp=jnp.zeros((config.history,), dt),
        hist_next=zero, hist_count=zero,
        win_points=jnp.zeros((config.window, d + 1), dt), win_next=zero, win_count=zero,
        weights=gmm.weights, means=gmm.means, covs=gmm.covs,
        n_seen=zero, n_dropped=zero, n_fits=zero,
        key=jax.random.PRNGKey(config.seed),
        lower=lower, upper=upper, config=config,
    )


# ------------------------------------------------------------------------------------------------ ALP


def alp(state: AlpGmmState, goals, competences, valid=None) -> jax.Array:
    """[n] ALP of a batch of attempts taken in order: |c_i − c_j|, j the attempt with the nearest goal among the
    history and the batch's earlier valid attempts (ties: the history, then the earliest); 0 where fewer than
    MIN_HISTORY such attempts exist. Invalid entries get a value too, which `update` discards."""
    goals = jnp.asarray(goals, state.lower.dtype)
    comps = jnp.asarray(competences, state.lower.dtype)
    n = goals.shape[0]
    valid = jnp.ones((n,), bool) if valid is None else jnp.asarray(valid, bool)
    in_hist = jnp.arange(state.config.history) < state.hist_count
    idx = jnp.arange(n)

    def nearest(args):
        g, i = args
        dh = jnp.where(in_hist, jnp.sum((state.hist_goals - g) ** 2, -1), jnp.inf)
        db = jnp.where(valid & (idx < i), jnp.sum((goals - g) ** 2, -1), jnp.inf)
        jh, jb = jnp.argmin(dh), jnp.argmin(db)
        return jnp.where(db[jb] < dh[jh], comps[jb], state.hist_comp[jh])

    near = lax.map(nearest, (goals, idx), batch_size=max(1, min(ALP_CHUNK, n)))
    pool = state.hist_count + jnp.cumsum(valid) - valid  # earlier attempts each entry can look back on
    return jnp.where(pool >= MIN_HISTORY, jnp.abs(comps - near), 0.0)


# ------------------------------------------------------------------------------------------------ EM


JITTER = 1e-5
"""Where a covariance is not positive definite in float32, `psd_cholesky` adds this × its mean variance to its
diagonal (≈ 100 float32 ulps of the matrix's scale) and tries again."""


def psd_cholesky(covs) -> jax.Array:
    """[..., P, P] Cholesky factors of covariances that are positive semi-definite in exact arithmetic but may not
    be in float32: a component squeezed onto a plane or a line of goals (draws clipped to a face of the box, an
    arm's arc) has a direction of variance ~reg_covar beside directions of variance ~100, where float32's
    rounding (~1e-7 × 100) exceeds reg_covar and the plain factorisation returns NaN (sklearn, in float64, never
    sees it). Symmetrised first; where the factor is not finite, again with `JITTER` × the mean variance on the
    diagonal; where even that fails, the diagonal's square roots."""
    covs = 0.5 * (covs + jnp.swapaxes(covs, -1, -2))
    eye = jnp.eye(covs.shape[-1], dtype=covs.dtype)
    finite = lambda l: jnp.all(jnp.isfinite(l), axis=(-2, -1), keepdims=True)  # noqa: E731
    chol = jnp.linalg.cholesky(covs)
    scale = jnp.trace(covs, axis1=-2, axis2=-1)[..., None, None] / covs.shape[-1]
    jittered = jnp.linalg.cholesky(covs + JITTER * jnp.abs(scale) * eye)
    diagonal = jnp.sqrt(jnp.maximum(jnp.diagonal(covs, axis1=-2, axis2=-1), jnp.finfo(covs.dtype).tiny))[..., None] * eye
    return jnp.where(finite(chol), chol, jnp.where(finite(jittered), jittered, diagonal))


def _log_gauss(x, gmm: Gmm) -> jax.Array:
    """[W, K] log N(x_i | mean_k, cov_k)."""
    p = x.shape[-1]
    chol = psd_cholesky(gmm.covs)  # [K, P, P]

    def one(mean, l):
        z = solve_triangular(l, (x - mean).T, lower=True)  # [P, W]
        return -0.5 * jnp.sum(z**2, 0) - jnp.sum(jnp.log(jnp.diagonal(l))) - 0.5 * p * jnp.log(2 * jnp.pi)

    return jax.vmap(one)(gmm.means, chol).T


def log_responsibilities(x, gmm: Gmm) -> jax.Array:
    """[W, K] log posterior of each component for each point (log-sum-exp normalised)."""
    tiny = jnp.finfo(x.dtype).tiny
    joint = jnp.log(jnp.maximum(gmm.weights, tiny)) + _log_gauss(x, gmm)
    return joint - jax.nn.logsumexp(joint, axis=1, keepdims=True)


def _weighted_params(x, resp, reg_covar):
    """Counts [K], means [K, P], covariances [K, P, P] (+ reg_covar·I) of points x [W, P] weighted by resp [W, K]."""
    nk = resp.sum(0) + 10 * jnp.finfo(x.dtype).eps  # sklearn's guard against empty components
    means = resp.T @ x / nk[:, None]
    diff = x[None] - means[:, None]  # [K, W, P]
    covs = jnp.einsum("wk,kwp,kwq->kpq", resp, diff, diff) / nk[:, None, None]
    return nk, means, covs + reg_covar * jnp.eye(x.shape[-1], dtype=x.dtype)


def em_step(x, mask, gmm: Gmm, reg_covar: float) -> Gmm:
    """One E-step and M-step on the points x [W, P] where mask [W] holds."""
    resp = jnp.exp(log_responsibilities(x, gmm)) * mask[:, None]
    nk, means, covs = _weighted_params(x, resp, reg_covar)
    keep = resp.sum(0) < KEEP_MASS
    return Gmm(weights=nk / nk.sum(), means=jnp.where(keep[:, None], gmm.means, means),
               covs=jnp.where(keep[:, None, None], gmm.covs, covs))


def reseed(key, x, mask, gmm: Gmm, reg_covar: float) -> Gmm:
    """Re-seed the components holding less than DEAD_MASS points of the window (all of them before the first
    fit): centres by k-means++ against the live means, then one hard assignment of the window to the nearest
    means gives each re-seeded component its weight, mean and covariance. Live components are unchanged."""
    k, p = gmm.means.shape
    m = mask.astype(x.dtype)
    n_valid = jnp.maximum(m.sum(), 1.0)
    dead = gmm.weights * n_valid < DEAD_MASS
    d2 = jnp.min(jnp.where(dead[None], jnp.inf, jnp.sum((x[:, None] - gmm.means[None]) ** 2, -1)), axis=1)

    def seed_one(j, carry):
        means, d2, key = carry
        key, sub = jax.random.split(key)
        w = jnp.where(mask, jnp.where(jnp.isfinite(d2), d2, 1.0), 0.0)  # no centre yet: uniform
        w = jnp.where(w.sum() > 0, w, m)  # every point already a centre: uniform over the window
        centre = x[jax.random.categorical(sub, jnp.log(w))]
        means = jnp.where(dead[j], means.at[j].set(centre), means)
        d2 = jnp.where(dead[j], jnp.minimum(d2, jnp.sum((x - centre) ** 2, -1)), d2)
        return means, d2, key

    means, _, _ = lax.fori_loop(0, k, seed_one, (gmm.means, d2, key))
    nearest = jnp.argmin(jnp.sum((x[:, None] - means[None]) ** 2, -1), axis=1)
    hard = (nearest[:, None] == jnp.arange(k)) * m[:, None]  # [W, K]
    count = hard.sum(0)
    _, hard_means, hard_covs = _weighted_params(x, hard, reg_covar)
    mean_x = (m @ x) / n_valid
    spread = jnp.diag((m @ (x - mean_x) ** 2) / n_valid + reg_covar)
    means = jnp.where((dead & (count > 0))[:, None], hard_means, means)
    covs = jnp.where(dead[:, None, None], jnp.where((count > p)[:, None, None], hard_covs, spread), gmm.covs)
    weights = jnp.where(dead, jnp.maximum(count, 1.0) / n_valid, gmm.weights)
    return Gmm(weights / weights.sum(), means, covs)


def fit(key, x, mask, gmm: Gmm, iterations: int, reg_covar: float) -> Gmm:
    """`reseed` then `iterations` EM steps on the points x [W, P] where mask [W] holds, starting from `gmm`."""
    gmm = reseed(key, x, mask, gmm, reg_covar)
    return lax.fori_loop(0, iterations, lambda _, g: em_step(x, mask, g, reg_covar), gmm)


# ------------------------------------------------------------------------------------------------ update


def _ring_write(bufs, nxt, count, rows, valid):
    """Append the valid rows (in order) to ring buffers `bufs` (a tuple, each [C, ...], rows likewise [n, ...]).
    Returns (bufs, next slot, count, entries lost to the capacity)."""
    cap = bufs[0].shape[0]
    m, rows = compact(valid, *rows)
    i = jnp.arange(valid.shape[0])
    slot = jnp.where((i < m) & (i >= m - cap), (nxt + i) % cap, cap)  # only the last `cap` fit; the rest: dropped
    bufs = tuple(b.at[slot].set(r, mode="drop") for b, r in zip(bufs, rows))
    new_count = jnp.minimum(count + m, cap)
    return bufs, ((nxt + m) % cap).astype(jnp.int32), new_count.astype(jnp.int32), count + m - new_count


def _refit(state: AlpGmmState) -> AlpGmmState:
    cfg = state.config
    key, sub = jax.random.split(state.key)
    mask = jnp.arange(cfg.window) < state.win_count
    start = state.gmm if cfg.warm_start else empty_gmm(*state.means.shape, state.means.dtype)
    gmm = fit(sub, state.win_points, mask, start, cfg.em_iterations, cfg.reg_covar)
    return state.replace(weights=gmm.weights, means=gmm.means, covs=gmm.covs, n_fits=state.n_fits + 1, key=key)


def update(state: AlpGmmState, goals, competences, params=None, valid=None) -> AlpGmmState:
    """Insert a batch of attempts in order, then refit. goals: [n, D] (clipped into the box), competences: [n];
    valid: optional [n] mask, only those entries count. `params` is accepted for the samplers' common interface
    and unused. The mixture is refitted (`fit`, seeded afresh or, with `warm_start`, from the previous fit) when
    the batch has a valid entry and at least `bootstrap` attempts (and `n_components` window points) have been
    seen."""
    cfg = state.config
    goals = jnp.asarray(goals, state.lower.dtype)
    comps = jnp.asarray(competences, state.lower.dtype)
    d = state.lower.shape[0]
    if goals.ndim != 2 or goals.shape[1] != d or comps.shape != goals.shape[:1]:
        raise ValueError(f"update needs goals [n, {d}] and competences [n]; got {goals.shape} and {comps.shape}")
    n = goals.shape[0]
    valid = jnp.ones((n,), bool) if valid is None else jnp.asarray(valid, bool)
    if valid.shape != (n,):
        raise ValueError(f"update's valid mask must have shape ({n},); got {valid.shape}")
    goals = jnp.clip(goals, state.lower, state.upper)
    a = alp(state, goals, comps, valid)
    (hg, hc), hn, hcount, lost = _ring_write((state.hist_goals, state.hist_comp), state.hist_next,
                                            state.hist_count, (goals, comps), valid)
    (wp,), wn, wcount, _ = _ring_write((state.win_points,), state.win_next, state.win_count,
                                       (jnp.concatenate([goals, a[:, None]], 1),), valid)
    added = valid.sum().astype(jnp.int32)
    state = state.replace(hist_goals=hg, hist_comp=hc, hist_next=hn, hist_count=hcount, win_points=wp,
                          win_next=wn, win_count=wcount, n_seen=state.n_seen + added,
                          n_dropped=state.n_dropped + lost.astype(jnp.int32))
    ready = (added > 0) & (state.n_seen >= cfg.bootstrap) & (state.win_count >= cfg.n_components)
    return lax.cond(ready, _refit, lambda s: s, state)


# ------------------------------------------------------------------------------------------------ sampling


def component_probabilities(state: AlpGmmState) -> jax.Array:
    """[K] probability of each component: ∝ the ALP coordinate of its mean (clipped at 0), uniform if all are 0
    (TeachMyAgent's `proportional_choice`)."""
    a = jnp.maximum(jnp.where(jnp.isfinite(state.means[:, -1]), state.means[:, -1], 0.0), 0.0)
    total = a.sum()
    return jnp.where(total > 0, a / jnp.where(total > 0, total, 1.0), 1.0 / a.shape[0])


def uses_mixture(state: AlpGmmState) -> jax.Array:
    """[] whether `sample` draws from the mixture at all (after the bootstrap and a first fit)."""
    return (state.n_seen >= state.config.bootstrap) & (state.n_fits > 0)


def sample(key, state: AlpGmmState, n: int, params=None) -> jax.Array:
    """[n, D] goals: uniform in the box with probability `random_ratio` (always before the bootstrap), else from
    a component chosen by `component_probabilities`, its goal marginal, clipped to the box (uniform instead where a
    draw is not finite). `n` is static."""
    cfg = state.config
    d = state.lower.shape[0]
    k_mix, k_comp, k_normal, k_box = jax.random.split(key, 4)
    comp = jax.random.categorical(k_comp, jnp.log(component_probabilities(state)), shape=(n,))
    chol = psd_cholesky(state.covs[:, :d, :d])  # [K, D, D]: the goal marginal
    z = jax.random.normal(k_normal, (n, d), state.lower.dtype)
    drawn = state.means[comp, :d] + jnp.einsum("nij,nj->ni", chol[comp], z)
    drawn = jnp.clip(drawn, state.lower, state.upper)
    uniform = state.lower + jax.random.uniform(k_box, (n, d), state.lower.dtype) * (state.upper - state.lower)
    random = (jax.random.uniform(k_mix, (n,)) < cfg.random_ratio) | ~uses_mixture(state)
    random = random | ~jnp.all(jnp.isfinite(drawn), -1)  # never a NaN goal, whatever the mixture holds
    return jnp.where(random[:, None], uniform, drawn)


def stats(state: AlpGmmState) -> dict[str, jax.Array]:
    """The samplers' common scalars: K components as `n_leaves`, no splits, the history's lost attempts as
    `capacity_hits`, and the valid attempts inserted."""
    return {"n_leaves": jnp.full((), state.config.n_components, jnp.int32), "n_splits": jnp.zeros((), jnp.int32),
            "capacity_hits": state.n_dropped, "points_inserted": state.n_seen}


# ------------------------------------------------------------------------------------------------ factory


def make_factory(alp_config: AlpGmmConfig | None = None):
    """A sampler factory (for `register_sampler`) building ALP-GMM with `alp_config` (default AlpGmmConfig())."""
    alp_config = AlpGmmConfig() if alp_config is None else alp_config
    alp_config.validate()

    def factory(lower, upper, targets=None, config=None, reachable=None):
        """ALP-GMM over the goal box lower, upper [D]; `targets`, `config` (the curriculum's SaggConfig) and
        `reachable` are accepted for the common interface and ignored."""
        from sra.goals.samplers import Sampler  # local: samplers imports this module to register it

        _box(lower, upper)
        return Sampler("alpgmm", lambda: init(alp_config, lower, upper), sample, update, stats)

    return factory


factory = make_factory()
"""ALP-GMM with the default AlpGmmConfig: `make_sampler('alpgmm', ...)` (`--goals alpgmm`)."""
