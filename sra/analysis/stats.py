"""Statistics: the learner-level tests every verdict rests on, and the paper's own (pooled) ones beside them.

Learner level (one value per learner): `welch_difference`, `paired_difference` and `spread_difference` give a
difference with its 95 % CI (Welch's / the paired t's, scipy), a percentile bootstrap CI and the smallest difference
the sample could detect at 80 % power (`detectable_difference`: two-sided t, from the noncentral t);
`fraction_difference` compares two fractions (Fisher's exact test, Newcombe's CI); `learner_slopes` and `slope_ci`
measure whether a condition is still changing.

The paper's method: Welch's two-sample t and split-half resampling of standard deviations (de Kleijn et al. 2022,
§3.1): for each condition, split its sample set at random into two halves 100 times and take the SD of each
half, giving 200 SDs per condition; compare two conditions' SD sets with Welch's t. SDs use ddof=1 (the sample
SD; the paper does not say which). On pooled summaries of correlated learners both are pseudo-replicated.
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ._lazy import LazyModule

stats = LazyModule("scipy.stats")  # imported on the first test (sra/analysis/_lazy.py)

N_SPLITS = 100


@dataclass(frozen=True)
class TTest:
    """A t-test of sample a against sample b; t > 0 when mean_a > mean_b."""

    t: float
    df: float  # Welch–Satterthwaite degrees of freedom (n−1 for a paired test)
    p: float  # two-sided
    mean_a: float
    mean_b: float
    n_a: int
    n_b: int

    @property
    def valid(self) -> bool:
        return bool(np.isfinite(self.t) and np.isfinite(self.p))

    def favours_a(self, alpha: float = 0.05) -> bool:
        """mean_a > mean_b, significantly."""
        return self.valid and self.t > 0 and self.p < alpha

    def favours_b(self, alpha: float = 0.05) -> bool:
        return self.valid and self.t < 0 and self.p < alpha

    def describe(self) -> str:
        """APA-like 't(df) = t, p = .xxx'."""
        if not self.valid:
            return f"t not computable (n = {self.n_a}, {self.n_b} or no variance)"
        return f"t({self.df:.1f}) = {self.t:.2f}, {format_p(self.p)}"


def format_p(p: float) -> str:
    if not np.isfinite(p):
        return "p n/a"
    return "p < .001" if p < 0.001 else f"p = {p:.3f}".replace("0.", ".", 1)


def sample_sd(x, axis=None):
    """The sample SD (ddof 1) of x's finite values (along axis): NaN, without numpy's warning, where fewer than
    two are finite (a condition with one learner has no spread to report)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanstd(np.asarray(x, dtype=np.float64), axis=axis, ddof=1)


def _finite(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).ravel()
    return x[np.isfinite(x)]


def welch(a, b) -> TTest:
    """Welch's two-sample t-test (scipy `ttest_ind(equal_var=False)`); NaNs are dropped.

    Fewer than 2 finite values on a side, or no variance but rounding on both sides (`_constant`), gives
    t = p = NaN.
    """
    a, b = _finite(a), _finite(b)
    mean_a = float(a.mean()) if a.size else np.nan
    mean_b = float(b.mean()) if b.size else np.nan
    if a.size < 2 or b.size < 2 or (_constant(a) and _constant(b)):
        return TTest(np.nan, np.nan, np.nan, mean_a, mean_b, a.size, b.size)
    with _nearly_equal_values():
        res = stats.ttest_ind(a, b, equal_var=False)
    return TTest(float(res.statistic), float(res.df), float(res.pvalue), mean_a, mean_b, a.size, b.size)


