"""REPORT.md: the run, the findings (learner-level verdicts), convergence, late-window tables, learner-level
differences, the paper's own (pooled, pseudo-replicated) tests beside its numbers, figures."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from . import paper
from .figures import make_figures
from .findings import Finding, findings
from .io import ENV_SHOWN, METRIC_LABELS, Condition, format_beta, format_steps, load_run, static_env_values
from .results import COMPARED_METRICS, Results, compute_results
from .stats import MAX_DETECTABLE_EFFECT, N_SPLITS, Difference, TTest, format_p, sample_sd
from .summaries import PAPER_WINDOW

REPORT_NAME = "REPORT.md"
FIGURE_DIR = "figures"
SECTIONS = (
    "## Run",
    "## Findings",
    "## Convergence",
    "## Late-window summary",
    "## Cumulative reward: learner-level differences",
    "## Other metrics: learner-level differences",
    "## The paper's method (pseudo-replicated)",
    "## Beside the paper",
    "## Figures",
)
SHORT = {
    "return": "reward",
    "touches": "touches",
    "response_time": "RT",
    "distance_moved": "moved",
    "distance_to_optimal": "dist. optimal",
    "isi_distance_to_optimal": "ISI dist. optimal",
}
PSEUDO = ("pseudo-replicated: each learner's 20 correlated late summaries counted as independent samples, so its "
          "t and p overstate the evidence; the paper's method, set beside the paper's numbers, never a verdict")


NO_PAIRS = "_Nothing to compare: needs two conditions with the same β (or the paper's onsets)._"
NO_PAPER_ONSETS = "_No conditions at the paper's onsets (0, 400K, 800K, 2M)._"


def _table(header: list[str], rows: list[list[str]], empty: str = NO_PAIRS) -> list[str]:
    if not rows:
        return [empty, ""]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows] + [""]


def _g(x: float, digits: int = 3) -> str:
    if x is None or np.isnan(x):
        return "–"
    return ("∞" if x > 0 else "−∞") if np.isinf(x) else f"{x:.{digits}g}"


def _mean_sd(x: np.ndarray, n_total: int | None = None) -> str:
    """'mean ± SD' of the finite values; '(n)' appended when some of n_total are missing."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return "–"
    sd = x.std(ddof=1) if x.size > 1 else 0.0
    n = f" ({x.size})" if n_total is not None and x.size < n_total else ""
    return f"{_g(x.mean(), 4)} ± {_g(sd, 2)}{n}"


def _t(test: TTest) -> list[str]:
    """[t (df), p] cells."""
    if not test.valid:
        return ["–", "–"]
    return [f"{test.t:.2f} ({test.df:.1f})", format_p(test.p).removeprefix("p ").removeprefix("= ")]


SAME_PROGRAM_CELL = "not testable: the same program"


def _same(cells: list[str], same: str) -> list[str]:
    """The cells with the last (p) replaced when the two conditions are one program under the budget."""
    return cells[:-1] + [SAME_PROGRAM_CELL] if same else cells


def _diff_cells(d: Difference, same: str = "") -> list[str]:
    """[a − b, 95 % CI, bootstrap CI, detectable, p] cells of a learner-level difference; same: why the two
    conditions are one program under the budget (p then reads not testable)."""
    if not d.valid:
        return _same([_g(d.estimate), "–", "–", _g(d.detectable), "–"], same)
    boot = f"[{_g(d.boot_low)}, {_g(d.boot_high)}]" if np.isfinite(d.boot_low) else "–"
    return _same([_g(d.estimate), f"[{_g(d.low)}, {_g(d.high)}]", boot, _g(d.detectable),
                  format_p(d.p).removeprefix("p ").removeprefix("= ")], same)


# ------------------------------------------------------------------------------------------------------ run
def _env_values(config: dict, values: dict | None = None) -> str:
    """What the run's env ran with: `values` when given (a condition's own), else config.json's `env_values`,
    else what its (possibly legacy) preset means."""
    label = ""
    if values is None:
        values, label = static_env_values(config)
        if values is None:
            return label
    if not values:
        return "not recorded"
    shown = ", ".join(f"{k} {values[k]}" for k in ENV_SHOWN if k in values)
    return (label + shown).strip()


