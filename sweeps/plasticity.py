"""Is the late-onset cost lost plasticity? Issue 23 item 5: the `unity` preset's onset grid (where a 2M onset is
behind at 6M) with plasticity-preserving learners, so that if the window closes, that is the mechanism.

Two studies, because LayerNorm changes the networks (a static `Config.layer_norm`) and cannot share a program with
the paper's MLPs; shrink-and-perturb is traced (`Hyper.shrink`, `Hyper.perturb` under `Config.shrink_perturb`), so
each study holds both of its arms in one program:

  study            networks                  groups (arms)                  conditions per arm
  plasticity_sp    the paper's MLPs          plain (S&P off), sp (S&P on)   onset {0, 400K, 800K, 2M} x β 5e-3
  plasticity_ln    LayerNorm in both MLPs    ln (S&P off), ln_sp (S&P on)   onset {0, 400K, 800K, 2M} x β 5e-3

Together the four arms are a 2 x 2 (LayerNorm x shrink-and-perturb) at each onset; `plain` is the paper's learner
(with S&P's shrink = perturb = 0 it computes the numbers of the program without the switch, tests/test_plasticity.py).
Shrink-and-perturb runs after every update (sra.ppo.shrink_perturb). Its values per update are guesses, kept as
options: `--option shrink=1e-3 --option perturb=1e-2` (the defaults): a weight's memory of ~1,000 updates
(the run has 300), noise of a hundredth of the layer's init scale per update. Juliani & Ash 2024's own soft values
are per gradient step (this learner takes 120 per update) and were not checked.

    python train.py --sweep plasticity_sp                 # 2 arms x 4 onsets x 20 seeds = 160 learners, 6.14M
    python train.py --sweep plasticity_ln
    python train.py --sweep plasticity_ln --preset tiny --seeds 2 --steps 4096    # smoke
    python -m sweeps.plasticity RUN_DIR                   # split per arm (REPORT.md each) + PLASTICITY.md

The analysis splits a run into one directory per arm beside it (`<run>_<arm>`, each with the critical-period
REPORT.md of `sra.analysis`) and writes RUN_DIR/PLASTICITY.md: per onset, each arm's late-window return, S&P on
minus off with its Welch CI, and the window's cost (onset 0 minus each later onset) per arm with the change S&P
makes to it (a percentile bootstrap over learners of the four cells).
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Dict, List, Mapping, Sequence

import numpy as np

from sweeps.fidelity import PAPER_ONSETS, split

BETA = 5e-3
SHRINK = 1e-3
PERTURB = 1e-2
ARMS = {"plasticity_sp": ("plain", "sp"), "plasticity_ln": ("ln", "ln_sp")}
"""study -> (its S&P-off arm, its S&P-on arm)."""
HYPOTHESES = {
    "plain": "5 (baseline): the paper's learner under `unity`, in the shrink-and-perturb program with S&P off",
    "sp": "5: soft shrink-and-perturb after every update (the paper's MLPs) under `unity`",
    "ln": "5: LayerNorm in both networks under `unity`, S&P off",
    "ln_sp": "5: LayerNorm in both networks and soft shrink-and-perturb after every update under `unity`",
}


def _float_option(options: Mapping[str, str], key: str, default: float) -> float:
    raw = options.get(key)
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"--option {key}={raw!r} is not a number; valid: a float, e.g. {key}={default:g}") from None
    return value


def conditions(arms: Sequence[str], seeds: Sequence[int], shrink: float = SHRINK, perturb: float = PERTURB,
               onsets: Sequence[float] = PAPER_ONSETS) -> List[Dict]:
    """Each arm's onsets at β 5e-3 (the first arm S&P off, the second on), in arm order."""
    from sra.analysis.io import format_steps
    out = []
    for i, arm in enumerate(arms):
        sp = {"shrink": float(shrink), "perturb": float(perturb)} if i else {"shrink": 0.0, "perturb": 0.0}
        for o in onsets:
            out.append({"group": arm, "name": f"{arm}: onset {format_steps(o)}, β=5e-3", "onset": float(o),
                        "entropy_coef": BETA, "seeds": [int(s) for s in seeds], **sp})
    return out


def _learners_for(study: str):
    def learners(base, seeds, config, options=None):
        from sra import sweep
        options = dict(options or {})
        conds = conditions(ARMS[study], seeds, _float_option(options, "shrink", SHRINK),
                           _float_option(options, "perturb", PERTURB))
        return sweep.from_conditions(base, seeds, conds, config=config)
    return learners


# ---------------------------------------------------------------------------------------------- analysis
def analyse(run_dir: str) -> str:
    """Split the run into one directory per arm beside it (each with its REPORT.md), then write
    RUN_DIR/PLASTICITY.md comparing the arms. Returns PLASTICITY.md's path."""
    out = split(run_dir, os.path.dirname(os.path.abspath(run_dir)),
                prefix=os.path.basename(os.path.normpath(run_dir)) + "_", hypotheses=HYPOTHESES)
    path = os.path.join(run_dir, "PLASTICITY.md")
    with open(path, "w") as f:
        f.write(compare(out))
    return path


def _late_by_onset(run_dir: str, metric: str = "return") -> Dict[float, np.ndarray]:
    from sra.analysis import compute_results, load_run
    res = compute_results(load_run(run_dir))
    return {float(c.onset): res.window.learner_means(metric, c) for c in res.conditions}


