"""The paper's figures (3–6), a late-window panel and the onset curve, as PNG files. One panel column per β.

What a reader needs from them: each learner's late mean as a point (a still group at ≈ 0 and reachers at ≈ 0.5
make a mean ± SD band meaningless, and it dips below zero), means with 95 % CIs rather than SD bands, a late
panel on its own scale (post-onset dips set the y-range of a whole-training panel), SD axes from zero, the run's
ISI and hand reading in every title, and still learners' exclusion said (with the count) wherever they are left
out. Colours follow onset (tab10 for up to 10 onsets, viridis beyond, with a colour bar instead of a legend).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ._lazy import LazyModule
from .io import METRIC_LABELS, Condition, format_beta, format_steps  # noqa: E402
from .results import Results  # noqa: E402

# Imported on the first figure (sra/analysis/_lazy.py). No matplotlib.use(...): headless machines get Agg by
# default, and notebooks keep their inline backend.
matplotlib = LazyModule("matplotlib")
plt = LazyModule("matplotlib.pyplot")
stats = LazyModule("scipy.stats")
ticker = LazyModule("matplotlib.ticker")


def _steps_formatter():
    """Axis ticks in learner steps as the reports write them (400K, 2M)."""
    return ticker.FuncFormatter(lambda x, _: format_steps(x))

FIGURES = {
    "late": "late_window.png",
    "fig3": "fig3_reward.png",
    "fig4": "fig4_reward_vs_movement.png",
    "fig5": "fig5_response_time.png",
    "fig6": "fig6_movement.png",
    "onset_curve": "onset_curve.png",
}
MAX_LEGEND_ONSETS = 10
LATE_METRICS = ("return", "touches", "response_time", "distance_moved")


class _Palette:
    """Onset -> colour, shared by every figure of a run."""

    def __init__(self, res: Results):
        self.onsets = sorted({c.onset for c in res.conditions})
        self.discrete = len(self.onsets) <= MAX_LEGEND_ONSETS
        if self.discrete:
            self.cmap = plt.get_cmap("tab10")
            self.norm = None
        else:
            self.cmap = plt.get_cmap("viridis")
            self.norm = matplotlib.colors.Normalize(min(self.onsets), max(self.onsets))

    def __call__(self, onset: float):
        return self.cmap(self.onsets.index(onset)) if self.discrete else self.cmap(self.norm(onset))

    def finish(self, fig, axes) -> None:
        """Legend by onset (few onsets) or a colour bar (many)."""
        if self.discrete:
            handles, labels = axes.flat[0].get_legend_handles_labels()
            if handles:
                fig.legend(handles, labels, loc="outside right upper", fontsize="small")
        else:
            mappable = matplotlib.cm.ScalarMappable(norm=self.norm, cmap=self.cmap)
            bar = fig.colorbar(mappable, ax=list(axes.flat), format=_steps_formatter())
            bar.set_label("curriculum onset (learner steps)")


def _grid(res: Results, rows: int, sharex: bool | str = True, height: float = 3.2):
    betas = res.entropies()
    fig, axes = plt.subplots(
        rows, len(betas), figsize=(4.2 * len(betas) + 1.8, height * rows), squeeze=False, sharex=sharex,
        layout="constrained",
    )
    return fig, axes, betas


def _onset_label(c: Condition) -> str:
    return f"onset {format_steps(c.onset)}"


def mean_ci(x: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and t CI of the mean over axis 0 of x [n, ...] (NaNs dropped): (mean, low, high), each [...].
    One finite value: its value, no CI (NaN); none: NaN."""
    x = np.asarray(x, dtype=np.float64)
    n = np.isfinite(x).sum(axis=0)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=0)
        sem = np.nanstd(x, axis=0, ddof=1) / np.sqrt(n)
        half = stats.t.ppf(0.5 + confidence / 2, np.maximum(n - 1, 1)) * sem
    half = np.where(n > 1, half, np.nan)
    return mean, mean - half, mean + half


def _band(ax, steps, x, colour, label, alpha, floor=None):
    """Mean line and its 95 % CI band across learners; x [n, B]."""
    mean, low, high = mean_ci(x)
    ax.plot(steps, mean, color=colour, lw=1.2, label=label)
    if floor is not None:
        low = np.maximum(low, floor)
    ax.fill_between(steps, low, high, color=colour, alpha=alpha, lw=0)
    return np.concatenate([low[np.isfinite(low)], high[np.isfinite(high)], mean[np.isfinite(mean)]])


