"""The paper's figures (3–6) and the onset curve, as PNG files. One panel column per entropy value β.

Colours follow onset (tab10 for up to 10 onsets, viridis beyond, with a colour bar instead of a legend).
"""

from __future__ import annotations

from pathlib import Path

# No matplotlib.use(...): headless machines get Agg by default, and notebooks keep their inline backend.
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter

from .io import METRIC_LABELS, Condition, format_beta, format_steps  # noqa: E402
from .results import Results  # noqa: E402

FIGURES = {
    "fig3": "fig3_reward.png",
    "fig4": "fig4_reward_vs_movement.png",
    "fig5": "fig5_response_time.png",
    "fig6": "fig6_movement.png",
    "onset_curve": "onset_curve.png",
}
MAX_LEGEND_ONSETS = 10
STEPS_FORMATTER = FuncFormatter(lambda x, _: format_steps(x))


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
            bar = fig.colorbar(mappable, ax=list(axes.flat), format=STEPS_FORMATTER)
            bar.set_label("curriculum onset (learner steps)")


def _grid(res: Results, rows: int, sharex: bool | str = True):
    betas = res.entropies()
    fig, axes = plt.subplots(
        rows, len(betas), figsize=(4.2 * len(betas) + 1.8, 3.2 * rows), squeeze=False, sharex=sharex, layout="constrained"
    )
    return fig, axes, betas


def _onset_label(c: Condition) -> str:
    return f"onset {format_steps(c.onset)}"


def _over_training(res: Results, ax, metric: str, beta: float, palette: _Palette, log: bool = False, title: bool = True):
    curves = [(c, *res.over_training(metric, c)) for c in res.group(beta)]
    floor = None
    if log:  # where mean − SD ≤ 0 the band runs to the bottom of the axis instead of vanishing
        positive = np.concatenate([np.empty(0)] + [m[np.isfinite(m) & (m > 0)] for _, _, m, _ in curves])
        floor = positive.min() / 2 if positive.size else 1.0
    for c, steps, mean, sd in curves:
        colour = palette(c.onset)
        ax.plot(steps, mean, color=colour, lw=1.2, label=_onset_label(c))
        low = np.maximum(mean - sd, floor) if log else mean - sd
        ax.fill_between(steps, low, mean + sd, color=colour, alpha=0.18 if palette.discrete else 0.04, lw=0)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=floor)
    _mark_window(res, ax)
    ax.xaxis.set_major_formatter(STEPS_FORMATTER)
    if title:
        ax.set_title(f"β={format_beta(beta)}", fontsize="medium")


def _mark_window(res: Results, ax) -> None:
    ax.axvspan(res.window.start, res.window.end, color="0.85", alpha=0.5, lw=0, zorder=0)


def _save(fig, path: Path, title: str) -> Path:
    fig.suptitle(title, fontsize="medium")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _one_metric_over_training(res: Results, path: Path, metric: str, title: str, log: bool = False) -> Path:
    """One panel per β: `metric`'s mean ± SD across learners over training, one line per condition."""
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 1)
    for ax, beta in zip(axes[0], betas):
        _over_training(res, ax, metric, beta, palette, log=log)
        ax.set_xlabel("learner steps")
    axes[0, 0].set_ylabel(METRIC_LABELS[metric])
    palette.finish(fig, axes)
    return _save(fig, path, title)


def fig3_reward(res: Results, path: Path) -> Path:
    """Mean cumulative reward per episode ± SD across learners, over training."""
    return _one_metric_over_training(
        res, path, "return", "Fig. 3: cumulative reward (mean ± SD across learners; grey: late window)")


