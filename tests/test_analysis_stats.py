"""sra.analysis.stats, learner level: differences with CIs on draws with known effects, the detectable difference
against published sample sizes and simulation, fractions (Fisher, Newcombe), convergence slopes, bad input."""

import numpy as np
import pytest
from scipy import stats

from sra.analysis.stats import (
    detectable_difference,
    fraction_difference,
    learner_slopes,
    normal_detectable_difference,
    paired_difference,
    slope_ci,
    spread_difference,
    t_power,
    welch_difference,
)

# --- the detectable difference --------------------------------------------------------------------------------


@pytest.mark.parametrize("d, n", [(0.8, 26), (0.5, 64), (0.2, 394)])
def test_detectable_difference_matches_the_published_sample_sizes(d, n):
    """G*Power / Cohen (1988): a two-sided two-sample t at alpha .05 needs n per group for 80 % power at effect d.
    So n per group detects d (or a little less), n − 1 per group does not."""
    assert detectable_difference(1.0, n, n) <= d < detectable_difference(1.0, n - 1, n - 1)


def test_detectable_difference_is_the_normal_closed_form_at_large_n_and_larger_at_small_n():
    z = stats.norm.ppf(0.975) + stats.norm.ppf(0.8)
    for sd, n_a, n_b in ((0.27, 20, 20), (2.0, 5, 40), (1.0, 12, 12)):
        closed = z * sd * np.sqrt(1 / n_a + 1 / n_b)
        assert normal_detectable_difference(sd, n_a, n_b) == pytest.approx(closed, rel=1e-12)
        assert detectable_difference(sd, n_a, n_b) > closed  # the t's heavier tails cost a little
    assert detectable_difference(0.5, 5000, 5000) == pytest.approx(z * 0.5 * np.sqrt(2 / 5000), rel=1e-3)
    assert detectable_difference(0.5, 5000) == pytest.approx(z * 0.5 / np.sqrt(5000), rel=1e-3)  # paired
    assert detectable_difference(0.27, 20, 20) == pytest.approx(0.2455, abs=5e-4)  # the issue's ≈ 0.22–0.25
    assert detectable_difference(0.0, 20, 20) == 0.0
    assert np.isnan(detectable_difference(np.nan, 20, 20)) and np.isnan(detectable_difference(1.0, 1))


@pytest.mark.parametrize("n_a, n_b", [(10, 10), (6, 15), (12, None)])
def test_power_at_the_detectable_difference_is_80_percent_by_simulation(n_a, n_b):
    sd, reps = 2.0, 40_000
    delta = detectable_difference(sd, n_a, n_b)
    assert t_power(delta, sd, n_a, n_b) == pytest.approx(0.8, abs=1e-9)
    rng = np.random.default_rng(0)
    if n_b is None:  # paired: a one-sample t on the differences
        d = rng.normal(delta, sd, (reps, n_a))
        t = d.mean(1) / (d.std(1, ddof=1) / np.sqrt(n_a))
        df = n_a - 1
    else:  # the pooled-variance two-sample t the power formula is for
        a, b = rng.normal(delta, sd, (reps, n_a)), rng.normal(0.0, sd, (reps, n_b))
        pooled = ((n_a - 1) * a.var(1, ddof=1) + (n_b - 1) * b.var(1, ddof=1)) / (n_a + n_b - 2)
        t = (a.mean(1) - b.mean(1)) / np.sqrt(pooled * (1 / n_a + 1 / n_b))
        df = n_a + n_b - 2
    rejected = np.mean(np.abs(t) > stats.t.ppf(0.975, df))
    assert rejected == pytest.approx(0.8, abs=0.01)  # 3 binomial SEs at 40,000 draws


# --- differences of learner values ------------------------------------------------------------------------------


def test_welch_difference_is_scipys_welch_with_its_ci():
    rng = np.random.default_rng(2)
    a, b = rng.normal(0.5, 0.1, 30), rng.normal(0.3, 0.4, 50)
    d = welch_difference(np.append(a, np.nan), b)  # NaNs dropped
    ref = stats.ttest_ind(a, b, equal_var=False)
    ci = ref.confidence_interval(0.95)
    assert (d.t, d.p, d.df) == pytest.approx((ref.statistic, ref.pvalue, ref.df), rel=1e-12)
    assert (d.low, d.high) == pytest.approx((ci.low, ci.high), rel=1e-12)
    assert d.estimate == pytest.approx(a.mean() - b.mean()) and (d.n_a, d.n_b) == (30, 50)
    pooled = np.sqrt((29 * a.var(ddof=1) + 49 * b.var(ddof=1)) / 78)
    assert d.sd == pytest.approx(pooled) and d.detectable == pytest.approx(detectable_difference(pooled, 30, 50))
    assert d.boot_low < d.estimate < d.boot_high
    assert not welch_difference([1.0], b).valid and not welch_difference([1.0, 1.0], [2.0, 2.0]).valid