def _over_training(res: Results, ax, metric: str, beta: float, palette: _Palette, log: bool = False,
                   title: bool = True, since: float | None = None, exclude_still: bool = False) -> None:
    """One line per condition: the mean across its learners and a 95 % CI band (not an SD band: over a still
    group and reachers an SD band describes no learner). since: plot only bins after this step (a late panel
    scaled to the late values). exclude_still: leave still learners out, counting them in the legend."""
    steps = res.summary.bin_end
    keep = np.ones(steps.size, bool) if since is None else steps > since
    still = res.still_mask()
    data = []
    for c in res.group(beta):
        learners = c.learners[~still[c.learners]] if exclude_still else c.learners
        label = _onset_label(c)
        if exclude_still:
            label += f" ({c.learners.size - learners.size} of {c.learners.size} still, excluded)"
        data.append((c, learners, label))
    floor = None
    if log:  # where the CI's low end ≤ 0 the band runs to the bottom of the axis instead of vanishing
        values = np.concatenate([np.empty(0)] + [res.summary[metric][ls][:, keep].ravel() for _, ls, _ in data])
        positive = values[np.isfinite(values) & (values > 0)]
        floor = float(np.min(positive)) / 2 if positive.size else 1.0
    for c, learners, label in data:
        _band(ax, steps[keep], res.summary[metric][learners][:, keep], palette(c.onset), label,
              0.25 if palette.discrete else 0.06, floor)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=floor)
    _mark_window(res, ax)
    ax.xaxis.set_major_formatter(_steps_formatter())
    if title:
        ax.set_title(f"β={format_beta(beta)}", fontsize="medium")


def _mark_window(res: Results, ax) -> None:
    ax.axvspan(res.window.start, res.window.end, color="0.85", alpha=0.5, lw=0, zorder=0)


def _save(fig, path: Path, title: str, res: Results) -> Path:
    fig.suptitle(f"{title}\nenv: {res.env_title}", fontsize="medium")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _late_start(res: Results) -> float:
    """Where the zoomed late panels begin: one window width before the late window."""
    return max(0.0, res.window.start - (res.window.end - res.window.start))


def fig3_reward(res: Results, path: Path) -> Path:
    """Cumulative reward over training: the whole run (top), and the late part on its own y-scale (bottom), mean
    and 95 % CI across learners."""
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 2, sharex=False)
    for col, beta in enumerate(betas):
        _over_training(res, axes[0, col], "return", beta, palette)
        _over_training(res, axes[1, col], "return", beta, palette, title=False, since=_late_start(res))
        axes[1, col].set_xlabel("learner steps")
    axes[0, 0].set_ylabel(METRIC_LABELS["return"])
    axes[1, 0].set_ylabel("late part, own scale")
    palette.finish(fig, axes)
    return _save(fig, path, "Fig. 3: cumulative reward (mean and 95 % CI across learners; grey: late window)", res)


def fig4_reward_vs_movement(res: Results, path: Path) -> Path:
    """Late-window reward against (a) distance to optimal and (b) distance moved: one small point per summary,
    one large point per learner (its late means)."""
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 2, sharex="row")
    for col, beta in enumerate(betas):
        for c in res.group(beta):
            reward = res.window.values["return"][c.learners].ravel()
            learner_reward = res.window.learner_means("return", c)
            for row, metric in enumerate(("distance_to_optimal", "distance_moved")):
                ax = axes[row, col]
                x = res.window.values[metric][c.learners].ravel()
                ax.scatter(x, reward, s=5, alpha=0.3, color=palette(c.onset), lw=0)
                ax.scatter(res.window.learner_means(metric, c), learner_reward, s=28, alpha=0.9,
                           color=palette(c.onset), edgecolor="k", lw=0.4, label=_onset_label(c))
        axes[0, col].set_title(f"β={format_beta(beta)}", fontsize="medium")
        axes[0, col].set_xlabel(f"(a) {METRIC_LABELS['distance_to_optimal']}")
        axes[1, col].set_xlabel(f"(b) {METRIC_LABELS['distance_moved']}")
    for ax in axes[:, 0]:
        ax.set_ylabel(METRIC_LABELS["return"])
    palette.finish(fig, axes)
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    return _save(fig, path, f"Fig. 4: late window ({start}–{end}); small: summaries, large: learner means", res)


