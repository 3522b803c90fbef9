"""A locomotion critical period: the walker under an energy penalty whose onset is the reacher's curriculum.

The proof that curricula and envs are plug-ins (issue 24 item 4): this file and one env field
(`WalkerConfig.energy_penalty`) make the critical-period study of the reacher (sweeps/critical_period.py) a study of
the quadruped, with nothing in the trainer, the host loop or the curriculum changed. With the field on, the walker
declares the loop input `penalty_coef`, so `sra.curricula.curricula_for` gives it `PenaltyOnset` (lesson 1 without,
lesson 2 with the penalty from learner step `onset` on), and every decision's reward loses penalty_coef × energy,
energy = the actuators' mechanical work over the decision (Σ_substeps dt · Σ_joints |τ·q̇|, J; see
`WalkerConfig.energy_penalty`).

    python train.py --sweep walker_critical_period                        # 4 onsets x 2 betas x 20 seeds, 4M steps
    python train.py --sweep walker_critical_period --grid penalty=0.01,0.03   # the penalty as an axis
    python train.py --sweep walker_critical_period --seeds 2 --steps 20480 --preset tiny --env-set episode_length=64
    python -m sweeps.walker_critical_period RUN_DIR                       # rerun the analysis

Learners: the walker's own learner (`sra.envs` registers it with preset `brax` and 256-decision rollouts: 20 envs
x 256 decisions = 5,120 learner steps per update, tanh actions, per-minibatch advantages, summed entropy, constant
schedules), fixed here by the study's config (`rollout_length` 256 is a study value: `--rollout-length` cannot
change it). Grid: onset {0, 400K, 800K, 2M} learner steps (the reacher's) x entropy coefficient {0, 5e-3} x 20
seeds = 160 learners in one program.

PENALTY = 0.03 per J, the lesson-2 coefficient, from measured scales (CPU, jax 0.10.2; energy in J per 0.05-s
decision, reward per decision):
- a uniform random policy (8 envs x 100 decisions from the rest posture): energy 9.25 (median 8.96), reward 0.046
  (it neither walks nor falls; |forward velocity| 0.28 m/s);
- the penalty-free learner (this study's learner and env, penalty 0; 2 seeds x 409,600 steps, `train.py --env walker
  --env-set energy_penalty=true --penalty 0`): energy 10.3 and reward 0.05 over the first 50K steps, then the gait
  forms and its energy grows with it: energy 15.4 / 14.9, forward velocity 1.74 / 1.73 m/s, reward 1.76 / 1.77 at
  312K-410K steps (its returns are results/walker_cpu's to the 3-4 digits both logs print: same seeds, same numbers);
- penalty 0.03 from step 0 (2 seeds x 409,600 steps: `--onsets 0 --grid penalty=0.03 --entropy-coefs 5e-3`): the
  first 100K steps pay 0.30 per decision, six times what the random-like policy earns (return −270 per episode),
  and the learners first cut their energy (10.1 -> 9.3); both then walk, at 1.90 / 1.79 m/s and 11.7 / 12.5 J per
  decision over 312K-410K (a fifth less than the penalty-free gait at a similar speed), paying 0.35 / 0.37 per
  decision out of a gross reward of 1.92 / 1.80: 18-21 %.
So at 0.03 the penalty charges a walking gait about a fifth to a quarter of its reward (0.45 of the penalty-free
gait's 1.77 at its 15 J) and changes how it walks, without making standing still (0.05 per decision) the better
policy; early in training it dominates the reward of a policy that moves without walking. Whether it leaves still
learners at some onsets is what the study measures (the 2 onset-0 pilot learners, β 5e-3, both walked); a stronger
penalty is one flag away (`--grid penalty=0.1`: results/walker_penalty_0.1, 20 seeds on a GPU, still learners
none, the onset-0 gait slower and cheaper and its return lower than the 400K / 800K learners').

Budget: 4M learner steps (782 updates). results/walker_cpu (the same learner without the penalty, CPU, 2 seeds)
walks by 256K steps (return 38 -> 1,300 per 1000-decision episode) and reaches 2,250 (≈ 2.2 m/s, no falls) at 1M,
still rising slowly; the calibration above had it at 1.7 m/s by 300K-400K. So onset 400K falls as the gait has
just formed, 800K on a working gait and 2M on a gait that has long settled; the late window (the last 20 % of updates,
3.2M-4M) starts 1.2M steps after the latest onset, so every onset's learners have had ≥ 1.2M steps of the penalty
before they are measured (the reacher's study leaves 2.8M of its 6M). The analysis reports the window's slopes: a
budget too short shows there. Cost: 160 learners x 4M steps x 5 physics steps is GPU work (≈ 60 h at the ~3K
decisions/s this 2-core CPU trains); its GPU time is not measured (no machine came in this session).

`analyse(run_dir)` writes REPORT.md and two figures with the learner as the unit (one late value per learner: its
mean over the last 20 % of updates):
- per condition the late return, forward velocity and energy per decision, and the still learners (late forward
  velocity below STILL_FRACTION of the penalty-free learners' median late forward velocity: the learners of
  conditions without the penalty (penalty 0, or an onset after the run's last decision) if the run has any, else
  the latest onset's learners over the last 20 % of updates before their onset);
- each onset against onset 0 and against the latest onset, per (penalty, β): Welch's difference with its 95 % CI,
  a bootstrap CI and the smallest difference detectable at 80 % power (`sra.analysis.stats.welch_difference`), and
  the still fractions (Fisher's exact test, Newcombe's CI: `fraction_difference`); comparisons of conditions the
  budget makes one program (config.json's `coinciding_conditions`) are marked, not tested;
- the late window's convergence: each condition's mean learner slope per 1M steps with its CI (`learner_slopes`,
  `slope_ci`) and the change it implies over the window relative to the late value;
- fig_learners.png: every learner's late value as a point per condition (bimodal data: means hide a still group),
  with the condition's mean and 95 % CI; fig_curves.png: the conditions' mean curves over training, the onsets and
  the late window marked. Both titled with the learner preset.
"""

