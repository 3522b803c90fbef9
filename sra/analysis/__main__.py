"""sra-analyse (python -m sra.analysis) RUN_DIR [--out DIR] [--window 5e6:6e6] [--seed 0] [--splits 100] [--metrics a,b]
[--still-touches 0.1]

Every expected error (a bad flag or value, a run directory that breaks the contract) is one line, exit status 2."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import OneLineParser
from .io import AnalysisError
from .report import analyze
from .stats import N_SPLITS


def _window(text: str) -> tuple[float, float]:
    try:
        start, end = (float(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END in learner steps (e.g. 5e6:6e6), got {text!r}") from None
    if not 0 <= start < end:
        raise argparse.ArgumentTypeError(f"expected 0 <= START < END, got {text!r}")
    return start, end


def main(argv: list[str] | None = None) -> int:
    prog = "sra-analyse" if os.path.basename(sys.argv[0]) == "sra-analyse" else "python -m sra.analysis"
    parser = OneLineParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="directory with config.json and metrics.npz")
    parser.add_argument("--out", default=None, help="where REPORT.md and figures/ go (default: RUN_DIR)")
    parser.add_argument("--window", type=_window, default=(5e6, 6e6), help="late window START:END (default 5e6:6e6)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the split-half resampling")
    parser.add_argument("--splits", type=int, default=N_SPLITS, help="split-half resamples per condition")
    parser.add_argument(
        "--metrics", default="", help="comma-separated extra metrics for the late-window table (e.g. policy_entropy,approx_kl)"
    )
    parser.add_argument("--still-touches", type=float, default=None, help="a learner with fewer late touches per "
                        "episode than this is 'still' (default 0.1)")
    parser.add_argument("--no-figures", action="store_true", help="write REPORT.md only (drawing the figures is most "
                        "of the time an analysis takes)")
    args = parser.parse_args(argv)
    if args.splits < 1:
        parser.error(f"--splits must be at least 1, got {args.splits}")
    try:
        extra = tuple(name for name in args.metrics.split(",") if name)
        path = analyze(args.run_dir, args.out, args.window, args.seed, args.splits, extra,
                       still_touches=args.still_touches, figures=not args.no_figures)
    except AnalysisError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"report written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