def brown_forsythe(a, b) -> TTest:
    """Is a's spread different from b's? The Brown–Forsythe test (scipy `levene(center='median')`) on two samples
    of one value per learner; NaNs dropped. Returned as a TTest whose mean_a / mean_b are the two SDs (ddof 1),
    t = ±sqrt(F) signed by which spread is larger (positive: a more variable), df the denominator's."""
    a, b = _finite(a), _finite(b)
    sd_a = float(a.std(ddof=1)) if a.size > 1 else np.nan
    sd_b = float(b.std(ddof=1)) if b.size > 1 else np.nan
    if a.size < 2 or b.size < 2 or (_constant(a) and _constant(b)):
        return TTest(np.nan, np.nan, np.nan, sd_a, sd_b, a.size, b.size)
    with _nearly_equal_values():
        res = stats.levene(a, b, center="median")
    t = float(np.sqrt(res.statistic)) * (1.0 if sd_a >= sd_b else -1.0)
    return TTest(t, float(a.size + b.size - 2), float(res.pvalue), sd_a, sd_b, a.size, b.size)


def paired(a, b) -> TTest:
    """Paired t-test of a against b on aligned samples (scipy `ttest_rel`); pairs with a NaN are dropped."""
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = int(a.size)
    if n < 2 or _constant(a - b):
        mean_a, mean_b = (float(a.mean()), float(b.mean())) if n else (np.nan, np.nan)
        return TTest(np.nan, np.nan, np.nan, mean_a, mean_b, n, n)
    with _nearly_equal_values():
        res = stats.ttest_rel(a, b)
    return TTest(float(res.statistic), float(res.df), float(res.pvalue), float(a.mean()), float(b.mean()), n, n)


def split_half_sds(samples, n_splits: int = N_SPLITS, rng: int | np.random.Generator | None = 0) -> np.ndarray:
    """SDs of both halves of `n_splits` random splits of `samples` (NaNs dropped): [2·n_splits].

    With an odd count the second half holds the extra sample. Fewer than 4 samples gives NaNs.
    """
    x = _finite(samples)
    if x.size < 4:
        return np.full(2 * n_splits, np.nan)
    rng = np.random.default_rng(rng)
    half = x.size // 2
    perms = np.argsort(rng.random((n_splits, x.size)), axis=1)  # [n_splits, n] one permutation per split
    shuffled = x[perms]
    sd_first = shuffled[:, :half].std(axis=1, ddof=1)
    sd_second = shuffled[:, half:].std(axis=1, ddof=1)
    return np.concatenate([sd_first, sd_second])


# ------------------------------------------------------------------------------------------- learner level
# A claim about conditions is a claim about learners: the unit of every verdict is one value per learner (its
# late-window mean). Summaries of one learner are correlated, so tests that pool them (the paper's, above) count
# the same learner 20 times and overstate the evidence; they are kept only to set beside the paper's numbers.

CONFIDENCE = 0.95
ALPHA = 0.05
POWER = 0.80
N_BOOT = 2000
MAX_DETECTABLE_EFFECT = 1.0
"""A null result is 'not testable at this n' when the smallest difference the run could detect at 80 % power is
larger than this many pooled learner SDs (Cohen's d; h for proportions): a run that cannot see a difference of
one learner SD says nothing by failing to see one. At alpha .05 that is fewer than ≈ 17 learners per side."""


def _check_rates(alpha: float, power: float | None = None) -> None:
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
    if power is not None and not alpha < power < 1:
        raise ValueError(f"power must lie in (alpha, 1) = ({alpha:g}, 1), got {power!r}")


def _se_factor(n_a: float, n_b: float | None) -> tuple[float, float]:
    """(se / sd, df) of a two-sample (pooled) t, or of a one-sample t on n_a paired differences when n_b is None."""
    if n_b is None:
        return 1.0 / np.sqrt(n_a), n_a - 1.0
    return np.sqrt(1.0 / n_a + 1.0 / n_b), n_a + n_b - 2.0


def t_power(delta: float, sd: float, n_a: int, n_b: int | None = None, alpha: float = ALPHA) -> float:
    """Probability that a two-sided t-test at `alpha` rejects when the true difference is `delta`.

    n_b given: two-sample t with pooled SD `sd` (df = n_a + n_b − 2); n_b None: one-sample t on n_a paired
    differences whose SD is `sd` (df = n_a − 1). Exact under normality: the statistic is noncentral t with
    noncentrality delta / se (scipy.stats.nct).
    """
    _check_rates(alpha)
    factor, df = _se_factor(n_a, n_b)
    return _power_at(delta / (sd * factor), df, alpha)


