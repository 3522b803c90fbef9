"""REPORT.md: the run, late-window tables, Welch tests, split-half SDs beside the paper, findings, figures."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from . import paper
from .figures import make_figures
from .findings import Finding, findings
from .io import METRIC_LABELS, Condition, format_beta, format_steps, load_run
from .results import COMPARED_METRICS, Results, compute_results
from .stats import N_SPLITS, TTest, format_p
from .summaries import PAPER_WINDOW

REPORT_NAME = "REPORT.md"
FIGURE_DIR = "figures"
SECTIONS = (
    "## Run",
    "## Late-window summary",
    "## Cumulative reward: pairwise Welch tests",
    "## Other metrics: pairwise Welch tests",
    "## Variability: split-half SDs",
    "## Beside the paper",
    "## Findings",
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


NO_PAIRS = "_Nothing to compare: needs two conditions with the same β (or the paper's onsets)._"
NO_PAPER_ONSETS = "_No conditions at the paper's onsets (0, 400K, 800K, 2M)._"


def _table(header: list[str], rows: list[list[str]], empty: str = NO_PAIRS) -> list[str]:
    if not rows:
        return [empty, ""]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows] + [""]


def _g(x: float, digits: int = 3) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _mean_sd(x: np.ndarray) -> str:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return "–"
    sd = x.std(ddof=1) if x.size > 1 else 0.0
    return f"{_g(x.mean(), 4)} ± {_g(sd, 2)}"


def _t(test: TTest) -> list[str]:
    """[t (df), p] cells."""
    if not test.valid:
        return ["–", "–"]
    return [f"{test.t:.2f} ({test.df:.1f})", format_p(test.p).removeprefix("p ").removeprefix("= ")]


def _run_section(res: Results) -> list[str]:
    run = res.run
    partial = (
        f"yes: training stopped at {format_steps(run.steps_reached)} of {format_steps(run.steps_planned)} planned steps"
        if run.partial
        else "no"
    )
    lines = ["## Run", ""]
    lines += _table(
        ["", ""],
        [
            ["run directory", f"`{run.path}`"],
            ["steps planned / reached", f"{run.steps_planned:,} / {run.steps_reached:,}"],
            ["PPO updates", f"{run.n_updates}"],
            ["summary frequency", f"{res.summary.freq:,} learner steps"],
            ["learners", f"{run.n_learners} in {len(run.conditions)} conditions"],
            ["partial", partial],
            ["late window", res.window.note],
            ["split-half resampling", f"{res.n_splits} splits per condition, seed {res.seed}"],
            ["still learner", f"late touches < {res.still_touches:g} per episode"],
            ["env", _env_values(run.config)],
        ],
    )
    rows = [
        [c.label, c.name, format_steps(c.onset), format_beta(c.entropy_coef), str(c.learners.size),
         ", ".join(str(s) for s in run.seed[c.learners])]
        for c in run.conditions
    ]  # fmt: skip
    return lines + _table(["condition", "name", "onset", "β", "learners", "seeds"], rows)


def _env_values(config: dict) -> str:
    """What the run's env ran with: config.json's `env_values`, else what its (possibly legacy) preset means."""
    values = config.get("env_values")
    label = ""
    if values is None and isinstance(config.get("config"), dict):
        try:
            from sra.config import Config
            cfg = Config.from_json(config["config"])
            values = cfg.env_values()
            label = f"preset `{cfg.env_preset}`{' + ' + str(dict(cfg.env_overrides)) if cfg.env_overrides else ''} "
            if "presets_version" not in config["config"]:
                label += f"(written as `{config['config'].get('env_preset')}` before the presets were renamed) "
        except Exception as e:  # a synthetic or foreign run: say so instead of failing the report
            return f"unknown ({type(e).__name__})"
    if not values:
        return "not recorded"
    keys = ("isi", "move_penalty_per", "isi_carry_over", "hand_obs", "torque_scale", "max_angular_velocity",
            "episode_length")
    shown = ", ".join(f"{k} {values[k]}" for k in keys if k in values)
    return (label + shown).strip()


def _late_section(res: Results) -> list[str]:
    lines = [
        "## Late-window summary",
        "",
        "Mean ± SD over all late-window summaries of a condition's learners (n: summaries with episodes); "
        f"learner means: mean ± SD over learners of each learner's late mean. Response time also in rendered "
        f"frames, the paper's unit (1 frame = {paper.FRAME_DECISIONS:.3g} decisions under mlagents-learn).",
        "",
    ]
    rows = []
    for c in res.conditions:
        n = res.window.samples("return", c).size
        rt = res.window.samples("response_time", c) / paper.FRAME_DECISIONS
        rows.append([c.label, str(n)] + [_mean_sd(res.window.samples(m, c)) for m in res.table_metrics]
                    + [_mean_sd(rt), _mean_sd(res.window.learner_means("return", c))])
    header = (["condition", "n"] + [METRIC_LABELS.get(m, m) for m in res.table_metrics]
              + ["response time (frames)", "reward, learner means"])
    return lines + _table(header, rows)


def _reward_section(res: Results) -> list[str]:
    lines = [
        "## Cumulative reward: pairwise Welch tests",
        "",
        f"Paper: {paper.REWARD_TEST}. Welch's t on the pooled late-window summaries (as the paper's Fig. 4 "
        "points), and on learner means (one value per learner). t > 0: a higher than b.",
        "",
    ]
    rows = []
    for beta in res.entropies():
        for a, b in res.pairs(beta):
            s, m = res.welch("return", a, b), res.welch_learners("return", a, b)
            rows.append([format_beta(beta), _onset(a), _onset(b), _g(s.mean_a, 4), _g(s.mean_b, 4), *_t(s), *_t(m)])
    header = ["β", "a", "b", "mean a", "mean b", "t (df)", "p", "t (df), learner means", "p, learner means"]
    return lines + _table(header, rows)


def _onset(c: Condition) -> str:
    return f"onset {format_steps(c.onset)}"


def _other_section(res: Results) -> list[str]:
    lines = ["## Other metrics: pairwise Welch tests", "", "Pooled late-window summaries; t > 0: a higher than b.", ""]
    rows = []
    for metric in COMPARED_METRICS[1:]:
        for beta in res.entropies():
            for a, b in res.pairs(beta):
                s = res.welch(metric, a, b)
                rows.append([SHORT[metric], format_beta(beta), _onset(a), _onset(b), _g(s.mean_a, 4), _g(s.mean_b, 4), *_t(s)])
    return lines + _table(["metric", "β", "a", "b", "mean a", "mean b", "t (df)", "p"], rows)


def _sd(res: Results, metric: str, c: Condition, scale: float = 1.0) -> str:
    sds = res.split_half[metric][c.index] / scale
    return "–" if not np.isfinite(sds).any() else f"{_g(np.nanmean(sds))} ± {_g(np.nanstd(sds, ddof=1), 2)}"


def _variability_section(res: Results) -> list[str]:
    lines = [
        "## Variability: split-half SDs",
        "",
        f"Each condition's late-window summaries (all its learners) split at random into two halves "
        f"{res.n_splits} times; SD (ddof 1) of each half: {2 * res.n_splits} SDs per condition, shown as "
        "mean ± SD of those SDs.",
        "",
    ]
    rows = [[c.label] + [_sd(res, m, c) for m in COMPARED_METRICS] for c in res.conditions]
    return lines + _table(["condition"] + [f"SD of {SHORT[m]}" for m in COMPARED_METRICS], rows)


def _paper_section(res: Results) -> list[str]:
    lines = [
        "## Beside the paper",
        "",
        "Conditions matched to the paper's onsets (within 10%). The paper does not say which β its numbers are "
        "for, so every β is listed. The paper's numbers are of pooled late summaries (5 runs × 20); ours here too. "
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
    lines += ["Split-half SD sets compared with Welch's t (t > 0: a more variable than b):", ""]
    rows = []
    for metric, tests in paper.SPLIT_HALF_TESTS.items():
        for beta in res.entropies():
            conds = res.paper_conditions(beta)
            for (a, b), printed in tests.items():
                if a in conds and b in conds:
                    test = res.sd_test(metric, conds[a], conds[b])
                    rows.append([SHORT[metric], format_beta(beta), f"{format_steps(a)} vs {format_steps(b)}",
                                 *_t(test), printed])  # fmt: skip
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
                f"{_g(reward[best], 4)}, best single summary {_g(peak, 4)} (paper: {paper.BEST_ZERO_ONSET})."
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


def _findings_section(found: list[Finding], alpha: float) -> list[str]:
    lines = [
        "## Findings",
        "",
        f"A check passes when the difference goes the paper's way with p < {alpha:g} "
        "(✓ passes, ✗ fails, – not testable).",
        "",
    ]
    lines[2] = (f"A check passes when the difference goes the paper's way with p < {alpha:g}, tested twice: on "
                "pooled late summaries (the paper's unit; summaries of one learner are not independent) and on "
                "learner means (one value per learner: the test a claim about conditions needs). Marks: pooled / "
                "learners (✓ passes, ✗ fails, – not testable).")
    mark = {True: "✓", False: "✗", None: "–"}
    lines += ["| finding | pooled summaries | learner means |", "|---|---|---|"]
    lines += [f"| {i}. {f.claim} | **{f.verdict}** | **{f.verdict_learners}** |" for i, f in enumerate(found, 1)]
    lines += ["", "Checks:", ""]
    for f in found:
        lines.append(f"- {f.claim} (pooled: {f.verdict}; learners: {f.verdict_learners})")
        lines += [f"    - {mark[c.passed]}/{mark[c.passed_learners]} {c.text}" for c in f.checks]
    return lines + [""]


def _figures_section(figures: dict[str, Path], out_dir: Path) -> list[str]:
    captions = {
        "fig3": "Fig. 3: mean cumulative reward per episode ± SD across learners",
        "fig4": "Fig. 4: late reward vs (a) distance to optimal, (b) distance moved",
        "fig5": "Fig. 5: response time (log scale)",
        "fig6": "Fig. 6: (a) distance moved per decision, (b) distance to optimal",
        "onset_curve": "Late reward vs curriculum onset",
    }
    lines = ["## Figures", ""]
    for key, path in figures.items():
        rel = Path(os.path.relpath(path, out_dir)).as_posix()
        lines += [f"### {captions[key]}", "", f"![{captions[key]}]({rel})", ""]
    return lines


def render_report(res: Results, found: list[Finding], figures: dict[str, Path], out_dir: Path) -> str:
    """The report's Markdown text."""
    lines = [f"# Critical-period analysis: {res.run.path.name}", ""]
    run = res.run
    if run.partial:
        lines += [f"> **Partial run:** training stopped at {run.steps_reached:,} of {run.steps_planned:,} planned "
                  "learner steps; the late window is computed on the steps that exist.", ""]  # fmt: skip
    if res.window.scaled:
        lines += [f"> **Late window scaled:** {res.window.note}.", ""]
    for section in (_run_section, _late_section, _reward_section, _other_section, _variability_section, _paper_section):
        lines += section(res)
    lines += _findings_section(found, res.alpha)
    lines += _figures_section(figures, out_dir)
    return "\n".join(lines)


def analyze(
    run_dir: str | Path,
    out_dir: str | Path | None = None,
    window: tuple[float, float] = PAPER_WINDOW,
    seed: int = 0,
    n_splits: int = N_SPLITS,
    extra_metrics: tuple[str, ...] = (),
    still_touches: float | None = None,
) -> Path:
    """Load a run, compute everything, write figures and REPORT.md into out_dir (default: the run directory).

    extra_metrics: more metric names of the run (e.g. "policy_entropy") for the late-window table.
    still_touches: the "still" threshold in late touches per episode (default `results.STILL_TOUCHES`).
    """
    from .results import STILL_TOUCHES
    run = load_run(run_dir)
    out_dir = Path(run_dir if out_dir is None else out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res = compute_results(run, window=window, seed=seed, n_splits=n_splits, extra_metrics=tuple(extra_metrics),
                          still_touches=STILL_TOUCHES if still_touches is None else still_touches)
    found = findings(res)
    figures = make_figures(res, out_dir / FIGURE_DIR)
    path = out_dir / REPORT_NAME
    path.write_text(render_report(res, found, figures, out_dir))
    return path
