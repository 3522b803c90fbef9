"""The paper's findings, each tested on the data: a list of checks (one per β and comparison) and a verdict.

The unit of every verdict is the learner: one value per learner, its late-window mean (≥ 20 seeds per condition:
single learners are chaotic). A check states the learner-level difference the claim is about, oriented so that
the claim says it is > 0, with its 95 % CI (Welch's t; a bootstrap CI beside it) and the smallest difference the
run could detect at 80 % power (two-sample t, alpha .05 two-sided, from the pooled learner SD and the group sizes).
A check reads

  held                                          the difference is > 0 with p < alpha;
  not held: a difference ≥ X excluded (CI)      it is not, and the CI's upper bound X is what the run excludes;
  not held: reversed                            it is < 0 with p < alpha;
  not testable at this n                        no test (n < 2 a side), or even a difference of one learner SD
                                                would be missed (the detectable difference > 1 SD: `stats.
                                                MAX_DETECTABLE_EFFECT`) — a null that excludes nothing useful;
  not testable: a and b are the same program    the two conditions coincide under the run's budget (e.g. both
                                                onsets after its last decision: `io.coinciding_conditions`), so
                                                only their seeds differ and a difference would be noise.

A finding is held when every testable check is, not held when none is, partly held otherwise. A contrast of sets of
conditions (finding 3) is not testable when its two sides hold the same programs, and stays a test, saying which
conditions coincide across its sides, when they do not. Where a compared condition is still changing over the late
window (its slope's CI excludes 0), the check says that it compares end points of curves that have not converged.

Each check also carries the paper's method — Welch's t on pooled late summaries, split-half SD sets — for the
report's comparison with the paper's numbers. Those tests count each learner's 20 correlated summaries as
independent (pseudo-replication: t of 38–123 between SDs of 0.28 and 0.29); they are never the verdict.

Finding 3 is the paper's contrast: the fraction of still learners at onsets {0, 2M} against {400K, 800K}
(Fisher's exact test), and — like with like for "a few very good onset-0 agents" — onset 0's reaching (not still)
learners against those of 400K/800K, so that no maximum is set against a mean.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import paper
from .io import Condition, format_beta, format_steps
from .results import Results
from .stats import (
    MAX_DETECTABLE_EFFECT,
    Difference,
    Proportions,
    TTest,
    fraction_difference,
    sample_sd,
    slope_ci,
    spread_difference,
    welch,
    welch_difference,
)

HELD, NOT_HELD, NOT_TESTABLE = "held", "not held", "not testable"
MISSING = "not testable: condition missing"
NO_VALUES = "not testable: no learner has a value"
# What each check's difference is in (a finding's verdict states the largest excluded one in its unit).
REWARD_UNIT = "per episode"
SPREAD_UNIT = "per episode in mean absolute deviation"
STILL_UNIT = "in still fraction"
RT_UNIT = "decisions"
DISTANCE_UNIT = "distance units"


@dataclass(frozen=True)
class Check:
    text: str  # what is compared, with the learner-level numbers
    status: str  # HELD, NOT_HELD or NOT_TESTABLE: learner-level
    verdict: str  # "held: …", "not held: a difference ≥ X excluded (95 % CI [a, b])", "not testable at this n: …"
    pooled: bool | None = None  # the paper's method (pooled summaries, pseudo-replicated); None: none / not computable
    pooled_text: str = ""
    excluded: float = float("nan")  # X: the claimed-way difference the CI excludes (its upper bound; 0 if reversed)
    detectable: float = float("nan")  # smallest difference detectable at 80 % power
    unit: str = ""  # what the difference is in
    convergence: str = ""  # non-empty: the compared conditions are still changing over the late window
    coinciding: str = ""  # non-empty: the compared conditions are one program under the budget (why): not testable

    @property
    def passed(self) -> bool | None:
        """Learner level: True held, False not held, None not testable."""
        return {HELD: True, NOT_HELD: False}.get(self.status)


def _verdict_pooled(marks: list) -> str:
    testable = [m for m in marks if m is not None]
    passed = sum(m is True for m in testable)
    if not testable:
        return "not testable"
    if passed == len(testable):
        return "held"
    if passed == 0:
        return "not held"
    return f"partly held ({passed} of {len(testable)} checks)"


@dataclass(frozen=True)
class Finding:
    key: str
    claim: str
    checks: tuple[Check, ...]

    @property
    def n_coinciding(self) -> int:
        return sum(bool(c.coinciding) for c in self.checks)

    @property
    def n_testable(self) -> int:
        return sum(c.status != NOT_TESTABLE for c in self.checks)

    @property
    def n_passed(self) -> int:
        return sum(c.status == HELD for c in self.checks)

    @property
    def status(self) -> str:
        """HELD (every testable check held), NOT_HELD (none), NOT_TESTABLE (no check testable), or 'partly held'."""
        if not self.n_testable:
            return NOT_TESTABLE
        if self.n_passed == self.n_testable:
            return HELD
        return NOT_HELD if self.n_passed == 0 else "partly held"

    @property
    def verdict(self) -> str:
        """The learner-level verdict, saying what a null excludes."""
        status = self.status
        testable = [c for c in self.checks if c.status != NOT_TESTABLE]
        same = self.n_coinciding
        some = f" ({len(testable)} of {len(self.checks)} checks testable)" if len(testable) < len(self.checks) else ""
        if same:
            some = (f" ({len(testable)} of {len(self.checks)} checks testable; {same} compare conditions that are "
                    "the same program under this budget)")
        if status == NOT_TESTABLE:
            rest = [c for c in self.checks if not c.coinciding]
            note = (f" ({same} of {len(self.checks)} checks compare conditions that are the same program under this "
                    "budget)") if same else ""
            if all(c.verdict == MISSING for c in self.checks):
                return "not testable: the run lacks the conditions"
            if all(c.verdict == MISSING for c in rest):
                return "not testable: the compared conditions are the same program under this budget"
            if all(c.verdict in (MISSING, NO_VALUES) for c in rest):
                return "not testable: no learner has a value" + note
            return "not testable at this n" + note
        if status == HELD:
            return "held" + some
        if status == NOT_HELD:
            bounds: dict[str, float] = {}
            for c in testable:  # the largest excluded bound per unit: what every check of that unit excludes
                bounds[c.unit] = max(bounds.get(c.unit, 0.0), c.excluded)
            if all(b == 0 for b in bounds.values()):
                return f"not held: reversed in every check{some}"
            if not all(np.isfinite(list(bounds.values()))):
                return "not held" + some
            parts = [f"{_g(b)}{' ' + unit if unit else ''}" for unit, b in bounds.items()]
            return f"not held: a difference ≥ {' and ≥ '.join(parts)} excluded in every check{some}"
        return f"partly held ({self.n_passed} of {len(testable)} testable checks)"

    @property
    def verdict_pooled(self) -> str:
        """By the paper's method (pooled summaries; pseudo-replicated): never the verdict."""
        return _verdict_pooled([c.pooled for c in self.checks])

    @property
    def verdict_learners(self) -> str:  # the name before the learner-level verdict became the only one
        return self.verdict

    @property
    def detectable(self) -> dict[str, tuple[float, float]]:
        """unit -> (smallest, largest) detectable difference over the checks in that unit."""
        out: dict[str, list[float]] = {}
        for c in self.checks:
            if np.isfinite(c.detectable):
                out.setdefault(c.unit, []).append(c.detectable)
        return {unit: (min(d), max(d)) for unit, d in out.items()}

    @property
    def n_unconverged(self) -> int:
        return sum(bool(c.convergence) for c in self.checks)