def _power_at(ncp: float, df: float, alpha: float) -> float:
    """P(|T| > t_crit) for T noncentral t(df, ncp): the two-sided test's power."""
    crit = stats.t.ppf(1 - alpha / 2, df)
    total = 0.0
    for side in (ncp, -ncp):  # P(T > crit) + P(T < −crit), the second by symmetry as P(T' > crit | −ncp)
        tail = float(stats.nct.sf(crit, df, side))
        if not np.isfinite(tail):  # scipy's nct fails in some far tails: the normal approximation is fine there
            tail = float(stats.norm.sf(crit - side))
        total += tail
    return total


def detectable_difference(sd: float, n_a: int, n_b: int | None = None, alpha: float = ALPHA,
                          power: float = POWER) -> float:
    """The smallest true difference a two-sided t-test at `alpha` detects with probability `power` (see t_power
    for the two designs). NaN when sd is not finite or the sample is too small for a test (two-sample: n_a, n_b
    ≥ 1 and n_a + n_b ≥ 3; paired: n_a ≥ 2); 0 when sd is 0."""
    _check_rates(alpha, power)
    if not np.isfinite(sd) or (n_b is None and n_a < 2) or (n_b is not None and (min(n_a, n_b) < 1 or n_a + n_b < 3)):
        return float("nan")
    if sd < 0:
        raise ValueError(f"sd must be >= 0, got {sd!r}")
    if sd == 0:
        return 0.0
    factor, df = _se_factor(n_a, n_b)
    return float(sd * factor * _noncentrality(float(df), float(alpha), float(power)))


@functools.lru_cache(maxsize=4096)
def _noncentrality(df: float, alpha: float, power: float) -> float:
    """The noncentrality at which a two-sided t-test with df degrees of freedom has the given power: the detectable
    difference in standard errors. Depends on df, alpha and power only, so it is solved once per design."""
    guess = stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)
    high = 2 * guess
    while _power_at(high, df, alpha) < power:  # tiny df: the normal guess can be far too small
        high *= 2
    from scipy.optimize import brentq
    return float(brentq(lambda ncp: _power_at(ncp, df, alpha) - power, 0.0, high, xtol=1e-12 * high))


def normal_detectable_difference(sd: float, n_a: int, n_b: int | None = None, alpha: float = ALPHA,
                                 power: float = POWER) -> float:
    """The closed form (z_{1−alpha/2} + z_power) · se of the detectable difference, the normal approximation to
    `detectable_difference` (exact as n grows)."""
    _check_rates(alpha, power)
    factor, _ = _se_factor(n_a, n_b)
    return float((stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)) * sd * factor)


@dataclass(frozen=True)
class Difference:
    """a − b of one value per learner (paired: the mean of a − b), with its test, CI and the smallest difference
    this n could detect at 80 % power. `unit` names what the values are (for the report)."""

    estimate: float
    low: float  # CI of the estimate: Welch's (two-sample) or the paired t's, at `confidence`
    high: float
    t: float
    df: float
    p: float  # two-sided
    mean_a: float
    mean_b: float
    n_a: int
    n_b: int
    sd: float  # pooled SD of the two samples (paired: SD of the differences)
    detectable: float  # smallest |difference| detectable at POWER with a two-sided ALPHA test, from sd and n
    boot_low: float  # percentile bootstrap CI (learners resampled within each sample)
    boot_high: float
    paired: bool = False
    confidence: float = CONFIDENCE

    @property
    def valid(self) -> bool:
        return bool(np.isfinite(self.t) and np.isfinite(self.p) and np.isfinite(self.low) and np.isfinite(self.high))

    @property
    def detectable_d(self) -> float:
        """The detectable difference in pooled SDs (Cohen's d)."""
        return self.detectable / self.sd if self.sd > 0 else (0.0 if self.sd == 0 else float("nan"))

    def ci(self, digits: int = 3) -> str:
        return f"[{self.low:.{digits}g}, {self.high:.{digits}g}]"