def _cost_change_ci(a0, a1, b0, b1, n_boot: int = 4000, seed: int = 0):
    """(a0 − a1) − (b0 − b1) with a percentile bootstrap 95 % CI (learners resampled within each of the four
    cells)."""
    cells = [np.asarray(x, np.float64)[np.isfinite(x)] for x in (a0, a1, b0, b1)]
    est = (cells[0].mean() - cells[1].mean()) - (cells[2].mean() - cells[3].mean())
    if min(c.size for c in cells) < 2:
        return float(est), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    boots = [rng.choice(c, (n_boot, c.size)).mean(axis=1) for c in cells]
    dist = (boots[0] - boots[1]) - (boots[2] - boots[3])
    return float(est), float(np.percentile(dist, 2.5)), float(np.percentile(dist, 97.5))


def compare(arm_dirs: Mapping[str, str], metric: str = "return") -> str:
    """PLASTICITY.md: the S&P-off arm (first) against the S&P-on arm (second), per onset, learner level."""
    from sra.analysis import welch_difference
    from sra.analysis.io import format_steps
    arms = list(arm_dirs)
    if len(arms) != 2:
        raise ValueError(f"a plasticity run has two arms (S&P off, on), got {arms}")
    off, on = arms
    late = {a: _late_by_onset(arm_dirs[a], metric) for a in arms}
    onsets = sorted(set(late[off]) & set(late[on]))
    g = lambda x: f"{x:+.3f}" if np.isfinite(x) else "n/a"  # noqa: E731
    spec = json.load(open(os.path.join(arm_dirs[on], "config.json")))
    hyper = (spec.get("learners") or {}).get("hyper") or {}
    values = {k: sorted({float(x) for x in hyper.get(k, [])}) for k in ("shrink", "perturb")}
    learner = (f"LayerNorm {'on' if spec.get('config', {}).get('layer_norm') else 'off'}; `{on}`'s shrink-and-"
               f"perturb per update: shrink {', '.join(f'{x:g}' for x in values['shrink']) or '?'}, perturb "
               f"{', '.join(f'{x:g}' for x in values['perturb']) or '?'}")
    lines = [f"# Plasticity: {off} vs {on}", "", f"Learner: {learner}.", "",
             f"Late-window {metric} per episode, one value per learner (sra.analysis' window). Arms: "
             f"`{off}` ({HYPOTHESES.get(off, off)}); `{on}` ({HYPOTHESES.get(on, on)}). Each arm's REPORT.md is in "
             f"{', '.join(os.path.basename(arm_dirs[a]) for a in arms)}.", "",
             f"| onset | {off}: mean ± SD (n) | {on}: mean ± SD (n) | {on} − {off} [95 % CI] | detectable |",
             "|---|---|---|---|---|"]
    for o in onsets:
        a, b = late[off][o], late[on][o]
        d = welch_difference(b, a)
        cell = lambda x: f"{np.nanmean(x):.3f} ± {np.nanstd(x, ddof=1):.3f} ({np.isfinite(x).sum()})" \
            if np.isfinite(x).sum() > 1 else "n/a"  # noqa: E731
        lines.append(f"| {format_steps(o)} | {cell(a)} | {cell(b)} | {g(d.estimate)} [{g(d.low)}, {g(d.high)}] | "
                     f"{d.detectable:.3f} |")
    if onsets and onsets[0] == 0.0 and len(onsets) > 1:
        lines += ["", f"The window's cost, onset 0 − a later onset (positive: the later onset is behind), and how "
                      f"much S&P changes it ({off}'s cost − {on}'s; positive: S&P closes the window; percentile "
                      "bootstrap 95 % CI):", "",
                  f"| later onset | cost, {off} | cost, {on} | closed by S&P [95 % CI] |", "|---|---|---|---|"]
        for o in onsets[1:]:
            est, lo, hi = _cost_change_ci(late[off][0.0], late[off][o], late[on][0.0], late[on][o])
            cost = lambda arm: float(np.nanmean(late[arm][0.0]) - np.nanmean(late[arm][o]))  # noqa: E731
            lines.append(f"| {format_steps(o)} | {g(cost(off))} | {g(cost(on))} | {g(est)} [{g(lo)}, {g(hi)}] |")
    return "\n".join(lines) + "\n"


from sra.study import Study, register  # noqa: E402  (after the functions the records name)

_OPTIONS = {"shrink": f"fraction of every parameter removed per update in the S&P arm (default {SHRINK:g})",
            "perturb": f"scale of the fresh initialisation added per update in the S&P arm (default {PERTURB:g})"}
STUDIES = {}
for _name, _ln in (("plasticity_sp", False), ("plasticity_ln", True)):
    _off, _on = ARMS[_name]
    STUDIES[_name] = register(Study(
        name=_name,
        description=f"issue 23 item 5: `unity` onsets {{0, 400K, 800K, 2M}} x β 5e-3, "
                    f"{'LayerNorm networks' if _ln else 'the paper MLPs'}, shrink-and-perturb off ({_off}) vs on "
                    f"({_on}), one program",
        preset="mlagents",  # the paper's learner
        steps=6_144_000,    # 300 updates of 20,480 steps: the analysis' 5-6M window
        seeds=20,
        hyper={"penalty": 1e-3},
        config={"env": "sequential_reacher", "env_preset": "unity", "layer_norm": _ln, "shrink_perturb": True},
        conditions=_learners_for(_name),
        options=_OPTIONS,
        analyse=analyse,
        module="sweeps.plasticity",
    ))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sweeps.plasticity", description="Split a plasticity run into its "
                                 "two arms (REPORT.md each) and write RUN_DIR/PLASTICITY.md.")
    ap.add_argument("run_dir")
    args = ap.parse_args(argv)
    if not os.path.exists(os.path.join(args.run_dir, "config.json")):
        raise SystemExit(f"{args.run_dir}: no config.json (not a run directory)")
    print(analyse(args.run_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