# ------------------------------------------------------------------------------------------------- helpers
def _beta(beta: float) -> str:
    return f"β={format_beta(beta)}"


def _g(x: float, digits: int = 3) -> str:
    if x is None or np.isnan(x):
        return "–"
    return ("∞" if x > 0 else "−∞") if np.isinf(x) else f"{x:.{digits}g}"


def _missing(beta: float, *onsets: float) -> Check:
    names = ", ".join(format_steps(o) for o in onsets)
    return Check(f"{_beta(beta)}: no condition at onset {names}", NOT_TESTABLE, MISSING)


def flip(d: Difference) -> Difference:
    """The same comparison as b − a."""
    return replace(d, estimate=-d.estimate, low=-d.high, high=-d.low, t=-d.t, mean_a=d.mean_b, mean_b=d.mean_a,
                   n_a=d.n_b, n_b=d.n_a, boot_low=-d.boot_high, boot_high=-d.boot_low)


def judge(d: Difference, alpha: float) -> tuple[str, str, float]:
    """(status, verdict text, excluded bound) of a learner-level difference whose claim is d > 0."""
    ci = f"95 % CI [{_g(d.low)}, {_g(d.high)}]"
    if not d.valid:
        if min(d.n_a, d.n_b) == 0:
            return NOT_TESTABLE, NO_VALUES, np.nan
        why = "no variance" if d.n_a > 1 and d.n_b > 1 else "a test needs 2 learners a side"
        n = f"n = {d.n_a}" if d.paired else f"n = {d.n_a}, {d.n_b}"
        return NOT_TESTABLE, f"not testable at this n ({n}: {why})", np.nan
    if d.p < alpha and d.estimate > 0:
        return HELD, f"held: {d.estimate:+.3g}, {ci}, {_p(d.p)}", np.nan
    if d.p < alpha:
        return NOT_HELD, f"not held: reversed ({d.estimate:+.3g}, {ci}): any difference the claimed way excluded", 0.0
    if not d.detectable_d <= MAX_DETECTABLE_EFFECT:
        return (NOT_TESTABLE, f"not testable at this n: only a difference ≥ {_g(d.detectable)} "
                f"({d.detectable_d:.2f} learner SDs) is detectable at 80 % power ({ci})", np.nan)
    return NOT_HELD, f"not held: a difference ≥ {_g(d.high)} excluded ({ci})", max(float(d.high), 0.0)