def fig5_response_time(res: Results, path: Path) -> Path:
    """Response time over training (log scale), reaching learners only: a still learner has no response time late
    in training, so it leaves the mean; here it is left out throughout, and the legend says how many."""
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 1)
    for ax, beta in zip(axes[0], betas):
        _over_training(res, ax, "response_time", beta, palette, log=True, exclude_still=True)
        ax.set_xlabel("learner steps")
        if palette.discrete:
            ax.legend(fontsize="x-small")
    axes[0, 0].set_ylabel(METRIC_LABELS["response_time"])
    if not palette.discrete:
        palette.finish(fig, axes)
    return _save(fig, path, f"Fig. 5: response time, mean and 95 % CI, log scale; still learners (late touches < "
                            f"{res.still_touches:g}) excluded", res)


def fig6_movement(res: Results, path: Path) -> Path:
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 2)
    for col, beta in enumerate(betas):
        _over_training(res, axes[0, col], "distance_moved", beta, palette)
        _over_training(res, axes[1, col], "distance_to_optimal", beta, palette, title=False)
        axes[1, col].set_xlabel("learner steps")
    axes[0, 0].set_ylabel(f"(a) {METRIC_LABELS['distance_moved']}")
    axes[1, 0].set_ylabel(f"(b) {METRIC_LABELS['distance_to_optimal']}")
    palette.finish(fig, axes)
    return _save(fig, path, "Fig. 6: movement (mean and 95 % CI across learners)", res)


def _strip(ax, x: float, values: np.ndarray, still: np.ndarray, colour, rng, width: float = 0.3) -> None:
    """Learner values as jittered points left of x (hollow: still), their mean and 95 % CI right of x."""
    ok = np.isfinite(values)
    jitter = rng.uniform(-width / 2, width / 2, values.size)
    px = x - 0.18 + jitter
    ax.scatter(px[ok & ~still], values[ok & ~still], s=14, color=colour, alpha=0.75, lw=0)
    ax.scatter(px[ok & still], values[ok & still], s=14, facecolor="none", edgecolor=colour, lw=0.8)
    mean, low, high = (float(v) for v in mean_ci(values[ok])) if ok.any() else (np.nan,) * 3
    if np.isfinite(mean):
        err = None if not np.isfinite(low) else [[mean - low], [high - mean]]
        ax.errorbar([x + 0.22], [mean], yerr=err, fmt="o", color="k", ms=4, capsize=3, lw=1)


def late_window_panel(res: Results, path: Path) -> Path:
    """Per β (columns) and metric (rows): every learner's late mean as a jittered point beside its condition's
    mean and 95 % CI (black), over all its learners. Hollow points: still learners (most have no response time, so
    few appear in that row; the few that touch once in a while have long ones)."""
    fig, axes, betas = _grid(res, len(LATE_METRICS), sharex="col", height=2.4)
    palette = _Palette(res)
    still = res.still_mask()
    rng = np.random.default_rng(0)  # jitter only: fixed so that re-made figures do not change
    for col, beta in enumerate(betas):
        group = res.group(beta)
        for row, metric in enumerate(LATE_METRICS):
            ax = axes[row, col]
            means = res.learner_late_means(metric)
            for k, c in enumerate(group):
                _strip(ax, k, means[c.learners], still[c.learners], palette(c.onset), rng)
            shown = np.concatenate([means[c.learners] for c in group])
            if metric == "response_time" and (np.isfinite(shown) & (shown > 0)).any():
                ax.set_yscale("log")
            if col == 0:
                ax.set_ylabel(METRIC_LABELS[metric], fontsize="small")
        axes[0, col].set_title(f"β={format_beta(beta)}", fontsize="medium")
        ax = axes[-1, col]
        ax.set_xticks(range(len(group)))
        ax.set_xticklabels([format_steps(c.onset) for c in group], rotation=0 if len(group) <= 8 else 90,
                           fontsize="small")
        ax.set_xlabel("curriculum onset")
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    n_still = int(still.sum())
    return _save(fig, path, f"Late window ({start}–{end}): learner means (points; hollow: {n_still} still) and "
                            "condition mean with 95 % CI (black)", res)