def _run_section(res: Results) -> list[str]:
    run = res.run
    partial = (
        f"yes: training stopped at {format_steps(run.steps_reached)} of {format_steps(run.steps_planned)} planned steps"
        if run.partial
        else "no"
    )
    envs = {c.index: _env_values(run.config, res.env.get(c.index) or None) for c in run.conditions}
    one_env = len(set(envs.values())) == 1
    source = " (each learner's own values, metrics.npz `env_*`)" if any(k.startswith("env_") for k in run.learner_extras) else ""
    rows = [
        ["run directory", f"`{run.path}`"],
        ["steps planned / reached", f"{run.steps_planned:,} / {run.steps_reached:,}"],
        ["PPO updates", f"{run.n_updates}"],
        ["summary frequency", f"{res.summary.freq:,} learner steps"],
        ["learners", f"{run.n_learners} in {len(run.conditions)} conditions"],
        ["partial", partial],
        ["late window", res.window.note],
        ["split-half resampling", f"{res.n_splits} splits per condition, seed {res.seed} (the paper's method only)"],
        ["still learner", f"late touches < {res.still_touches:g} per episode"],
        ["env" + source, next(iter(envs.values())) if one_env else "by condition (below)"],
    ]
    if "hypothesis" in run.config:
        rows.append(["hypothesis", str(run.config["hypothesis"])])
    if res.env_mismatch:
        rows.append(["config.json `env_values`", "**contradicted by the learners' own values**: "
                     + "; ".join(res.env_mismatch) + " — the learners' values are used"])
    lines = ["## Run", ""] + _table(["", ""], rows)
    header = ["condition", "name", "onset", "β", "learners", "seeds"] + ([] if one_env else ["env"])
    table = []
    for c in run.conditions:
        row = [c.label, c.name, format_steps(c.onset), format_beta(c.entropy_coef), str(c.learners.size),
               ", ".join(str(s) for s in run.seed[c.learners])]
        table.append(row + ([] if one_env else [envs[c.index]]))
    return lines + _table(header, table)


# ------------------------------------------------------------------------------------------------- findings
def _findings_section(found: list[Finding], res: Results) -> list[str]:
    lines = [
        "## Findings",
        "",
        "Every verdict is a test on learners: one value per learner, its late-window mean. A check gives the "
        "learner-level difference the claim is about (oriented so that the claim says it is > 0) with its 95 % CI "
        "(Welch's t; a percentile bootstrap CI beside it) and the smallest difference the run could detect at 80 % "
        f"power (two-sample t, alpha {res.alpha:g} two-sided, from the pooled learner SD and the group sizes). "
        f"**held**: > 0 with p < {res.alpha:g}; **not held: a difference ≥ X excluded**: not significant, and X is "
        "the CI's upper bound (**reversed**: significantly < 0); **not testable at this n**: no test, or only a "
        f"difference larger than {MAX_DETECTABLE_EFFECT:g} learner SD is detectable, so a null would exclude "
        "nothing useful. A finding is held when every testable check is. Where a compared condition is still "
        "changing over the late window (its slope's CI excludes 0: see Convergence), the check compares end "
        "points of unconverged curves and says so. The last column is the paper's own method (" + PSEUDO + ").",
        "",
    ]
    if res.coinciding:
        lines[-2] += (" **not testable: a and b are the same program under this budget**: the two conditions "
                      "coincide under the run's budget (see the note at the top), so only their seeds differ.")
    rows = []
    for i, f in enumerate(found, 1):
        det = "; ".join(f"{_g(lo) if _g(lo) == _g(hi) else f'{_g(lo)}–{_g(hi)}'} {unit}".strip()
                        for unit, (lo, hi) in f.detectable.items()) or "–"
        rows.append([f"{i}. {f.claim}", f"**{f.verdict}**", det, f"{f.n_unconverged} of {len(f.checks)}",
                     f.verdict_pooled])
    lines += _table(["finding", "verdict (learners)", "detectable at 80 % power", "end points unconverged",
                     "the paper's method (pseudo-replicated)"], rows)
    lines += ["Checks (✓ held, ✗ not held, – not testable; after the slash the paper's pooled method):", ""]
    mark = {True: "✓", False: "✗", None: "–"}
    for i, f in enumerate(found, 1):
        lines.append(f"- **{i}. {f.claim}** — {f.verdict}")
        for c in f.checks:
            lines.append(f"    - {mark[c.passed]}/{mark[c.pooled]} **{c.verdict}** · {c.text}")
            if c.convergence:
                lines.append(f"        - ⚠ {c.convergence}")
            if c.pooled_text:
                lines.append(f"        - {c.pooled_text}")
    return lines + [""]


