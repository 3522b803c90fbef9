"""Analysis of critical-period runs (de Kleijn et al. 2022): summaries, statistics, figures, REPORT.md.

    run = load_run("runs/critical_period")
    res = compute_results(run)               # summaries, late window, split-half SDs
    analyze("runs/critical_period")          # everything, written into the run directory
"""

from .figures import make_figures
from .findings import Finding, findings
from .io import AnalysisError, Condition, Run, RunFormatError, UnknownMetricError, load_run
from .report import analyze, render_report
from .results import Results, compute_results
from .stats import TTest, paired, split_half_sds, welch
from .summaries import LateWindow, Summary, bin_updates, late_window, summarize
from .synthetic import make_fake_run

analyse = analyze  # British spelling, as sra.cli calls it

__all__ = [
    "AnalysisError",
    "Condition",
    "Finding",
    "LateWindow",
    "Results",
    "Run",
    "RunFormatError",
    "Summary",
    "TTest",
    "UnknownMetricError",
    "analyse",
    "analyze",
    "bin_updates",
    "compute_results",
    "findings",
    "late_window",
    "load_run",
    "make_fake_run",
    "make_figures",
    "paired",
    "render_report",
    "split_half_sds",
    "summarize",
    "welch",
]