def fig4_reward_vs_movement(res: Results, path: Path) -> Path:
    """Late-window reward against (a) distance to optimal and (b) distance moved, one point per summary."""
    palette = _Palette(res)
    fig, axes, betas = _grid(res, 2, sharex="row")
    for col, beta in enumerate(betas):
        for c in res.group(beta):
            reward = res.window.values["return"][c.learners].ravel()
            for row, metric in enumerate(("distance_to_optimal", "distance_moved")):
                x = res.window.values[metric][c.learners].ravel()
                axes[row, col].scatter(x, reward, s=9, alpha=0.6, color=palette(c.onset), label=_onset_label(c), lw=0)
        axes[0, col].set_title(f"β={format_beta(beta)}", fontsize="medium")
        axes[0, col].set_xlabel(f"(a) {METRIC_LABELS['distance_to_optimal']}")
        axes[1, col].set_xlabel(f"(b) {METRIC_LABELS['distance_moved']}")
    for ax in axes[:, 0]:
        ax.set_ylabel(METRIC_LABELS["return"])
    palette.finish(fig, axes)
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    return _save(fig, path, f"Fig. 4: late-window summaries ({start}–{end}), one point per learner-summary")


def fig5_response_time(res: Results, path: Path) -> Path:
    return _one_metric_over_training(
        res, path, "response_time", "Fig. 5: response time (mean ± SD across learners, log scale)", log=True)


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
    return _save(fig, path, "Fig. 6: movement (mean ± SD across learners)")


def _mean_and_sd(x: np.ndarray) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    return (x.mean() if x.size else np.nan), (x.std(ddof=1) if x.size > 1 else 0.0)


def onset_curve(res: Results, path: Path) -> Path:
    """Against onset, per β: (a) late reward, mean ± SD across learners and each learner's late mean (dots); (b) the
    fraction of still learners; (c) the split-half SD of late reward (mean of the 200 SDs). The paper's four onsets
    are marked."""
    from . import paper

    fig, axes = plt.subplots(3, 1, figsize=(7, 8.5), sharex=True, layout="constrained")
    learner_reward = res.learner_late_means("return")
    still = np.zeros(res.run.n_learners, bool)
    still[res.still_learners()] = True
    for k, beta in enumerate(res.entropies()):
        group = res.group(beta)
        onsets = np.array([c.onset for c in group])
        means, sds = np.array([_mean_and_sd(learner_reward[c.learners]) for c in group]).T
        colour = plt.get_cmap("tab10")(k)
        ax = axes[0]
        ax.plot(onsets, means, "-o", color=colour, ms=4, label=f"β={format_beta(beta)} (mean ± SD)")
        ax.fill_between(onsets, means - sds, means + sds, color=colour, alpha=0.15, lw=0)
        for c in group:
            ax.scatter(np.full(c.learners.size, c.onset), learner_reward[c.learners], s=10, color=colour, alpha=0.5, lw=0)
        axes[1].plot(onsets, [still[c.learners].mean() for c in group], "-o", color=colour, ms=4)
        sd = [np.nanmean(res.split_half["return"][c.index]) if np.isfinite(res.split_half["return"][c.index]).any()
              else np.nan for c in group]
        axes[2].plot(onsets, sd, "-o", color=colour, ms=4)
    for ax in axes:
        for onset in paper.ONSETS:
            ax.axvline(onset, color="0.6", lw=0.8, ls=":", zorder=0)
    axes[0].set_ylabel(f"late {METRIC_LABELS['return']}")
    axes[0].legend(fontsize="small")
    axes[1].set_ylabel(f"still fraction\n(late touches < {res.still_touches:g})")
    axes[1].set_ylim(-0.03, 1.03)
    axes[2].set_ylabel("split-half SD of late reward")
    axes[2].xaxis.set_major_formatter(STEPS_FORMATTER)
    axes[2].set_xlabel("curriculum onset (learner steps); dotted: the paper's onsets")
    start, end = format_steps(res.window.start), format_steps(res.window.end)
    return _save(fig, path, f"Late window ({start}–{end}) vs onset; dots: individual learners")


def make_figures(res: Results, out_dir: str | Path) -> dict[str, Path]:
    """Write every figure into out_dir; returns key -> path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    makers = {
        "fig3": fig3_reward,
        "fig4": fig4_reward_vs_movement,
        "fig5": fig5_response_time,
        "fig6": fig6_movement,
        "onset_curve": onset_curve,
    }
    return {key: make(res, out_dir / FIGURES[key]) for key, make in makers.items()}