def judge_fractions(f: Proportions, alpha: float) -> tuple[str, str, float]:
    """As `judge`, for a difference of fractions (Fisher's exact test; Newcombe's CI)."""
    ci = f"95 % CI [{_g(f.low)}, {_g(f.high)}]"
    if not f.valid:
        return NOT_TESTABLE, "not testable (no learners on a side)", np.nan
    if f.p < alpha and f.estimate > 0:
        return HELD, f"held: {f.estimate:+.3g}, {ci}, Fisher's exact {_p(f.p)}", np.nan
    if f.p < alpha:
        return NOT_HELD, f"not held: reversed ({f.estimate:+.3g}, {ci}, Fisher's exact {_p(f.p)})", 0.0
    if not f.detectable_h <= MAX_DETECTABLE_EFFECT:
        return (NOT_TESTABLE, f"not testable at this n: only an excess ≥ {_g(f.detectable)} is detectable at 80 % "
                f"power (Cohen's h {f.detectable_h:.2f}; {ci})", np.nan)
    return NOT_HELD, (f"not held: an excess ≥ {_g(f.high)} excluded ({ci}, Fisher's exact {_p(f.p)})"), max(f.high, 0.0)


def same_program(conds: list[Condition], why: str) -> str:
    """The verdict of a check between conditions that are one program under the run's budget."""
    return f"{NOT_TESTABLE}: {_names(conds)} are the same program under this budget ({why})"


def _names(conds: list[Condition]) -> str:
    names = [c.name for c in conds]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _across(res: Results, side_a: list[Condition], side_b: list[Condition]) -> tuple[list[str], str]:
    """(['a is the same program as b and c', ...], why of the first): the conditions of a set contrast that are one
    program with conditions of the other side."""
    parts, why = [], ""
    for a in side_a:
        same = [b for b in side_b if res.same_program(a, b)]
        if same:
            parts.append(f"{a.name} is the same program as {_names(same)}")
            why = why or res.same_program(a, same[0])
    return parts, why


def _set_contrast_coincides(res: Results, side_a: list[Condition], side_b: list[Condition]) -> tuple[str, str]:
    """(why, note) for a contrast of two sets of conditions: why is non-empty when both sides hold the same
    programs (every condition of each side is the same program as one of the other: nothing to test); else note
    names the pairs across the sides that are one program (the contrast stays a test of the others)."""
    pairs, why = _across(res, side_a, side_b)
    if not pairs:
        return "", ""
    if all(any(res.same_program(a, b) for b in other) for side, other in ((side_a, side_b), (side_b, side_a))
           for a in side):
        return why, ""
    return "", f"; under this budget {'; '.join(pairs)}, so the contrast rests on the other conditions"


def _p(p: float) -> str:
    from .stats import format_p
    return format_p(p)