# ---------------------------------------------------------------------------------------------- convergence
def _convergence_section(res: Results) -> list[str]:
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    lines = [
        "## Convergence",
        "",
        f"Slope of each condition's late-window values ({start}–{end}), per 1M learner steps: each learner's "
        "least-squares slope over its late summaries, then the mean and a t 95 % CI over the condition's learners. "
        "A CI that excludes 0 (⚠) means the condition is still changing, and a comparison of its late mean is a "
        "comparison of end points that depend on when training stopped.",
        "",
    ]
    rows = []
    for c in res.conditions:
        cells = [c.label, str(c.learners.size)]
        for metric in ("return", "touches", "response_time"):
            s = res.slope(metric, c)
            ci = f" [{_g(s.low)}, {_g(s.high)}]" if s.valid else ""
            cells.append(f"{_g(s.mean)}{ci}{'' if s.flat else ' ⚠'}")
        rows.append(cells)
    return lines + _table(["condition", "learners", "reward per 1M steps", "touches per 1M steps",
                           "RT (decisions) per 1M steps"], rows)


# ---------------------------------------------------------------------------------------------- late window
def _late_section(res: Results) -> list[str]:
    lines = [
        "## Late-window summary",
        "",
        "Mean ± SD over a condition's learners of each learner's late-window mean (the unit of every verdict); "
        "(k): only k learners have a value (still learners, for one, have no response time). Response time also "
        f"in rendered frames, the paper's unit (1 frame = {paper.FRAME_DECISIONS:.3g} decisions under mlagents-learn).",
        "",
    ]
    still = res.still_mask()
    rows = []
    for c in res.conditions:
        n = c.learners.size
        rt = res.window.learner_means("response_time", c) / paper.FRAME_DECISIONS
        rows.append([c.label, str(n), f"{int(still[c.learners].sum())}"]
                    + [_mean_sd(res.window.learner_means(m, c), n) for m in res.table_metrics] + [_mean_sd(rt, n)])
    header = (["condition", "learners", "still"] + [METRIC_LABELS.get(m, m) for m in res.table_metrics]
              + ["response time (frames)"])
    return lines + _table(header, rows)


def _onset(c: Condition) -> str:
    return f"onset {format_steps(c.onset)}"


def _reward_section(res: Results) -> list[str]:
    lines = [
        "## Cumulative reward: learner-level differences",
        "",
        "Every pair of conditions with one β: a − b of learners' late means, Welch's 95 % CI, a percentile "
        "bootstrap CI, the difference detectable at 80 % power, and Welch's p.",
        "",
    ]
    rows = []
    for beta in res.entropies():
        for a, b in res.pairs(beta):
            d = res.difference("return", a, b)
            rows.append([format_beta(beta), _onset(a), _onset(b), _g(d.mean_a, 4), _g(d.mean_b, 4), f"{d.n_a}, {d.n_b}",
                         *_diff_cells(d, res.same_program(a, b))])
    header = ["β", "a", "b", "mean a", "mean b", "learners", "a − b", "95 % CI", "bootstrap CI", "detectable", "p"]
    return lines + _table(header, rows)


def _other_section(res: Results) -> list[str]:
    lines = ["## Other metrics: learner-level differences", "", "As above, for the other metrics.", ""]
    rows = []
    for metric in COMPARED_METRICS[1:]:
        for beta in res.entropies():
            for a, b in res.pairs(beta):
                d = res.difference(metric, a, b)
                rows.append([SHORT[metric], format_beta(beta), _onset(a), _onset(b), _g(d.mean_a, 4), _g(d.mean_b, 4),
                             f"{d.n_a}, {d.n_b}", *_diff_cells(d, res.same_program(a, b))])
    header = ["metric", "β", "a", "b", "mean a", "mean b", "learners", "a − b", "95 % CI", "bootstrap CI",
              "detectable", "p"]
    return lines + _table(header, rows)


# ------------------------------------------------------------------------------------------ paper's method
def _sd(res: Results, metric: str, c: Condition, scale: float = 1.0) -> str:
    sds = res.split_half[metric][c.index] / scale
    return "–" if not np.isfinite(sds).any() else f"{_g(np.nanmean(sds))} ± {_g(sample_sd(sds), 2)}"