def test_a_known_difference_is_found_and_a_zero_difference_is_not():
    """Over repeated draws of 20 learners a side: a zero difference is 'found' at about alpha; a difference at the
    detectable size at about 80 %; the CI contains the true difference about 95 % of the time (Welch's is exact
    for normal data; here the SDs differ, 0.2 and 0.35)."""
    rng = np.random.default_rng(5)
    draws, n = 600, 20
    sd_pooled = np.sqrt((0.2**2 + 0.35**2) / 2)
    delta = detectable_difference(sd_pooled, n, n)
    found_zero = found_delta = covered = 0
    for _ in range(draws):
        noise_a, noise_b = rng.normal(0, 0.2, n), rng.normal(0, 0.35, n)
        zero = welch_difference(0.5 + noise_a, 0.5 + noise_b, n_boot=0)
        known = welch_difference(0.5 + delta + noise_a, 0.5 + noise_b, n_boot=0)
        found_zero += zero.p < 0.05
        found_delta += known.p < 0.05 and known.estimate > 0
        covered += known.low <= delta <= known.high
    assert found_zero / draws == pytest.approx(0.05, abs=0.027)  # ±3 binomial SEs
    assert found_delta / draws == pytest.approx(0.80, abs=0.05)  # Welch's df are a little lower than pooled
    assert covered / draws == pytest.approx(0.95, abs=0.027)


def test_bootstrap_ci_covers_about_95_percent_on_a_bimodal_condition():
    """A still group (≈ 0) beside reachers (≈ 0.5): the bootstrap CI of the difference still covers near 95 %."""
    rng = np.random.default_rng(7)
    draws, n, covered = 200, 20, 0
    for i in range(draws):
        a = np.where(rng.random(n) < 0.3, rng.normal(0.0, 0.01, n), rng.normal(0.5, 0.1, n))  # mean 0.35
        b = rng.normal(0.35, 0.15, n)
        d = welch_difference(a, b, rng=i, n_boot=500)
        covered += d.boot_low <= 0.0 <= d.boot_high
    assert covered / draws == pytest.approx(0.95, abs=0.05)  # percentile bootstrap runs a little narrow at n = 20


def test_paired_difference_is_scipys_paired_t():
    rng = np.random.default_rng(3)
    a = rng.normal(5.5, 0.3, 18)
    b = a + rng.normal(-0.1, 0.05, 18)
    d = paired_difference(a, np.append(b[:-1], np.nan))  # the pair with a NaN is dropped
    ref = stats.ttest_rel(a[:-1], b[:-1])
    ci = ref.confidence_interval(0.95)
    assert (d.t, d.p, d.low, d.high) == pytest.approx((ref.statistic, ref.pvalue, ci.low, ci.high), rel=1e-12)
    assert d.paired and d.n_a == 17 and d.estimate > 0 and d.p < 1e-6
    assert d.detectable == pytest.approx(detectable_difference(np.std(a[:-1] - b[:-1], ddof=1), 17))


def test_spread_difference_is_brown_forsythe_and_finds_a_known_spread():
    rng = np.random.default_rng(4)
    narrow, wide = rng.normal(0.4, 0.05, 20), rng.normal(0.4, 0.3, 20)
    d = spread_difference(wide, narrow)
    # equal n: Welch's t on |x − median| equals the pooled t, whose square is scipy's Brown–Forsythe statistic
    assert d.t**2 == pytest.approx(stats.levene(wide, narrow, center="median").statistic, rel=1e-9)
    assert d.p < 1e-4 and d.low > 0 and d.boot_low > 0
    same = spread_difference(rng.normal(0, 0.2, 20), rng.normal(3, 0.2, 20))
    assert same.low < 0 < same.high  # a shift is not a spread


# --- fractions (still learners) -----------------------------------------------------------------------------------


