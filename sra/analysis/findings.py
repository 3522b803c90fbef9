"""The paper's findings, each tested on the data: a list of checks (one per β and comparison) and a verdict.

A check passes when the difference goes the paper's way and Welch's (or, for ISI vs whole episode, a
paired) t-test gives p < alpha. Conditions are matched to the paper's onsets (0, 400K, 800K, 2M) per β;
ISI centering is checked in every compared condition (all of a β's, or the paper's onsets on a fine grid).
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
    passed: bool | None  # None: not testable (a condition is missing or a test is not computable)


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
        if self.n_testable == 0:
            return "not testable"
        if self.n_passed == self.n_testable:
            return "holds"
        if self.n_passed == 0:
            return "does not hold"
        return f"partly holds ({self.n_passed} of {self.n_testable} checks)"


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
    what = "split-half SD" if sd else "mean"
    sign = ">" if higher else "<"
    text = (
        f"{_beta(beta)}: {what} onset {format_steps(a)} {sign} onset {format_steps(b)}: "
        f"{test.mean_a:.4g} vs {test.mean_b:.4g}, {test.describe()}"
    )
    if not test.valid:
        return Check(text, None)
    return Check(text, test.favours_a(res.alpha) if higher else test.favours_b(res.alpha))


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
            text = (
                f"{_beta(beta)}, onset {format_steps(cond.onset)}: ISI {test.mean_a:.4g} vs whole episode "
                f"{test.mean_b:.4g} (paired), {test.describe()}"
            )
            checks.append(Check(text, test.favours_b(res.alpha) if test.valid else None))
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
    """A 'still' group and a few very good agents at onset 0: the best 0-onset learner beats the 400K/800K means."""
    still = set(res.still_learners().tolist())
    reward = res.learner_late_means("return")
    checks = []
    for beta in res.entropies():
        conds = res.paper_conditions(beta)
        if 0.0 not in conds:
            checks.append(_missing(beta, 0.0))
            continue
        zero = conds[0.0]
        n_still = len(still & set(zero.learners.tolist()))
        checks.append(
            Check(
                f"{_beta(beta)}: {n_still} of {zero.learners.size} onset-0 learners are still "
                f"(late touches < {res.still_touches:g} per episode)",
                n_still > 0,
            )
        )
        best = float(np.nanmax(reward[zero.learners])) if np.isfinite(reward[zero.learners]).any() else np.nan
        for onset in paper.INTERMEDIATE:
            if onset not in conds:
                checks.append(_missing(beta, onset))
                continue
            samples = res.window.samples("return", conds[onset])
            mean = float(samples.mean()) if samples.size else np.nan
            checks.append(
                Check(
                    f"{_beta(beta)}: best onset-0 learner {best:.4g} vs onset {format_steps(onset)} mean {mean:.4g}",
                    bool(best > mean) if np.isfinite(best) and np.isfinite(mean) else None,
                )
            )
    return Finding(
        "bimodal",
        "Onset 0 splits into a still group that never learns to reach and a few agents better than the 400K/800K means.",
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
