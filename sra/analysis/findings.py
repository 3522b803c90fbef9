"""The paper's findings, each tested on the data: a list of checks (one per β and comparison) and two verdicts.

Every check is made twice. *Pooled*: on all late-window summaries of a condition's learners pooled, the unit of the
paper's own tests (5 runs × 20 summaries; its t(396)-style numbers) — summaries of one learner are not
independent, so this overstates the evidence. *Learners*: on one value per learner (its late-window mean), the
test a claim about conditions needs (≥ 20 seeds per condition: single learners are chaotic). A check passes when
the difference goes the paper's way with p < alpha: Welch's t for means, the Brown–Forsythe test (Levene's,
centred on medians) for the spread of learner means, split-half SD sets for the pooled spread, a paired t for ISI
vs whole episode. Verdicts: held (every testable check passes), not held (none), partly held (k of n), not
testable. Conditions are matched to the paper's onsets (0, 400K, 800K, 2M) per β; ISI centering is checked in every
compared condition (all of a β's, or the paper's onsets on a fine grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import paper
from .io import format_beta, format_steps
from .results import Results


@dataclass(frozen=True)
class Check:
    text: str
    passed: bool | None  # pooled summaries; None: not testable (a condition is missing or a test not computable)
    passed_learners: bool | None = None  # one value per learner


def _verdict(results: list) -> str:
    testable = [r for r in results if r is not None]
    passed = sum(r is True for r in testable)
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
    def n_testable(self) -> int:
        return sum(c.passed is not None for c in self.checks)

    @property
    def n_passed(self) -> int:
        return sum(c.passed is True for c in self.checks)

    @property
    def verdict(self) -> str:
        """On pooled summaries (the paper's unit)."""
        return _verdict([c.passed for c in self.checks])

    @property
    def verdict_learners(self) -> str:
        """On one value per learner."""
        return _verdict([c.passed_learners for c in self.checks])


def _beta(beta: float) -> str:
    return f"β={format_beta(beta)}"


def _missing(beta: float, *onsets: float) -> Check:
    names = ", ".join(format_steps(o) for o in onsets)
    return Check(f"{_beta(beta)}: no condition at onset {names}", None)


def _compare(res: Results, metric: str, beta: float, a: float, b: float, higher: bool, sd: bool = False) -> Check:
    """Does the paper-onset condition a have a higher (or lower) mean of metric, or of its split-half SDs, than b?"""
    conds = res.paper_conditions(beta)
    if a not in conds or b not in conds:
        return _missing(beta, *(o for o in (a, b) if o not in conds))
    test = (res.sd_test if sd else res.welch)(metric, conds[a], conds[b])
    learn = (res.spread_learners if sd else res.welch_learners)(metric, conds[a], conds[b])
    what = "split-half SD" if sd else "mean"
    sign = ">" if higher else "<"
    text = (
        f"{_beta(beta)}: {what} onset {format_steps(a)} {sign} onset {format_steps(b)}: pooled "
        f"{test.mean_a:.4g} vs {test.mean_b:.4g}, {test.describe()}; learners "
        f"{'SD ' if sd else ''}{learn.mean_a:.4g} vs {learn.mean_b:.4g} (n = {learn.n_a}, {learn.n_b}), "
        f"{learn.describe()}"
    )

    def verdict(t):
        if not t.valid:
            return None
        return t.favours_a(res.alpha) if higher else t.favours_b(res.alpha)

    return Check(text, verdict(test), verdict(learn))


def intermediate_onsets_win(res: Results) -> Finding:
    checks = [
        _compare(res, "return", beta, i, e, higher=True)
        for beta in res.entropies()
        for i in paper.INTERMEDIATE
        for e in paper.EXTREME
    ]
    return Finding("reward", "Onsets 400K and 800K reach higher late cumulative reward than onsets 0 and 2M.", tuple(checks))


def zero_onset_more_variable(res: Results) -> Finding:
    checks = [
        _compare(res, "return", beta, 0.0, i, higher=True, sd=True) for beta in res.entropies() for i in paper.INTERMEDIATE
    ]
    return Finding(
        "variability", "Onset 0 gives more variable late cumulative reward (split-half SD) than 400K and 800K.", tuple(checks)
    )


def isi_centering(res: Results) -> Finding:
    checks = []
    for beta in res.entropies():
        for cond in res.compared_conditions(beta):
            test = res.isi_vs_episode(cond)
            learn = res.isi_vs_episode_learners(cond)
            text = (
                f"{_beta(beta)}, onset {format_steps(cond.onset)}: ISI {test.mean_a:.4g} vs whole episode "
                f"{test.mean_b:.4g} (paired), pooled {test.describe()}; learners {learn.describe()}"
            )
            checks.append(Check(text, test.favours_b(res.alpha) if test.valid else None,
                                learn.favours_b(res.alpha) if learn.valid else None))
    return Finding(
        "centering", "During the ISI agents wait nearer the optimal position than over the whole episode.", tuple(checks)
    )


def curriculum_centres_better(res: Results) -> Finding:
    checks = [
        _compare(res, "isi_distance_to_optimal", beta, i, e, higher=False)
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
        _compare(res, "response_time", beta, 2_000_000.0, i, higher=True) for beta in res.entropies() for i in paper.INTERMEDIATE
    ]
    return Finding("slower", "Onset 2M agents respond more slowly late in training than 400K and 800K agents.", tuple(checks))


def zero_onset_splits(res: Results) -> Finding:
    """A 'still' group at onsets 0 and 2M and a few very good agents at onset 0: still learners at 0 and 2M, and
    the best 0-onset learner beats the 400K/800K means."""
    still = set(res.still_learners().tolist())
    reward = res.learner_late_means("return")
    checks = []
    for beta in res.entropies():
        conds = res.paper_conditions(beta)
        if 0.0 not in conds:
            checks.append(_missing(beta, 0.0))
            continue
        zero = conds[0.0]
        for onset in (0.0, 2_000_000.0):
            if onset not in conds:
                checks.append(_missing(beta, onset))
                continue
            members = conds[onset].learners
            n_still = len(still & set(members.tolist()))
            checks.append(
                Check(
                    f"{_beta(beta)}: {n_still} of {members.size} onset-{format_steps(onset)} learners are still "
                    f"(late touches < {res.still_touches:g} per episode)",
                    n_still > 0, n_still > 0,
                )
            )
        best = float(np.nanmax(reward[zero.learners])) if np.isfinite(reward[zero.learners]).any() else np.nan
        for onset in paper.INTERMEDIATE:
            if onset not in conds:
                checks.append(_missing(beta, onset))
                continue
            samples = res.window.samples("return", conds[onset])
            mean = float(samples.mean()) if samples.size else np.nan
            ok = bool(best > mean) if np.isfinite(best) and np.isfinite(mean) else None
            checks.append(
                Check(f"{_beta(beta)}: best onset-0 learner {best:.4g} vs onset {format_steps(onset)} mean {mean:.4g}",
                      ok, ok)
            )
    return Finding(
        "bimodal",
        "Onsets 0 and 2M hold a still group that never learns to reach; onset 0 also a few agents better than the "
        "400K/800K means.",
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
