"""ML-Agents-style summaries and the late-training window.

ML-Agents logged, every `summary_freq` learner steps, the mean over the episodes that finished in that
interval. Here an update belongs to summary bin k when the learner step at its end lies in
(k·freq, (k+1)·freq]; a bin's value is the episode-weighted mean of its updates' values (each update's value
is already a mean over its finished episodes, so weighting by `episodes` recovers the mean over episodes).
Bins are labelled by their end step. With freq = 50K the paper's window 5M–6M holds 20 summaries per learner
("20 episodes per run").
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from .io import EPISODE_METRICS, AnalysisError, Condition, Run, format_steps

PAPER_WINDOW = (5_000_000.0, 6_000_000.0)


@dataclass(frozen=True)
class Summary:
    """Binned metrics. `values[name]` is [L, B]; `bin_end` [B] is each bin's last learner step."""

    freq: int
    bin_end: np.ndarray  # [B]
    episodes: np.ndarray  # [L, B] episodes finished in each bin
    values: Mapping[str, np.ndarray] = field(repr=False)

    def __getitem__(self, metric: str) -> np.ndarray:
        return self.values[metric]


def bin_index(learner_steps: np.ndarray, freq: float) -> tuple[np.ndarray, np.ndarray]:
    """(bin_end [B], index [U]): update u ends in bin index[u] = (k·freq, (k+1)·freq]."""
    n_bins = int(np.ceil(learner_steps[-1] / freq))
    index = np.clip(np.ceil(learner_steps / freq).astype(int) - 1, 0, n_bins - 1)
    return np.arange(1, n_bins + 1) * float(freq), index


def _bin_sum(x: np.ndarray, index: np.ndarray, n_bins: int) -> np.ndarray:
    out = np.zeros((x.shape[0], n_bins))
    np.add.at(out.T, index, x.T)
    return out


def bin_updates(values, learner_steps, freq, weights=None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean of per-update values within each summary bin.

    Args:
      values: [L, U] per-update values (NaN = no value in that update).
      learner_steps: [U] learner step at the end of each update.
      freq: bin width in learner steps.
      weights: [L, U] non-negative weights (episodes); None weighs every finite value equally.
    Returns:
      (bin_end [B], binned [L, B]); a bin with no weight is NaN.
    """
    values = np.asarray(values, dtype=np.float64)
    bin_end, index = bin_index(np.asarray(learner_steps), freq)
    w = np.ones_like(values) if weights is None else np.asarray(weights, dtype=np.float64)
    w = np.where(np.isfinite(values) & np.isfinite(w) & (w > 0), w, 0.0)
    sum_w = _bin_sum(w, index, bin_end.size)
    sum_wx = _bin_sum(np.where(w > 0, values * w, 0.0), index, bin_end.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        return bin_end, np.where(sum_w > 0, sum_wx / sum_w, np.nan)


def summarize(run: Run, freq: float | None = None, metrics: Iterable[str] | None = None) -> Summary:
    """Per-learner summaries [L, B] of each metric, like ML-Agents' every-`freq`-steps log.

    Episode metrics are weighted by `episodes`; other metrics (losses) weigh each update equally.
    """
    freq = run.summary_freq if freq is None else freq
    if not freq > 0:
        raise AnalysisError(f"summary frequency must be a positive number of steps, got {freq!r}")
    names = [m for m in run.metrics if m != "episodes"] if metrics is None else list(metrics)
    episodes = run.metric("episodes")
    values = {}
    for name in names:
        weights = episodes if name in EPISODE_METRICS else None
        bin_end, values[name] = bin_updates(run.metric(name), run.learner_steps, freq, weights)
    bin_end, index = bin_index(run.learner_steps, freq)
    n_episodes = _bin_sum(np.nan_to_num(episodes), index, bin_end.size)
    return Summary(int(freq), bin_end, n_episodes, values)


@dataclass(frozen=True)
class LateWindow:
    """The summaries whose bin ends fall in (start, end]: `values[name]` is [L, W]."""

    start: float
    end: float
    requested: tuple[float, float]
    scaled: bool
    bin_end: np.ndarray  # [W]
    values: Mapping[str, np.ndarray] = field(repr=False)
    conditions: tuple[Condition, ...] = ()
    note: str = ""

    def by_condition(self, metric: str) -> dict[int, np.ndarray]:
        """condition index -> [learners in it, W] window summaries."""
        return {c.index: self.values[metric][c.learners] for c in self.conditions}

    def samples(self, metric: str, condition: Condition) -> np.ndarray:
        """All finite window summaries of the condition's learners, pooled: [n ≤ learners·W]."""
        x = self.values[metric][condition.learners].ravel()
        return x[np.isfinite(x)]

    def learner_means(self, metric: str, condition: Condition) -> np.ndarray:
        """Each learner's mean over its window summaries: [learners in the condition]."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmean(self.values[metric][condition.learners], axis=1)

    def paired(self, metric_a: str, metric_b: str, condition: Condition) -> tuple[np.ndarray, np.ndarray]:
        """Window summaries of two metrics where both are finite, aligned: ([n], [n])."""
        a = self.values[metric_a][condition.learners].ravel()
        b = self.values[metric_b][condition.learners].ravel()
        ok = np.isfinite(a) & np.isfinite(b)
        return a[ok], b[ok]


def late_window(
    run: Run, start: float = PAPER_WINDOW[0], end: float = PAPER_WINDOW[1], summary: Summary | None = None
) -> LateWindow:
    """Late-training window samples: every learner's summaries with bin end in (start, end].

    When the data stop before the window's last bin (a shorter budget, or a partial run), the window is
    scaled to the same fraction of the steps that exist: (reached·start/end, reached]. With the paper's
    5M–6M this is the last 1/6 of training. `note` says which happened.
    """
    if not (0 <= start < end):
        raise AnalysisError(f"late window must satisfy 0 <= start < end, got {start:g}:{end:g}")
    summary = summarize(run) if summary is None else summary
    reached = float(run.steps_reached)
    lo, hi, scaled = float(start), float(end), False
    note = f"{format_steps(lo)}–{format_steps(hi)} learner steps"
    if reached <= end - summary.freq:
        lo, hi, scaled = reached * start / end, reached, True
        why = "partial run" if run.partial else f"training budget {format_steps(run.steps_planned)}"
        note = (
            f"data end at {format_steps(reached)} steps ({why}), before the requested window "
            f"{format_steps(start)}–{format_steps(end)}: scaled to the same fraction of training, "
            f"{format_steps(lo)}–{format_steps(hi)} (the last {1 - start / end:.3g} of the steps that exist)"
        )
    select = (summary.bin_end > lo) & (summary.bin_end <= hi)
    if not select.any():
        raise AnalysisError(
            f"late window {format_steps(lo)}–{format_steps(hi)} contains no summary bin of width "
            f"{format_steps(summary.freq)}: use a wider window or a smaller summary frequency"
        )
    values = {name: v[:, select] for name, v in summary.values.items()}
    note += f"; {int(select.sum())} summaries of {format_steps(summary.freq)} steps per learner"
    return LateWindow(lo, hi, (float(start), float(end)), scaled, summary.bin_end[select], values, run.conditions, note)