def _numbers(d: Difference, label_a: str, label_b: str) -> str:
    boot = f"; bootstrap [{_g(d.boot_low)}, {_g(d.boot_high)}]" if np.isfinite(d.boot_low) else ""
    n = f"n = {d.n_a}" if d.paired else f"n = {d.n_a}, {d.n_b}"
    return (f"{label_a} {_g(d.mean_a, 4)} vs {label_b} {_g(d.mean_b, 4)} ({n}): {_g(d.estimate)}{boot}; "
            f"detectable at 80 % power {_g(d.detectable)}")


def convergence(res: Results, metric: str, conds: list[Condition], learners: list[np.ndarray] | None = None) -> str:
    """'' when every compared condition's late-window slope of `metric` is ~0 (CI contains 0); else a flag naming
    the conditions still changing and, for two, how fast the gap between them moves. learners: the compared
    learners of each condition (default: all of them)."""
    learners = [c.learners for c in conds] if learners is None else learners
    slopes = [(c, slope_ci(res.slopes[metric][ls])) for c, ls in zip(conds, learners)]
    moving = [(c, s) for c, s in slopes if not s.flat]
    if not moving:
        return ""
    parts = [f"onset {format_steps(c.onset)} {s.mean:+.3g} [{_g(s.low)}, {_g(s.high)}]" for c, s in moving]
    text = f"end points of unconverged curves: per 1M steps {'; '.join(parts)}"
    if len(conds) == 2:
        gap = welch_difference(res.slopes[metric][learners[0]], res.slopes[metric][learners[1]], res.seed, 0)
        if gap.valid:
            text += f"; the gap moves {gap.estimate:+.3g} [{_g(gap.low)}, {_g(gap.high)}]"
    return text


def _pooled(test: TTest, higher: bool, alpha: float) -> tuple[bool | None, str]:
    if not test.valid:
        return None, "paper's method (pooled summaries): not computable"
    passed = test.favours_a(alpha) if higher else test.favours_b(alpha)
    return passed, (f"paper's method (pooled summaries, pseudo-replicated): {_g(test.mean_a, 4)} vs "
                    f"{_g(test.mean_b, 4)}, {test.describe()}")


def _compare(res: Results, metric: str, beta: float, a: float, b: float, higher: bool, unit: str,
             sd: bool = False, reaching: bool = False) -> Check:
    """Is the paper-onset condition a's learner mean of metric (or its spread) higher (lower) than b's?
    reaching: compare only learners that are not still (a still learner's few touches give a noisy response
    time, and Fig. 5 leaves them out too); the check says how many were left out."""
    conds = res.paper_conditions(beta)
    if a not in conds or b not in conds:
        return _missing(beta, *(o for o in (a, b) if o not in conds))
    first, second = (conds[a], conds[b]) if higher else (conds[b], conds[a])
    still = res.still_mask()
    la, lb = ((c.learners[~still[c.learners]] if reaching else c.learners) for c in (first, second))
    means = res.learner_late_means(metric)
    d = (spread_difference if sd else welch_difference)(means[la], means[lb], res.seed)
    status, verdict, excluded = judge(d, res.alpha)
    coinciding = res.same_program(first, second)
    what = "spread (mean |x − median|)" if sd else "mean"
    if reaching:
        what += (f" of reaching learners (still excluded: {first.learners.size - la.size} of {first.learners.size} "
                 f"at {format_steps(first.onset)}, {second.learners.size - lb.size} of {second.learners.size} at "
                 f"{format_steps(second.onset)})")
    claim = f"onset {format_steps(first.onset)} − onset {format_steps(second.onset)}"
    text = f"{_beta(beta)}: {what}, {claim} (claim: > 0): " + _numbers(d, f"onset {format_steps(first.onset)}",
                                                                       f"onset {format_steps(second.onset)}")
    if sd:
        text += f"; learner SDs {_g(sample_sd(means[la]))} vs {_g(sample_sd(means[lb]))}"
        pooled, pooled_text = _pooled(res.sd_test(metric, first, second), True, res.alpha)
        pooled_text = pooled_text.replace("(pooled summaries", "(split-half SDs of pooled summaries")
    else:
        window = res.window.values[metric]
        pooled, pooled_text = _pooled(welch(window[la].ravel(), window[lb].ravel()), True, res.alpha)
    if coinciding:  # one program: any difference is seed noise, whatever a test says
        return Check(text, NOT_TESTABLE, same_program([first, second], coinciding), None,
                     "paper's method (pooled summaries): not applied (the same program)", unit=unit,
                     coinciding=coinciding)
    return Check(text, status, verdict, pooled, pooled_text, excluded, d.detectable, unit,
                 convergence(res, metric, [first, second], [la, lb]))