def _sd_ci(x: np.ndarray) -> tuple[float, float, float]:
    """(SD, bootstrap 95 % CI) of learner values (NaNs dropped); NaNs below 3 values."""
    x = x[np.isfinite(x)]
    if x.size < 3 or np.ptp(x) == 0:
        return (float(x.std(ddof=1)) if x.size > 1 else np.nan), np.nan, np.nan
    ci = stats.bootstrap((x,), lambda v, axis=-1: np.std(v, axis=axis, ddof=1), n_resamples=2000,
                         method="percentile", vectorized=True, random_state=np.random.default_rng(0)).confidence_interval
    return float(x.std(ddof=1)), float(ci.low), float(ci.high)


def onset_curve(res: Results, path: Path) -> Path:
    """Against onset, per β: (a) late reward, each learner's late mean (jittered points; hollow: still) with the
    condition mean and its 95 % CI; (b) the still fraction with Wilson 95 % CIs; (c) the SD of learners' late
    reward with a bootstrap 95 % CI, from zero. The paper's four onsets are marked."""
    from . import paper

    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True, layout="constrained")
    learner_reward = res.learner_late_means("return")
    still = res.still_mask()
    onsets_all = sorted({c.onset for c in res.conditions})
    spacing = np.min(np.diff(onsets_all)) if len(onsets_all) > 1 else 1e5
    rng = np.random.default_rng(0)
    for k, beta in enumerate(res.entropies()):
        group = res.group(beta)
        onsets = np.array([c.onset for c in group])
        colour = plt.get_cmap("tab10")(k)
        mean, low, high = np.array([[float(v) for v in mean_ci(learner_reward[c.learners])] for c in group]).T
        ax = axes[0]
        ax.plot(onsets, mean, "-o", color=colour, ms=4, label=f"β={format_beta(beta)}: mean, 95 % CI")
        ax.fill_between(onsets, low, high, color=colour, alpha=0.2, lw=0)
        for c in group:
            x = c.onset + rng.uniform(-0.15, 0.15, c.learners.size) * spacing
            y, s = learner_reward[c.learners], still[c.learners]
            ax.scatter(x[~s], y[~s], s=9, color=colour, alpha=0.5, lw=0)
            ax.scatter(x[s], y[s], s=9, facecolor="none", edgecolor=colour, alpha=0.7, lw=0.6)
        counts = [(int(still[c.learners].sum()), c.learners.size) for c in group]
        frac = np.array([k_ / n for k_, n in counts])
        from scipy.stats import binomtest
        ci = np.array([tuple(binomtest(k_, n).proportion_ci(0.95, method="wilson")) for k_, n in counts])
        axes[1].plot(onsets, frac, "-o", color=colour, ms=4)
        axes[1].fill_between(onsets, ci[:, 0], ci[:, 1], color=colour, alpha=0.2, lw=0)
        sd = np.array([_sd_ci(learner_reward[c.learners]) for c in group])
        axes[2].plot(onsets, sd[:, 0], "-o", color=colour, ms=4)
        axes[2].fill_between(onsets, sd[:, 1], sd[:, 2], color=colour, alpha=0.2, lw=0)
    for ax in axes:
        for onset in paper.ONSETS:
            ax.axvline(onset, color="0.6", lw=0.8, ls=":", zorder=0)
    axes[0].set_ylabel(f"late {METRIC_LABELS['return']}")
    axes[0].legend(fontsize="small")
    axes[1].set_ylabel(f"still fraction\n(late touches < {res.still_touches:g})")
    axes[1].set_ylim(-0.03, 1.03)
    axes[2].set_ylabel("SD of learners' late reward")
    axes[2].set_ylim(bottom=0)
    axes[2].xaxis.set_major_formatter(_steps_formatter())
    axes[2].set_xlabel("curriculum onset (learner steps); dotted: the paper's onsets")
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    return _save(fig, path, f"Late window ({start}–{end}) vs onset; points: learners (hollow: still)", res)


def make_figures(res: Results, out_dir: str | Path) -> dict[str, Path]:
    """Write every figure into out_dir; returns key -> path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    makers = {
        "late": late_window_panel,
        "fig3": fig3_reward,
        "fig4": fig4_reward_vs_movement,
        "fig5": fig5_response_time,
        "fig6": fig6_movement,
        "onset_curve": onset_curve,
    }
    return {key: make(res, out_dir / FIGURES[key]) for key, make in makers.items()}