from __future__ import annotations

import json
import math
import os
import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np

from sra.analysis import stats as S
from sra.analysis.io import format_beta, format_steps

NAME = "walker_critical_period"
ONSETS = (0.0, 400_000.0, 800_000.0, 2_000_000.0)
BETAS = (0.0, 5e-3)
STEPS = 4_000_000
SEEDS = 20
PENALTY = 0.03
"""Lesson-2 coefficient (reward per J of actuator work): measured scales in the module docstring."""
LATE = 0.2
"""The late window: the last 20 % of updates."""
STILL_FRACTION = 0.1
"""A learner is still when its late forward velocity is below this fraction of the penalty-free median."""
METRICS = (("return", "return per episode"), ("forward_velocity", "forward velocity (m/s)"),
           ("energy", "energy per decision (J)"))
"""(metrics.npz key, label) of the late values compared."""


# ---------------------------------------------------------------------------------------------- loading
def load(run_dir: str):
    """(config.json, {name: array} of metrics.npz)."""
    with open(os.path.join(run_dir, "config.json")) as f:
        spec = json.load(f)
    with np.load(os.path.join(run_dir, "metrics.npz")) as data:
        metrics = {k: np.asarray(data[k]) for k in data.files}
    return spec, metrics


def late_columns(n_updates: int, frac: float = LATE) -> np.ndarray:
    """Indices of the last `frac` of the updates (at least one)."""
    k = max(1, int(math.ceil(frac * n_updates)))
    return np.arange(n_updates - k, n_updates)


def nanmean_rows(rows: np.ndarray) -> np.ndarray:
    """Per-row mean of the finite values (NaN for a row without any)."""
    ok = np.isfinite(rows)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, rows, 0.0).sum(axis=1) / n, np.nan)


def late_values(rows: np.ndarray, frac: float = LATE) -> np.ndarray:
    """[L] each learner's mean over the last `frac` of the updates (NaN where no episode finished there)."""
    return nanmean_rows(rows[:, late_columns(rows.shape[1], frac)])


