#!/usr/bin/env python
"""Train the critical-period reacher with PPO: one run, many seeds, or a whole sweep as one program.

    python train.py                                   # the paper's agent, a CPU-sized budget
    python train.py --preset mlagents --steps 6e6 --seeds 5 --onset 4e5
    python train.py --sweep critical_period --seeds 20
    python train.py --sweep fidelity --seeds 20          # FIDELITY.md's hypotheses + the fine onset map (GPU)
    python train.py --env goal_reacher --goals sagg      # goal-conditioned arm, SAGG-RIAC goals
    python train.py --sweep sagg_reacher --seeds 10      # SAGG vs uniform vs fixed targets vs McSAGG
    python train.py --env walker --preset brax           # the quadruped walks on joint targets
    python train.py --sweep sagg_walker                  # the same four conditions with motor primitives (GPU)
    python train.py --resume runs/<dir>

This file is intentionally thin: flags -> Config / Hyper / learner table -> sra.sweep.run.
"""

from __future__ import annotations

import argparse
import sys


def _steps(text: str) -> int:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of steps: {text!r} (e.g. 6e6 or 400000)") from None
    if value < 0 or value != int(value):
        raise argparse.ArgumentTypeError(f"steps must be a non-negative integer, got {text!r}")
    return int(value)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def parser() -> argparse.ArgumentParser:
    from sra.config import PRESETS
    from sra import envs
    from sweeps import SWEEPS

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_argument_group("what to train")
    g.add_argument("--env", default="sequential_reacher", help=f"env name; one of: {', '.join(envs.names())}")
    g.add_argument("--env-preset", default="paper", help="env preset: 'paper' (the paper's text in the "
                   "original's units: ISI 250 frames = 4167 physics steps), 'unity' (the public code: ISI 833, "
                   "constant hand observation) or 'realtime' (ISI 250 physics steps, sra's values before "
                   "2026-12-15)")
    g.add_argument("--env-set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override an env config field, e.g. --env-set isi=42 --env-set sequence=0,1,2,3 "
                        "(repeatable)")
    g.add_argument("--preset", default=None, help=f"learner preset; one of: {', '.join(PRESETS)}. 'cpu' "
                   "(default) is the paper's learner on a budget a 2-core CPU trains in minutes; 'mlagents' "
                   "the paper's full setup (6M steps); a sweep brings its own default")
    g.add_argument("--sweep", default=None, help=f"run a study from sweeps/: {', '.join(SWEEPS)}")
    g.add_argument("--goals", default=None, help="goal sampler for goal-conditioned envs (--env goal_reacher): "
                   "sagg | riac | uniform | fixed (the paper's four targets); 'switch' lets each learner's "
                   "traced Hyper.goal_sampler pick sagg/uniform/fixed (the sagg_reacher sweep uses it)")
    g.add_argument("--maturation", action="store_true", help="McSAGG's maturational clock: joint command "
                   "ranges open with competence progress, shoulder before elbow (needs --goals)")
    g = p.add_argument_group("budget and sizes")
    g.add_argument("--steps", type=_steps, default=None, help="learner steps (decisions summed over a "
                   "learner's envs, as ML-Agents counts them); default: the preset's")
    g.add_argument("--envs-per-learner", type=_positive_int, default=None, help="parallel envs per learner "
                   "(paper: 20)")
    g.add_argument("--rollout-length", type=_positive_int, default=None, help="decisions per env per update")
    g.add_argument("--minibatch-size", type=_positive_int, default=None, help="PPO minibatch size")
    g.add_argument("--updates-per-chunk", type=_positive_int, default=None, help="updates per jitted chunk "
                   "(progress and checkpoints happen between chunks)")
    g = p.add_argument_group("learners (each a traced hyperparameter; several values = one batched program)")
    g.add_argument("--seeds", default=None, help="number of seeds N (seeds 0..N-1) or a comma list, e.g. 3,7 "
                   "(default 1; a sweep's own default for --sweep)")
    g.add_argument("--seed", type=int, default=None, help="train the single seed S (same as --seeds S,); a "
                   "learner's key is PRNGKey(seed) in every condition")
    g.add_argument("--onset", type=_steps, default=400_000, help="learner step at which the movement penalty "
                   "starts (lesson 2); default 400K, the paper's best condition")
    g.add_argument("--onsets", default=None, help="sweeps: onsets as a list '0,4e5,8e5,2e6' or a range "
                   "'START:STOP:STEP' (STOP excluded), e.g. 0:3000000:100000")
    g.add_argument("--entropy", type=float, default=5e-3, help="entropy coefficient beta (paper: 0 or 5e-3)")
    g.add_argument("--entropies", default=None, help="sweeps: comma list of entropy coefficients")
    g.add_argument("--penalty", type=float, default=1e-3, help="movement-penalty coefficient in lesson 2")
    g.add_argument("--onset-gating", action="store_true", help="the onset as ML-Agents 0.17 applied it: the "
                   "lesson changes only after 100 finished episodes, and each env takes the penalty at its next "
                   "episode start")
    g.add_argument("--groups", default=None, help="--sweep fidelity: comma list of its groups (default all)")
    g.add_argument("--lr", type=float, default=None, help="initial learning rate (default 3e-4)")
    g = p.add_argument_group("output")
    g.add_argument("--out", default=None, help="run directory (default runs/<name>-<timestamp>)")
    g.add_argument("--checkpoint-every", type=_steps, default=None, help="learner steps between checkpoints "
                   "(default: about 10 per run); a checkpoint is always written at the end")
    g.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR from its newest "
                   "checkpoint (its config.json wins over other flags)")
    g.add_argument("--log-format", default="csv", choices=("csv", "jsonl", "both"), help="per-update files")
    g.add_argument("--tensorboard", action="store_true", help="also write TensorBoard scalars")
    g.add_argument("--no-progress", action="store_true", help="plain lines instead of a progress bar")
    g.add_argument("--no-analysis", action="store_true", help="skip the REPORT.md/figures after a sweep")
    g.add_argument("--stop-after", type=_positive_int, default=None, help=argparse.SUPPRESS)
    return p


def _parse_value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    if "," in text:
        return tuple(_parse_value(t) for t in text.split(",") if t)
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    return text


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    # Heavy imports after parsing, so --help and flag errors are instant.
    from sra import cli
    try:
        return cli.main(args, _parse_value)
    except (ValueError, cli.UsageError) as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