def _nan_difference(a: np.ndarray, b: np.ndarray, paired: bool, sd: float = np.nan) -> Difference:
    mean_a = float(a.mean()) if a.size else np.nan
    mean_b = float(b.mean()) if b.size else np.nan
    det = detectable_difference(sd, a.size, None if paired else b.size) if np.isfinite(sd) else np.nan
    return Difference(mean_a - mean_b, np.nan, np.nan, np.nan, np.nan, np.nan, mean_a, mean_b, a.size, b.size, sd,
                      det, np.nan, np.nan, paired)


def _bootstrap(data: tuple, statistic, rng, n_boot: int = N_BOOT) -> tuple[float, float]:
    """Percentile bootstrap CI of statistic(*data) (each sample resampled on its own; percentile, not BCa: BCa's
    jackknife is unstable on the two-cluster data a still group makes). n_boot 0: no bootstrap (NaNs)."""
    if n_boot == 0:
        return np.nan, np.nan
    try:
        res = stats.bootstrap(data, statistic, n_resamples=n_boot, confidence_level=CONFIDENCE, method="percentile",
                              vectorized=True, random_state=np.random.default_rng(rng))
    except ValueError:  # too few distinct values to resample
        return np.nan, np.nan
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _constant(x: np.ndarray) -> bool:
    """No variance but rounding: a test on such values would report rounding error as an effect."""
    return bool(np.ptp(x) <= 1e-12 * max(1.0, float(np.max(np.abs(x)))))


