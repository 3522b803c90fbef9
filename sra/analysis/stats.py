"""The paper's statistics: Welch's two-sample t and split-half resampling of standard deviations.

Split-half (de Kleijn et al. 2022, §3.1): for each condition, split its sample set at random into two halves
100 times and take the SD of each half, giving 200 SDs per condition; compare two conditions' SD sets with
Welch's t. SDs use ddof=1 (the sample SD; the paper does not say which).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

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


def _finite(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).ravel()
    return x[np.isfinite(x)]


def welch(a, b) -> TTest:
    """Welch's two-sample t-test (scipy `ttest_ind(equal_var=False)`); NaNs are dropped.

    Fewer than 2 finite values on a side, or no variance on both sides, gives t = p = NaN.
    """
    a, b = _finite(a), _finite(b)
    mean_a = float(a.mean()) if a.size else np.nan
    mean_b = float(b.mean()) if b.size else np.nan
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return TTest(np.nan, np.nan, np.nan, mean_a, mean_b, a.size, b.size)
    res = stats.ttest_ind(a, b, equal_var=False)
    return TTest(float(res.statistic), float(res.df), float(res.pvalue), mean_a, mean_b, a.size, b.size)


def brown_forsythe(a, b) -> TTest:
    """Is a's spread different from b's? The Brown–Forsythe test (scipy `levene(center='median')`) on two samples
    of one value per learner; NaNs dropped. Returned as a TTest whose mean_a / mean_b are the two SDs (ddof 1),
    t = ±sqrt(F) signed by which spread is larger (positive: a more variable), df the denominator's."""
    a, b = _finite(a), _finite(b)
    sd_a = float(a.std(ddof=1)) if a.size > 1 else np.nan
    sd_b = float(b.std(ddof=1)) if b.size > 1 else np.nan
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return TTest(np.nan, np.nan, np.nan, sd_a, sd_b, a.size, b.size)
    res = stats.levene(a, b, center="median")
    t = float(np.sqrt(res.statistic)) * (1.0 if sd_a >= sd_b else -1.0)
    return TTest(t, float(a.size + b.size - 2), float(res.pvalue), sd_a, sd_b, a.size, b.size)


def paired(a, b) -> TTest:
    """Paired t-test of a against b on aligned samples (scipy `ttest_rel`); pairs with a NaN are dropped."""
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = int(a.size)
    if n < 2 or np.ptp(a - b) == 0:
        mean_a, mean_b = (float(a.mean()), float(b.mean())) if n else (np.nan, np.nan)
        return TTest(np.nan, np.nan, np.nan, mean_a, mean_b, n, n)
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