class Cond:
    """One condition of the run: its name, (penalty, β, onset), its learners and whether the penalty ever starts."""

    def __init__(self, index: int, name: str, penalty: float, beta: float, onset: float, learners: np.ndarray,
                 last_step: float):
        self.index, self.name, self.penalty, self.beta, self.onset = index, name, penalty, beta, onset
        self.learners = learners
        self.penalised = penalty > 0 and onset <= last_step

    @property
    def family(self) -> Tuple[float, float]:
        return self.penalty, self.beta

    @property
    def label(self) -> str:
        return f"onset {format_steps(self.onset)}" + ("" if self.penalised else " (no penalty in this run)")


def conditions(spec, metrics) -> List[Cond]:
    """The run's conditions with learners, ordered by (penalty, β, onset)."""
    cond = np.asarray(metrics["condition"]).astype(int)
    # The learner step of the run's last decision (as sra.sweep counts it): an onset after it never starts.
    last = float(np.asarray(metrics["learner_steps"])[-1]) - float(spec["config"]["num_envs"])
    out = []
    for i, c in enumerate(spec["conditions"]):
        rows = np.flatnonzero(cond == i)
        if not rows.size:
            continue
        first = int(rows[0])
        out.append(Cond(i, str(c["name"]), float(metrics["penalty"][first]), float(metrics["entropy_coef"][first]),
                        float(metrics["onset"][first]), rows, last))
    return sorted(out, key=lambda c: (c.penalty, c.beta, c.onset, c.index))


def families(conds: Sequence[Cond]) -> Dict[Tuple[float, float], List[Cond]]:
    """(penalty, β) -> its conditions by onset."""
    out: Dict[Tuple[float, float], List[Cond]] = {}
    for c in conds:
        out.setdefault(c.family, []).append(c)
    return out


def coinciding(spec) -> List[List[str]]:
    return [list(g) for g in spec.get("coinciding_conditions", [])]


def same_program(spec, a: Cond, b: Cond) -> bool:
    return any(a.name in g and b.name in g for g in coinciding(spec))


# ---------------------------------------------------------------------------------------------- still learners
def still_reference(conds: Sequence[Cond], steps: np.ndarray, velocity: np.ndarray) -> Tuple[np.ndarray, str]:
    """(forward velocities of penalty-free learners, where they come from): the late values of the conditions
    without the penalty if the run has any, else each (penalty, β) family's latest-onset learners over the last
    LATE of the updates before their onset (penalty-free until then)."""
    free = [c for c in conds if not c.penalised]
    if free:
        rows = np.concatenate([c.learners for c in free])
        return late_values(velocity[rows]), ("late forward velocity of the learners without the penalty ("
                                              + ", ".join(c.name for c in free) + ")")
    values, parts = [], []
    for fam in families(conds).values():
        latest = fam[-1]
        before = np.flatnonzero(steps <= latest.onset)
        if not before.size:
            continue
        cols = before[late_columns(before.size)]
        values.append(nanmean_rows(velocity[latest.learners][:, cols]))
        parts.append(f"{latest.name} over learner steps {format_steps(steps[cols[0]])}-{format_steps(steps[cols[-1]])}")
    if not values:
        return np.zeros(0), "none"
    return np.concatenate(values), ("forward velocity of the latest onset's learners before their onset, over the last "
                                    f"{LATE:.0%} of those updates (" + "; ".join(parts) + ")")


def still_threshold(reference: np.ndarray) -> float:
    """STILL_FRACTION x the reference's median; NaN when the penalty-free learners do not walk forward (median
    ≤ 0 or no value): 'still' then means nothing."""
    ref = reference[np.isfinite(reference)]
    if not ref.size or np.median(ref) <= 0:
        return float("nan")
    return float(STILL_FRACTION * np.median(ref))