def _pooled_section(res: Results) -> list[str]:
    lines = [
        "## The paper's method (pseudo-replicated)",
        "",
        f"The paper's unit is the pooled late summary (its 5 runs × 20): {PSEUDO}. Kept to compare with the "
        f"paper's own statistics. Paper: {paper.REWARD_TEST}.",
        "",
        "Welch's t on pooled late-window summaries (t > 0: a higher than b):",
        "",
    ]
    rows = []
    for metric in COMPARED_METRICS:
        for beta in res.entropies():
            for a, b in res.pairs(beta):
                s = res.welch(metric, a, b)
                rows.append([SHORT[metric], format_beta(beta), _onset(a), _onset(b), _g(s.mean_a, 4), _g(s.mean_b, 4),
                             str(s.n_a + s.n_b), *_same(_t(s), res.same_program(a, b))])
    lines += _table(["metric", "β", "a", "b", "mean a", "mean b", "summaries", "t (df)", "p"], rows)
    lines += [
        f"Split-half SDs: each condition's late-window summaries (all its learners) split at random into two halves "
        f"{res.n_splits} times; SD (ddof 1) of each half: {2 * res.n_splits} SDs per condition, shown as mean ± SD "
        "of those SDs. Their spread reflects only the resampling, not the learners, so any two conditions differ "
        "'significantly' at enough splits.",
        "",
    ]
    rows = [[c.label] + [_sd(res, m, c) for m in COMPARED_METRICS] for c in res.conditions]
    return lines + _table(["condition"] + [f"SD of {SHORT[m]}" for m in COMPARED_METRICS], rows)


def _paper_section(res: Results) -> list[str]:
    lines = [
        "## Beside the paper",
        "",
        "Conditions matched to the paper's onsets (within 10%). The paper does not say which β its numbers are "
        "for, so every β is listed. The paper's numbers are of pooled late summaries (5 runs × 20); ours here too "
        "(pseudo-replicated, as the paper's). "
        f"Response time in the paper's unit, rendered frames (decisions / {paper.FRAME_DECISIONS:.3g}).",
        "",
    ]
    rows = []
    for metric in ("return", "response_time", "distance_to_optimal", "distance_moved"):
        scale = paper.FRAME_DECISIONS if metric == "response_time" else 1.0
        for beta in res.entropies():
            for onset, c in res.paper_conditions(beta).items():
                mean = res.window.samples(metric, c) / scale
                rows.append([
                    SHORT[metric] + (" (frames)" if scale != 1.0 else ""), c.label, _g(mean.mean(), 4) if mean.size else "–",
                    _g(paper.MEANS.get(metric, {}).get(onset)), _sd(res, metric, c, scale),
                    _g(paper.SPLIT_HALF_SD.get(metric, {}).get(onset)),
                ])  # fmt: skip
    lines += _table(["metric", "condition", "late mean", "paper mean (pooled)", "split-half SD", "paper SD (pooled)"],
                    rows, NO_PAPER_ONSETS)
    lines += ["Split-half SD sets compared with Welch's t as the paper did (t > 0: a more variable than b; "
              "pseudo-replicated):", ""]
    rows = []
    for metric, tests in paper.SPLIT_HALF_TESTS.items():
        for beta in res.entropies():
            conds = res.paper_conditions(beta)
            for (a, b), printed in tests.items():
                if a in conds and b in conds:
                    test = res.sd_test(metric, conds[a], conds[b])
                    rows.append([SHORT[metric], format_beta(beta), f"{format_steps(a)} vs {format_steps(b)}",
                                 *_same(_t(test), res.same_program(conds[a], conds[b])), printed])  # fmt: skip
    lines += _table(["metric", "β", "a vs b", "t (df)", "p", "paper"], rows, NO_PAPER_ONSETS)
    return lines + _groups(res)


def _groups(res: Results) -> list[str]:
    reward = res.learner_late_means("return")
    lines = ["Fig. 4 groups:", ""]
    for beta in res.entropies():
        zero = res.paper_conditions(beta).get(0.0)
        if zero is None:
            continue
        best = zero.learners[np.nanargmax(reward[zero.learners])] if np.isfinite(reward[zero.learners]).any() else None
        if best is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                peak = np.nanmax(res.window.values["return"][best])
            lines.append(
                f"- β={format_beta(beta)}: best onset-0 learner (seed {res.run.seed[best]}): late mean reward "
                f"{_g(reward[best], 4)}, best single summary {_g(peak, 4)} (paper: {paper.BEST_ZERO_ONSET}, its "
                "best onset-0 learner: like with like)."
            )
    still = res.still_learners()
    if still.size:
        by_cond = {}
        for i in still:
            label = next(c.label for c in res.conditions if c.index == res.run.condition[i])
            by_cond[label] = by_cond.get(label, 0) + 1
        where = "; ".join(f"{label}: {n}" for label, n in by_cond.items())
        lines.append(
            f"- Still learners (late touches < {res.still_touches:g} per episode): {still.size} ({where}); "
            f"their mean late reward {_g(np.nanmean(reward[still]), 3)} (paper: {paper.STILL_GROUP_REWARD}, "
            "onset-0 and onset-2M agents)."
        )
    else:
        lines.append(f"- No still learners (late touches < {res.still_touches:g} per episode).")
    return lines + [""]