# ------------------------------------------------------------------------------------------------ findings
def intermediate_onsets_win(res: Results) -> Finding:
    checks = [
        _compare(res, "return", beta, i, e, higher=True, unit=REWARD_UNIT)
        for beta in res.entropies()
        for i in paper.INTERMEDIATE
        for e in paper.EXTREME
    ]
    return Finding("reward", "Onsets 400K and 800K reach higher late cumulative reward than onsets 0 and 2M.", tuple(checks))


def zero_onset_more_variable(res: Results) -> Finding:
    checks = [
        _compare(res, "return", beta, 0.0, i, higher=True, sd=True, unit=SPREAD_UNIT)
        for beta in res.entropies()
        for i in paper.INTERMEDIATE
    ]
    return Finding(
        "variability", "Onset 0 gives more variable late cumulative reward across learners than 400K and 800K.",
        tuple(checks),
    )


def isi_centering(res: Results) -> Finding:
    checks = []
    for beta in res.entropies():
        for cond in res.compared_conditions(beta):
            d = flip(res.isi_difference(cond))  # whole episode − ISI: > 0 when agents wait nearer during the ISI
            status, verdict, excluded = judge(d, res.alpha)
            test = res.isi_vs_episode(cond)
            pooled = test.favours_b(res.alpha) if test.valid else None
            text = (f"{_beta(beta)}, onset {format_steps(cond.onset)}: distance to optimal, whole episode − ISI "
                    f"(paired; claim: > 0): " + _numbers(d, "episode", "ISI"))
            pooled_text = (f"paper's method (pooled summaries, pseudo-replicated): ISI {_g(test.mean_a, 4)} vs episode "
                           f"{_g(test.mean_b, 4)}, {test.describe()}" if test.valid else "")
            checks.append(Check(text, status, verdict, pooled, pooled_text, excluded, d.detectable, DISTANCE_UNIT))
    return Finding(
        "centering", "During the ISI agents wait nearer the optimal position than over the whole episode.", tuple(checks)
    )


def curriculum_centres_better(res: Results) -> Finding:
    checks = [
        _compare(res, "isi_distance_to_optimal", beta, i, e, higher=False, unit=DISTANCE_UNIT)
        for beta in res.entropies()
        for i in paper.INTERMEDIATE
        for e in paper.EXTREME
    ]
    return Finding(
        "centering_curriculum",
        "Curriculum onsets 400K and 800K wait nearer the optimal position during the ISI than onsets 0 and 2M "
        "(the Discussion's claim; §3.3.1 reports whole-episode distances 0 → 5.28, 800K → 5.26, 400K → 5.79).",
        tuple(checks),
    )


def late_onset_slower(res: Results) -> Finding:
    checks = [
        _compare(res, "response_time", beta, 2_000_000.0, i, higher=True, unit=RT_UNIT, reaching=True)
        for beta in res.entropies()
        for i in paper.INTERMEDIATE
    ]
    return Finding("slower", "Onset 2M agents respond more slowly late in training than 400K and 800K agents (reaching "
                   "learners).", tuple(checks))