def test_fraction_difference_is_fisher_with_newcombes_interval():
    f = fraction_difference(56, 70, 48, 80)
    assert f.estimate == pytest.approx(0.2)
    assert (f.low, f.high) == pytest.approx((0.0524, 0.3339), abs=1e-4)  # Newcombe (1998), Table II, method 10
    assert f.p == pytest.approx(stats.fisher_exact([[56, 14], [48, 32]]).pvalue, rel=1e-12)
    h = (stats.norm.ppf(0.975) + stats.norm.ppf(0.8)) * np.sqrt(1 / 70 + 1 / 80)  # Cohen's h at 80 % power
    top = 0.6 + f.detectable
    assert 2 * np.arcsin(np.sqrt(top)) - 2 * np.arcsin(np.sqrt(0.6)) == pytest.approx(h)
    level = fraction_difference(12, 40, 12, 40)  # still learners at every onset alike: nothing to find
    assert level.estimate == 0 and level.p == 1.0 and level.low < 0 < level.high
    assert not fraction_difference(0, 0, 3, 10).valid


# --- convergence slopes -------------------------------------------------------------------------------------------


def test_learner_slopes_recover_known_lines_and_skip_learners_without_enough_points():
    steps = 5e6 + 5e4 * np.arange(1, 21)
    values = np.stack([0.3 + 0.02 * (steps - 5e6) / 1e6, 1.0 - 0.5 * (steps - 5e6) / 1e6, np.full(20, np.nan)])
    values[1, ::2] = np.nan  # gaps are fine
    values[2, :2] = [1.0, 2.0]  # two points are not enough
    np.testing.assert_allclose(learner_slopes(steps, values)[:2], [0.02, -0.5])
    assert np.isnan(learner_slopes(steps, values)[2])


def test_slope_ci_covers_the_true_slope():
    rng = np.random.default_rng(6)
    steps = 5e6 + 5e4 * np.arange(1, 21)
    covered, draws = 0, 400
    for _ in range(draws):
        slope = rng.normal(0.03, 0.02, 20)[:, None]  # learners' own slopes around 0.03 per 1M steps
        values = 0.4 + slope * (steps - 5e6) / 1e6 + rng.normal(0, 0.01, (20, 20))
        s = slope_ci(learner_slopes(steps, values))
        covered += s.low <= 0.03 <= s.high
    assert covered / draws == pytest.approx(0.95, abs=0.033)
    assert slope_ci([np.nan, 0.1]).flat and not slope_ci([0.1, 0.12, 0.11]).flat


# --- bad input ----------------------------------------------------------------------------------------------------


def test_bad_input_is_a_one_line_value_error():
    for call, match in [
        (lambda: detectable_difference(1.0, 20, 20, alpha=1.5), "alpha must lie in"),
        (lambda: detectable_difference(1.0, 20, 20, power=0.01), "power must lie in"),
        (lambda: detectable_difference(-1.0, 20, 20), "sd must be >= 0"),
        (lambda: fraction_difference(5, 3, 1, 4), "k_a=5 of n_a=3"),
        (lambda: learner_slopes(np.arange(3), np.zeros((2, 4))), "values must be"),
        (lambda: paired_difference([1, 2, 3], [1, 2]), "same shape"),
    ]:
        with pytest.raises(ValueError, match=match) as err:
            call()
        assert "\n" not in str(err.value)


def test_rounding_is_not_an_effect():
    """Two learners a side lie equally far from their median, so their deviations differ only by rounding: no
    spread test; values equal up to rounding: no Welch test (a t of 1e15 would otherwise 'hold')."""
    assert not spread_difference([0.1, 0.3], [1.0, 1.7]).valid
    assert not welch_difference([0.1 + 1e-17, 0.1], [0.3, 0.3 + 2e-17]).valid
    assert not paired_difference([1.0, 2.0, 3.0], [0.9, 1.9, 2.9]).valid  # a constant shift: no variance


def test_a_constant_side_is_tested_without_scipys_precision_warning():
    """One condition's learners all equal (float32 values, as a sweep's metrics are), the other's spread: Welch's
    t is defined (the spread side's variance) and scipy's result stands, but scipy warns "Precision loss occurred
    in moment calculation" on the constant side; a report of coinciding or still conditions printed one such
    warning per comparison. Every test here runs without it, with scipy's own numbers."""
    import warnings
    from sra.analysis.stats import brown_forsythe, paired, welch
    still = np.float32([0.175, 0.175, 0.175])
    moving = np.float32([-0.91, -1.18, -1.02])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        t = welch(still, moving)
        d = welch_difference(still, moving, n_boot=0)
        paired(still, moving)
        brown_forsythe(still, moving)
        slope_ci(still)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ref = stats.ttest_ind(still.astype(np.float64), moving.astype(np.float64), equal_var=False)
    assert np.isfinite(t.t) and t.t == pytest.approx(ref.statistic) and t.p == pytest.approx(ref.pvalue)
    assert d.valid and d.t == pytest.approx(ref.statistic)