def _figures_section(figures: dict[str, Path] | None, out_dir: Path, res: Results) -> list[str]:
    env = res.env_title
    captions = {
        "late": "Late window: each learner's late mean (points; hollow: still) beside the condition mean and its "
                "95 % CI",
        "fig3": "Fig. 3: cumulative reward per episode over training, mean and 95 % CI across learners; below, the "
                "late part on its own scale",
        "fig4": "Fig. 4: late reward vs (a) distance to optimal, (b) distance moved (small: summaries; large: "
                "learner means)",
        "fig5": "Fig. 5: response time (log scale), reaching learners only (still learners excluded, counts in the "
                "legend)",
        "fig6": "Fig. 6: (a) distance moved per decision, (b) distance to optimal, mean and 95 % CI across learners",
        "onset_curve": "Late reward, still fraction and learner SD vs curriculum onset, with 95 % CIs",
    }
    if figures is None:  # analyze(figures=False)
        return ["## Figures", "", "Not drawn for this report (`--no-figures`).", ""]
    lines = ["## Figures", "", f"Every figure's env: {env}.", ""]
    for key, path in figures.items():
        rel = Path(os.path.relpath(path, out_dir)).as_posix()
        lines += [f"### {captions[key]}", "", f"![{captions[key]}]({rel})", ""]
    return lines


def _coinciding_note(res: Results) -> list[str]:
    """The groups of conditions that are one program under the run's budget, and why; [] when none."""
    if not res.coinciding:
        return []
    n = sum(len(names) for names, _ in res.coinciding)
    lines = [f"> **Coinciding conditions:** {n} of {len(res.conditions)} conditions are the same program under this "
             "run's budget (only their seeds differ), so every comparison inside a group below reads **not "
             "testable**, never held or not held; comparisons with a condition outside the group are real tests.", ">"]
    lines += [f"> - {', '.join(f'`{name}`' for name in names)}: {why}" for names, why in res.coinciding]
    return lines + [""]


def render_report(res: Results, found: list[Finding], figures: dict[str, Path] | None, out_dir: Path) -> str:
    """The report's Markdown text (`figures`: the drawn figures by key, or None where none were drawn)."""
    lines = [f"# Critical-period analysis: {res.run.path.name}", ""]
    run = res.run
    lines += [f"Env: {res.env_title}.", ""]
    if run.partial:
        lines += [f"> **Partial run:** training stopped at {run.steps_reached:,} of {run.steps_planned:,} planned "
                  "learner steps; the late window is computed on the steps that exist.", ""]  # fmt: skip
    if res.window.scaled:
        lines += [f"> **Late window scaled:** {res.window.note}.", ""]
    lines += _coinciding_note(res)
    lines += _run_section(res)
    lines += _findings_section(found, res)
    for section in (_convergence_section, _late_section, _reward_section, _other_section, _pooled_section,
                    _paper_section):
        lines += section(res)
    lines += _figures_section(figures, out_dir, res)
    return "\n".join(lines)


def analyze(
    run_dir: str | Path,
    out_dir: str | Path | None = None,
    window: tuple[float, float] = PAPER_WINDOW,
    seed: int = 0,
    n_splits: int = N_SPLITS,
    extra_metrics: tuple[str, ...] = (),
    still_touches: float | None = None,
    figures: bool = True,
) -> Path:
    """Load a run, compute everything, write figures and REPORT.md into out_dir (default: the run directory).

    extra_metrics: more metric names of the run (e.g. "policy_entropy") for the late-window table.
    still_touches: the "still" threshold in late touches per episode (default `results.STILL_TOUCHES`).
    figures: False writes REPORT.md alone (the same text, its figure section saying none were drawn): drawing the
    figures is most of an analysis's time.
    """
    from .results import STILL_TOUCHES
    run = load_run(run_dir)
    out_dir = Path(run_dir if out_dir is None else out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res = compute_results(run, window=window, seed=seed, n_splits=n_splits, extra_metrics=tuple(extra_metrics),
                          still_touches=STILL_TOUCHES if still_touches is None else still_touches)
    found = findings(res)
    drawn = make_figures(res, out_dir / FIGURE_DIR) if figures else None
    path = out_dir / REPORT_NAME
    path.write_text(render_report(res, found, drawn, out_dir))
    return path