@contextlib.contextmanager
def _nearly_equal_values():
    """scipy's "Precision loss occurred in moment calculation" warning off: it fires on nearly equal values (a
    still group, two seeds of conditions that coincide) beyond `_constant`'s rounding, where the test's result
    stands; a report would otherwise print one warning per such comparison."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        yield


def _mean_diff(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def pooled_sd(a, b) -> float:
    """sqrt(((n_a − 1)·var_a + (n_b − 1)·var_b) / (n_a + n_b − 2)), NaNs dropped; NaN below 3 values."""
    a, b = _finite(a), _finite(b)
    dof = a.size + b.size - 2
    if dof < 1:
        return float("nan")
    ss = (a.var(ddof=1) * (a.size - 1) if a.size > 1 else 0.0) + (b.var(ddof=1) * (b.size - 1) if b.size > 1 else 0.0)
    return float(np.sqrt(ss / dof))


def welch_difference(a, b, rng: int = 0, n_boot: int = N_BOOT) -> Difference:
    """mean(a) − mean(b) of two samples of learner values [n_a], [n_b] (NaNs dropped): Welch's t
    (scipy `ttest_ind(equal_var=False)`) with its CI, a bootstrap CI beside it (n_boot resamples, seeded by rng; 0:
    none), and the detectable difference from the pooled SD. Fewer than 2 values on a side, or no variance on both,
    gives NaN test and CI."""
    a, b = _finite(a), _finite(b)
    sd = pooled_sd(a, b)
    if a.size < 2 or b.size < 2 or (_constant(a) and _constant(b)):
        return _nan_difference(a, b, False, sd)
    with _nearly_equal_values():
        res = stats.ttest_ind(a, b, equal_var=False)
        ci = res.confidence_interval(CONFIDENCE)
    boot = _bootstrap((a, b), _mean_diff, rng, n_boot)
    return Difference(float(a.mean() - b.mean()), float(ci.low), float(ci.high), float(res.statistic), float(res.df),
                      float(res.pvalue), float(a.mean()), float(b.mean()), a.size, b.size, sd,
                      detectable_difference(sd, a.size, b.size), *boot)


def paired_difference(a, b, rng: int = 0, n_boot: int = N_BOOT) -> Difference:
    """mean(a − b) over aligned learner values [n] (pairs with a NaN dropped): the paired t (scipy `ttest_rel`)
    with its CI, a bootstrap CI, and the detectable difference of a one-sample t on the differences."""
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same shape, got {a.shape} and {b.shape}")
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    d = a - b
    sd = float(d.std(ddof=1)) if d.size > 1 else float("nan")
    if d.size < 2 or _constant(d):
        return _nan_difference(a, b, True, sd)
    with _nearly_equal_values():
        res = stats.ttest_rel(a, b)
        ci = res.confidence_interval(CONFIDENCE)
    boot = _bootstrap((d,), lambda x, axis=-1: np.mean(x, axis=axis), rng, n_boot)
    return Difference(float(d.mean()), float(ci.low), float(ci.high), float(res.statistic), float(res.df),
                      float(res.pvalue), float(a.mean()), float(b.mean()), d.size, d.size, sd,
                      detectable_difference(sd, d.size), *boot, paired=True)


def _abs_dev(x, axis=-1):
    return np.abs(x - np.median(x, axis=axis, keepdims=True))


def _spread_diff(x, y, axis=-1):
    return np.mean(_abs_dev(x, axis), axis=axis) - np.mean(_abs_dev(y, axis), axis=axis)


def spread_difference(a, b, rng: int = 0, n_boot: int = N_BOOT) -> Difference:
    """Is a's spread larger than b's? The Brown–Forsythe idea as a difference with a CI: Welch's t on each
    learner's absolute deviation from its condition's median (scipy's `levene(center='median')` is the pooled-
    variance form of the same test). The estimate is the difference of mean absolute deviations (MAD about the
    median; ≈ 0.8 SD for normal data), in the values' unit; the bootstrap recomputes the medians per resample.
    Needs 3 values a side (2 lie equally far from their median)."""
    a, b = _finite(a), _finite(b)
    if a.size < 3 or b.size < 3:  # two values lie equally far from their median: no spread to compare
        return _nan_difference(_abs_dev(a) if a.size else a, _abs_dev(b) if b.size else b, False)
    out = welch_difference(_abs_dev(a), _abs_dev(b), rng, 0)
    if out.valid:
        out = replace(out, **dict(zip(("boot_low", "boot_high"), _bootstrap((a, b), _spread_diff, rng, n_boot))))
    return out


@dataclass(frozen=True)
class Proportions:
    """k_a of n_a against k_b of n_b: the difference of fractions with a Newcombe CI, Fisher's exact test, the odds
    ratio with its exact CI, and the smallest excess over b's fraction this n could detect at 80 % power."""

    k_a: int
    n_a: int
    k_b: int
    n_b: int
    estimate: float  # k_a/n_a − k_b/n_b
    low: float  # Newcombe's hybrid score CI (from the Wilson intervals of each fraction)
    high: float
    p: float  # Fisher's exact test, two-sided
    odds_ratio: float  # conditional MLE (scipy.stats.contingency.odds_ratio)
    or_low: float
    or_high: float
    detectable: float  # fraction_a − fraction_b detectable at POWER above b's fraction (normal approx., Cohen's h)
    detectable_h: float  # the same in Cohen's h
    confidence: float = CONFIDENCE

    @property
    def frac_a(self) -> float:
        return self.k_a / self.n_a if self.n_a else float("nan")

    @property
    def frac_b(self) -> float:
        return self.k_b / self.n_b if self.n_b else float("nan")

    @property
    def valid(self) -> bool:
        return bool(self.n_a > 0 and self.n_b > 0 and np.isfinite(self.p))

    def ci(self, digits: int = 3) -> str:
        return f"[{self.low:.{digits}g}, {self.high:.{digits}g}]"