# ---------------------------------------------------------------------------------------------- report
def _g(x: float, digits: int = 3) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _mean_sd(x: np.ndarray) -> str:
    x = x[np.isfinite(x)]
    if not x.size:
        return "–"
    return f"{x.mean():.3g} ± {x.std(ddof=1):.2g}" if x.size > 1 else f"{x.mean():.3g}"


def _difference_cell(spec, metric: str, a: Cond, b: Cond, late: Dict[str, np.ndarray]) -> str:
    """a − b of the learners' late values: Welch's estimate and 95 % CI, p, and the detectable difference."""
    if same_program(spec, a, b):
        return "same program"
    d = S.welch_difference(late[metric][a.learners], late[metric][b.learners])
    if not d.valid:
        return f"{_g(d.mean_a, 4)} vs {_g(d.mean_b, 4)}: no test (n = {d.n_a}, {d.n_b})"
    return (f"{d.estimate:+.3g} [{_g(d.low)}, {_g(d.high)}], {S.format_p(d.p)}; {_g(d.mean_a, 4)} vs "
            f"{_g(d.mean_b, 4)}; detectable {_g(d.detectable)}")


def _still_cell(spec, a: Cond, b: Cond, still: np.ndarray, known: np.ndarray) -> str:
    """Still fractions a − b: Newcombe's CI, Fisher's exact p, the detectable excess."""
    if same_program(spec, a, b):
        return "same program"
    ka, na = int(still[a.learners].sum()), int(known[a.learners].sum())
    kb, nb = int(still[b.learners].sum()), int(known[b.learners].sum())
    f = S.fraction_difference(ka, na, kb, nb)
    if not f.valid:
        return f"{ka}/{na} vs {kb}/{nb}: no test"
    return (f"{ka}/{na} vs {kb}/{nb}: {f.estimate:+.3g} [{_g(f.low)}, {_g(f.high)}], Fisher {S.format_p(f.p)}; "
            f"detectable {_g(f.detectable)}")


def comparisons(fam: Sequence[Cond]) -> List[Tuple[Cond, Cond]]:
    """(a, b) pairs of a (penalty, β) family: every later onset against onset 0, then every earlier onset against
    the latest (onset 0 against the latest only once)."""
    if len(fam) < 2:
        return []
    first, latest = fam[0], fam[-1]
    return [(c, first) for c in fam[1:]] + [(c, latest) for c in fam[1:-1]]


def convergence_rows(conds, steps, metrics, late) -> List[str]:
    """Per condition and metric: the mean learner slope over the late window per 1M steps (CI), and the change it
    implies over the window relative to the late value."""
    cols = late_columns(steps.size)
    width = float(steps[cols[-1]] - steps[cols[0]]) if cols.size > 1 else 0.0
    rows = ["| condition | " + " | ".join(f"{label}: slope per 1M [95 % CI]; change over the window / late value"
                                         for _, label in METRICS) + " |",
            "|---|" + "---|" * len(METRICS)]
    moving, biggest = [], []
    for c in conds:
        cells = []
        for key, label in METRICS:
            if key not in metrics:
                cells.append("–")
                continue
            slope = S.slope_ci(S.learner_slopes(steps[cols], metrics[key][c.learners][:, cols]))
            level = np.nanmean(late[key][c.learners]) if np.isfinite(late[key][c.learners]).any() else np.nan
            rel = slope.mean * width / 1e6 / abs(level) if np.isfinite(level) and level != 0 else np.nan
            flag = "" if slope.flat else " (changing)"
            biggest.append((rel, f"{c.name}, {key}"))
            cells.append(f"{_g(slope.mean)} [{_g(slope.low)}, {_g(slope.high)}]; {_g(100 * rel, 2)} %{flag}")
            if not slope.flat:
                moving.append(f"{c.name} ({key})")
        rows.append(f"| {c.name} | " + " | ".join(cells) + " |")
    rows.append("")
    changes = [(abs(r), name) for r, name in biggest if np.isfinite(r)]
    if changes:
        r, name = max(changes)
        rows.append(f"Largest change the late-window slopes imply over the window: {100 * r:.2g} % of the late value "
                    f"({name}).")
    if moving:
        rows.append(f"Still changing over the late window (slope CI excludes 0): {', '.join(moving)}. Their late "
                    "values are points on curves that have not converged; the comparisons involving them compare "
                    "where the curves are at this budget.")
    else:
        rows.append("No condition's late-window slope CI excludes 0 (or no CI could be computed).")
    return rows