def _still_contrast(res: Results, beta: float, conds: dict[float, Condition], still: np.ndarray) -> Check:
    """Still fraction at onsets {0, 2M} − at {400K, 800K}: Fisher's exact test on the counts."""
    extreme = [conds[o] for o in paper.EXTREME]
    middle = [conds[o] for o in paper.INTERMEDIATE]
    k_e = [int(still[c.learners].sum()) for c in extreme]
    k_m = [int(still[c.learners].sum()) for c in middle]
    n_e = [c.learners.size for c in extreme]
    n_m = [c.learners.size for c in middle]
    f = fraction_difference(sum(k_e), sum(n_e), sum(k_m), sum(n_m))
    status, verdict, excluded = judge_fractions(f, res.alpha)
    why, note = _set_contrast_coincides(res, extreme, middle)
    text = (
        f"{_beta(beta)}: still fraction (late touches < {res.still_touches:g} per episode), onsets {{0, 2M}} − "
        f"{{400K, 800K}} (claim: > 0): {sum(k_e)} of {sum(n_e)} ({k_e[0]} at 0, {k_e[1]} at 2M) vs {sum(k_m)} of "
        f"{sum(n_m)} ({k_m[0]} at 400K, {k_m[1]} at 800K): {_g(f.estimate)} (CI: Newcombe's); odds ratio "
        f"{_g(f.odds_ratio)} [{_g(f.or_low)}, {_g(f.or_high)}]; detectable excess at 80 % power {_g(f.detectable)}"
    ) + note
    if why:
        return Check(text, NOT_TESTABLE, same_program(extreme + middle, why), None,
                     "no pooled test (the paper read the still group off Fig. 4)", unit=STILL_UNIT, coinciding=why)
    return Check(text, status, verdict, None, "no pooled test (the paper read the still group off Fig. 4)", excluded,
                 f.detectable, STILL_UNIT)


def _movers(res: Results, beta: float, conds: dict[float, Condition], still: np.ndarray) -> Check:
    """Onset 0's reaching learners against those of 400K and 800K (still learners excluded on both sides)."""
    reward = res.learner_late_means("return")
    zero = conds[0.0]
    middle = np.concatenate([conds[o].learners for o in paper.INTERMEDIATE])
    movers_0 = zero.learners[~still[zero.learners]]
    movers_m = middle[~still[middle]]
    d = welch_difference(reward[movers_0], reward[movers_m], res.seed)
    status, verdict, excluded = judge(d, res.alpha)
    middle_conds = [conds[o] for o in paper.INTERMEDIATE]
    why, note = _set_contrast_coincides(res, [zero], middle_conds)
    best = float(np.nanmax(reward[zero.learners])) if np.isfinite(reward[zero.learners]).any() else np.nan
    best_m = float(np.nanmax(reward[middle])) if np.isfinite(reward[middle]).any() else np.nan
    text = (
        f"{_beta(beta)}: reaching (not still) learners' mean, onset 0 − onsets {{400K, 800K}} (claim: > 0; "
        f"still learners excluded: {zero.learners.size - movers_0.size} of {zero.learners.size} at 0, "
        f"{middle.size - movers_m.size} of {middle.size} at 400K/800K): "
        + _numbers(d, "onset 0", "400K/800K") + f"; best learner {_g(best, 4)} vs {_g(best_m, 4)}"
        + note
    )
    pooled = welch(res.window.values["return"][movers_0].ravel(), res.window.values["return"][movers_m].ravel())
    p_mark, p_text = _pooled(pooled, True, res.alpha)
    if why:
        return Check(text, NOT_TESTABLE, same_program([zero] + middle_conds, why), None,
                     "paper's method (pooled summaries): not applied (the same program)", unit=REWARD_UNIT,
                     coinciding=why)
    return Check(text, status, verdict, p_mark, p_text, excluded, d.detectable, REWARD_UNIT,
                 convergence(res, "return", [zero] + [conds[o] for o in paper.INTERMEDIATE]))


def zero_onset_splits(res: Results) -> Finding:
    """The paper's contrast: a still group at onsets 0 and 2M, none at 400K/800K (Fisher's exact test on the still
    fractions), and onset 0's reaching learners better than 400K/800K's (like with like: still learners out of
    both sides)."""
    still = res.still_mask()
    checks = []
    for beta in res.entropies():
        conds = res.paper_conditions(beta)
        absent = [o for o in paper.ONSETS if o not in conds]
        if absent:
            checks.append(_missing(beta, *absent))
            continue
        checks.append(_still_contrast(res, beta, conds, still))
        checks.append(_movers(res, beta, conds, still))
    return Finding(
        "bimodal",
        "Onsets 0 and 2M hold a still group that never learns to reach, 400K and 800K do not; onset 0's reaching "
        "agents do better than 400K/800K's.",
        tuple(checks),
    )


def findings(res: Results) -> list[Finding]:
    """All findings, in the paper's order."""
    return [
        intermediate_onsets_win(res),
        zero_onset_more_variable(res),
        zero_onset_splits(res),
        late_onset_slower(res),
        isi_centering(res),
        curriculum_centres_better(res),
    ]