def fraction_difference(k_a: int, n_a: int, k_b: int, n_b: int, alpha: float = ALPHA, power: float = POWER) -> Proportions:
    """Two fractions compared (still learners, say): see `Proportions`. Fisher's exact test is slightly
    conservative, so the detectable excess (from the arcsine normal approximation) is a lower bound."""
    _check_rates(alpha, power)
    for name, k, n in (("a", k_a, n_a), ("b", k_b, n_b)):
        if not (0 <= k <= n):
            raise ValueError(f"counts must satisfy 0 <= k <= n, got k_{name}={k!r} of n_{name}={n!r}")
    if n_a == 0 or n_b == 0:
        nan = float("nan")
        return Proportions(k_a, n_a, k_b, n_b, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    table = [[k_a, n_a - k_a], [k_b, n_b - k_b]]
    p = float(stats.fisher_exact(table).pvalue)
    ratio = stats.contingency.odds_ratio(table)
    or_ci = ratio.confidence_interval(CONFIDENCE)
    pa, pb = k_a / n_a, k_b / n_b
    la, ua = stats.binomtest(k_a, n_a).proportion_ci(CONFIDENCE, method="wilson")
    lb, ub = stats.binomtest(k_b, n_b).proportion_ci(CONFIDENCE, method="wilson")
    d = pa - pb
    low = d - np.sqrt((pa - la) ** 2 + (ub - pb) ** 2)  # Newcombe (1998), method 10
    high = d + np.sqrt((ua - pa) ** 2 + (pb - lb) ** 2)
    h = float((stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)) * np.sqrt(1 / n_a + 1 / n_b))
    top = np.arcsin(np.sqrt(pb)) + h / 2  # Cohen's h = 2·asin√p_a − 2·asin√p_b
    detectable = float(np.sin(top) ** 2 - pb) if top <= np.pi / 2 else float("inf")
    return Proportions(k_a, n_a, k_b, n_b, float(d), float(low), float(high), p, float(ratio.statistic),
                       float(or_ci.low), float(or_ci.high), detectable, h)


@dataclass(frozen=True)
class Slope:
    """The mean over learners of each learner's least-squares slope, per `per` learner steps, with a t CI over
    learners (the learner is the unit: its summaries are one correlated series)."""

    mean: float
    low: float
    high: float
    n: int
    per: float = 1e6

    @property
    def valid(self) -> bool:
        return bool(np.isfinite(self.low) and np.isfinite(self.high))

    @property
    def flat(self) -> bool:
        """The CI contains 0 (or there is no CI)."""
        return not self.valid or self.low <= 0 <= self.high


def learner_slopes(steps, values, per: float = 1e6) -> np.ndarray:
    """Least-squares slope of each learner's values against steps, per `per` steps.

    Args:
      steps: [W] learner steps of the summaries.
      values: [L, W] summaries (NaN = none); a learner needs 3 finite values and 2 distinct steps.
    Returns:
      [L] slopes (NaN where not computable).
    """
    x = np.asarray(steps, dtype=np.float64) / per
    y = np.asarray(values, dtype=np.float64)
    if y.ndim != 2 or y.shape[1] != x.shape[0]:
        raise ValueError(f"values must be [L, W] with W = {x.shape[0]} steps, got shape {y.shape}")
    ok = np.isfinite(y)
    n = ok.sum(axis=1)
    xs = np.where(ok, x, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx = xs.sum(axis=1) / n
        my = np.where(ok, y, 0.0).sum(axis=1) / n
        dx = np.where(ok, x - mx[:, None], 0.0)
        sxx = (dx**2).sum(axis=1)
        slope = (dx * np.where(ok, y - my[:, None], 0.0)).sum(axis=1) / sxx
    return np.where((n >= 3) & (sxx > 0), slope, np.nan)


def slope_ci(slopes, per: float = 1e6) -> Slope:
    """Slope of a condition: the mean of its learners' slopes [n] (NaNs dropped) with a t CI (scipy
    `ttest_1samp`); no CI below 2 learners."""
    s = _finite(slopes)
    if s.size < 2 or np.ptp(s) == 0:  # not `_constant`: slopes per learner step are tiny numbers
        mean = float(s.mean()) if s.size else float("nan")
        return Slope(mean, np.nan, np.nan, s.size, per)
    with _nearly_equal_values():
        ci = stats.ttest_1samp(s, 0.0).confidence_interval(CONFIDENCE)
    return Slope(float(s.mean()), float(ci.low), float(ci.high), s.size, per)