def render_report(spec, metrics, conds, late, still, known, threshold, ref_text, figures, reference_n=1) -> str:
    steps = np.asarray(metrics["learner_steps"], np.float64)
    cfg = spec["config"]
    preset = spec.get("learner_preset") or "?"
    env_values = spec.get("env_values", {})
    n_cols = late_columns(steps.size)
    fams = families(conds)
    lines = [f"# Locomotion critical period ({NAME})", "",
             f"{len(metrics['seed'])} learners in {len(conds)} conditions, {int(steps[-1]):,} learner steps each "
             f"({steps.size} updates of {cfg['num_envs']} envs x {cfg['rollout_length']} decisions), learner preset "
             f"`{preset}` ({cfg['action_transform']} actions, {cfg['advantage_norm']} advantages, "
             f"{cfg['entropy_reduce']} entropy, {cfg['schedule']} schedule). Env: walker with energy_penalty="
             f"{env_values.get('energy_penalty', '?')}, episodes of {env_values.get('episode_length', '?')} decisions. "
             "Lesson 2 charges penalty_coef x the actuators' mechanical work per decision (J) from the onset on.", "",
             f"Late value: each learner's mean over the last {LATE:.0%} of the updates ({n_cols.size} updates, learner "
             f"steps {int(steps[n_cols[0]]):,}-{int(steps[-1]):,}); every test takes one value per learner.", ""]
    planned, few = int(cfg.get("total_steps", STEPS)), min(c.learners.size for c in conds) < SEEDS
    at_that_point = ("every comparison below is of the curves at that point (the convergence table says how far they "
                     "still move).")
    if not few and STEPS / 2 <= float(steps[-1]) < min(planned, STEPS):
        lines += [f"**Stopped at {int(steps[-1]):,} of the planned {planned:,} learner steps** (the run was "
                  "interrupted; `train.py --resume` continues it from its checkpoint): the late window ends there, so "
                  + at_that_point, ""]
    elif not few and STEPS / 2 <= float(steps[-1]) < STEPS:
        lines += [f"**A shorter budget than the study's {STEPS:,} learner steps** ({int(steps[-1]):,}, as planned by "
                  "`--steps`): " + at_that_point, ""]
    elif float(steps[-1]) < STEPS or few:
        lines += [f"**Smoke-sized run** (fewer than {STEPS:,} steps or {SEEDS} seeds per condition): the numbers "
                  "below test the pipeline, not the hypothesis.", ""]
    if np.isfinite(threshold):
        lines += [f"Still: late forward velocity < {threshold:.3g} m/s = {STILL_FRACTION:.0%} of the median of the "
                  f"{ref_text}.", ""]
    else:
        why = (f"the reference gait ({ref_text}) does not walk forward (median forward velocity ≤ 0 or no value)"
               if reference_n else "no learner runs without the penalty for any part of this run")
        lines += [f"Still: not defined — {why}, so no learner is called still.", ""]
    groups = coinciding(spec)
    if groups:
        lines += ["Conditions that are one program under this budget (compared, they would test only seeds): "
                  + "; ".join(", ".join(g) for g in groups) + ".", ""]

    lines += ["## Late values per condition", "",
              "| condition | penalty | β | onset | n | " + " | ".join(label for _, label in METRICS)
              + " | still |", "|---|---|---|---|---|" + "---|" * len(METRICS) + "---|"]
    for c in conds:
        cells = [_mean_sd(late[k][c.learners]) if k in late else "–" for k, _ in METRICS]
        k, n = int(still[c.learners].sum()), int(known[c.learners].sum())
        lines.append(f"| {c.name} | {c.penalty:g} | {format_beta(c.beta)} | {format_steps(c.onset)} | "
                     f"{c.learners.size} | " + " | ".join(cells) + f" | {k} of {n} |")
    lines += ["", "(mean ± SD over learners; still: of the learners with a late forward velocity)", ""]

    lines += ["## Onsets compared", "",
              "Per (penalty, β): each onset against onset 0 and against the latest onset (a − b of learners' late "
              "values; Welch's 95 % CI, a percentile bootstrap CI, and the smallest difference this n detects with "
              "80 % power, two-sided α .05). A CI that excludes 0 is a difference; a CI inside ± the detectable "
              "difference is a null the run can see.", ""]
    for (penalty, beta), fam in fams.items():
        lines += [f"### penalty {penalty:g}, β={format_beta(beta)}", ""]
        pairs = comparisons(fam)
        if not pairs:
            lines += ["One onset only: nothing to compare.", ""]
            continue
        shown = [(k, label) for k, label in METRICS if k in late]
        head = ["a − b"] + [label for _, label in shown] + (["still fraction"] if np.isfinite(threshold) else [])
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for a, b in pairs:
            cells = [_difference_cell(spec, k, a, b, late) for k, _ in shown]
            if np.isfinite(threshold):
                cells.append(_still_cell(spec, a, b, still, known))
            lines.append(f"| {a.label} − {b.label} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["(each cell: estimate [95 % CI] (Welch's t; still: Newcombe's CI and Fisher's exact test), p; the two "
              "means; the smallest difference detectable at 80 % power. 'same program': the two conditions are one "
              "program under this budget, so a difference would be seed noise: not tested.)", ""]

    lines += ["## Convergence of the late window", ""]
    lines += convergence_rows(conds, steps, metrics, late)
    lines += ["", "## Figures", ""] + [f"- {name}" for name in figures]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------- figures
def _title(spec, metrics) -> str:
    cfg = spec["config"]
    steps = int(np.asarray(metrics["learner_steps"])[-1])
    pens = sorted({float(p) for p in np.asarray(metrics["penalty"])})
    return (f"walker critical period: learner preset '{spec.get('learner_preset') or '?'}' "
            f"({cfg['num_envs']} envs x {cfg['rollout_length']})\nenergy penalty "
            f"{'/'.join(f'{p:g}' for p in pens)} per J, {steps:,} steps")


def figures(run_dir, spec, metrics, conds, late, still, threshold) -> List[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import t as t_dist

    from sra.analysis import goals as GA

    names: List[str] = []
    save = GA.saver(run_dir, names)
    fams = families(conds)
    keys = [(k, label) for k, label in METRICS if k in metrics]
    steps = np.asarray(metrics["learner_steps"], np.float64)
    rng = np.random.default_rng(0)
    size = (max(6.0, 3.6 * len(fams) + 1), 2.8 * len(keys) + 0.4)

    # Every learner a point: late values per condition, one panel per metric and (penalty, β).
    fig, axs = plt.subplots(len(keys), len(fams), figsize=size, squeeze=False)
    for col, ((penalty, beta), fam) in enumerate(fams.items()):
        for row, (key, label) in enumerate(keys):
            ax = axs[row, col]
            for x, c in enumerate(fam):
                v = late[key][c.learners]
                s = still[c.learners]
                jitter = x + rng.uniform(-0.18, 0.18, v.size)
                ax.plot(jitter[~s], v[~s], "o", ms=3, alpha=0.6, color="C0")
                ax.plot(jitter[s], v[s], "x", ms=4, alpha=0.8, color="C3")
                f = v[np.isfinite(v)]
                if f.size:
                    half = (t_dist.ppf(0.975, f.size - 1) * f.std(ddof=1) / np.sqrt(f.size)) if f.size > 1 else 0
                    ax.errorbar(x + 0.3, f.mean(), yerr=half, fmt="s", color="k", ms=4, capsize=3)
            if key == "forward_velocity" and np.isfinite(threshold):
                ax.axhline(threshold, color="C3", ls=":", lw=1)
            ax.set_xticks(range(len(fam)))
            ax.set_xticklabels([format_steps(c.onset) for c in fam])
            ax.set_xlim(-0.5, len(fam) - 0.3)
            if row == len(keys) - 1:
                ax.set_xlabel("onset (learner steps)")
            if col == 0:
                ax.set_ylabel(f"late {label}", fontsize=8)
            if row == 0:
                ax.set_title(f"penalty {penalty:g}, β={format_beta(beta)}", fontsize=9)
    fig.suptitle(_title(spec, metrics) + "\nlate values: one point per learner (x: still), black: mean ± 95 % CI",
                 fontsize=9)
    save(fig, "fig_learners.png")

    # Mean curves per condition, the onsets and the late window marked.
    cols = late_columns(steps.size)
    fig, axs = plt.subplots(len(keys), len(fams), figsize=size, squeeze=False)
    for col, ((penalty, beta), fam) in enumerate(fams.items()):
        for row, (key, label) in enumerate(keys):
            ax = axs[row, col]
            for c in fam:
                xs, m, se = GA.curve(steps, metrics[key][c.learners])
                line, = ax.plot(xs, m, lw=1, label=format_steps(c.onset))
                ax.fill_between(xs, m - se, m + se, color=line.get_color(), alpha=0.2)
                if 0 < c.onset <= steps[-1]:
                    ax.axvline(c.onset, color=line.get_color(), ls=":", lw=0.8)
            ax.axvspan(steps[cols[0]], steps[-1], color="0.9", zorder=0)
            if col == 0:
                ax.set_ylabel(label, fontsize=8)
            if row == len(keys) - 1:
                ax.set_xlabel("learner steps")
            if row == 0:
                ax.set_title(f"penalty {penalty:g}, β={format_beta(beta)}", fontsize=9)
                ax.legend(title="onset", fontsize=7, title_fontsize=7)
    fig.suptitle(_title(spec, metrics) + "\nmean ± SE over learners; dotted: onsets; grey: the late window",
                 fontsize=9)
    save(fig, "fig_curves.png")
    return names


# ---------------------------------------------------------------------------------------------- entry point
def analyse(run_dir: str) -> str:
    """REPORT.md and the figures for a walker_critical_period run directory; returns the report's path."""
    spec, metrics = load(run_dir)
    conds = conditions(spec, metrics)
    steps = np.asarray(metrics["learner_steps"], np.float64)
    nan = np.full(len(metrics["seed"]), np.nan)
    late = {key: late_values(metrics[key]) if key in metrics else nan for key, _ in METRICS}
    velocity = metrics.get("forward_velocity", np.full((len(metrics["seed"]), steps.size), np.nan))
    reference, ref_text = still_reference(conds, steps, velocity)
    threshold = still_threshold(reference)
    known = np.isfinite(late["forward_velocity"]) & np.isfinite(threshold)
    still = known & (late["forward_velocity"] < threshold)
    names = figures(run_dir, spec, metrics, conds, late, still, threshold)
    path = os.path.join(run_dir, "REPORT.md")
    with open(path, "w") as f:
        f.write(render_report(spec, metrics, conds, late, still, known, threshold, ref_text, names,
                              int(np.isfinite(reference).sum())))
    return path


from sra.study import Study, register  # noqa: E402  (after the functions the record names)

STUDY = register(Study(
    name=NAME,
    description="walker: energy-penalty onset {0, 400K, 800K, 2M} x entropy coefficient {0, 5e-3} x seeds, 4M "
                "steps, the walker's brax learner (20 envs x 256-decision rollouts)",
    preset="brax",      # the walker's registered learner (sra/envs/__init__.py) ...
    steps=STEPS,
    seeds=SEEDS,
    hyper={"penalty": PENALTY},
    config={"env": "walker", "rollout_length": 256,  # ... with its 256-decision rollouts
            "env_overrides": (("energy_penalty", True),)},
    grid={"onset": ONSETS, "entropy_coef": BETAS},
    analyse=analyse,
    module="sweeps.walker_critical_period",
))


if __name__ == "__main__":
    print(analyse(sys.argv[1]))
