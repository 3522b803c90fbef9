"""Analysis shared by the goal-exploration studies (sweeps/sagg_reacher, sweeps/sagg_walker, ...): loading a run
with its tree snapshots, per-condition curves and late values, Welch tests of the studies' claims, region-tree
drawing, and the per-chunk evaluation hook on held-out goals that writes the snapshots.

A study's own module keeps only what is its own: its conditions, its held-out goals, its figures of its goal space
and its report's wording.
"""

from __future__ import annotations

import glob
import json
import os
from typing import Dict, List, Optional

import numpy as np

NUM_SNAPSHOTS = 8
"""Tree snapshots saved over a run (at about evenly spaced points of training)."""

SAGG_CONDITIONS = (
    {"name": "SAGG-RIAC", "goal_sampler": 0.0, "maturation": 0.0},
    {"name": "uniform", "goal_sampler": 1.0, "maturation": 0.0},
    {"name": "fixed targets", "goal_sampler": 2.0, "maturation": 0.0},
    {"name": "McSAGG", "goal_sampler": 0.0, "maturation": 1.0},
)
"""The SAGG studies' conditions: one program (`Config.goals='switch'`, every learner's `Hyper.goal_sampler` picks
SAGG-RIAC, uniform or the fixed targets; the maturational clock limits only McSAGG's joints)."""


def sagg_learners(base, seeds, config=None, options=None):
    """The SAGG studies' learner table: SAGG_CONDITIONS x seeds (no movement penalty: no curriculum here)."""
    from sra import sweep
    base = base.replace(penalty=np.float32(0.0), onset=np.float32(0.0))
    return sweep.from_conditions(base, seeds, [dict(c) for c in SAGG_CONDITIONS])


def evaluation_hook(config, learners_table, run_dir: Optional[str], test_goals: np.ndarray):
    """A per-chunk hook that evaluates every learner's deterministic policy on `test_goals` [G, D] (metrics
    `eval_error`, `eval_closest`: means over the goals) and at NUM_SNAPSHOTS points of training saves every
    learner's SAGG tree (and its per-goal errors) to snapshots/tree_<update>.npz. Shared by the SAGG studies."""
    import jax

    from sra import goals as G
    from sra.sweep import compile_programs

    programs = compile_programs(config, learners_table.size)
    goals = jax.numpy.asarray(test_goals)
    total = config.num_updates
    marks = sorted({max(1, int(round(total * (i + 1) / NUM_SNAPSHOTS))) for i in range(NUM_SNAPSHOTS)})
    saved = set()
    n = learners_table.size

    @jax.jit
    def describe(trees):
        buf = jax.vmap(G.chronological)(trees)
        counts = buf.valid.sum(-1)
        mean_comp = (buf.comp * buf.valid).sum(-1) / jax.numpy.maximum(counts, 1)
        return {"bounds": trees.bounds, "is_leaf": trees.is_leaf, "n_nodes": trees.n_nodes,
                "interest": jax.vmap(G.interest)(trees), "mean_competence": mean_comp, "count": counts}

    def hook(done: int, state, hyper) -> Dict[str, np.ndarray]:
        ev = jax.device_get(programs.evaluate(state, hyper, goals))
        if run_dir is not None and any(m <= done and m not in saved for m in marks):
            saved.update(m for m in marks if m <= done)
            goal_state = state.curricula["goals"].sampler
            trees = goal_state[0] if isinstance(goal_state, tuple) else goal_state
            snap = {k: np.asarray(v)[:n] for k, v in jax.device_get(describe(trees)).items()}
            snap.update(eval_error=np.asarray(ev["eval_error"])[:n], test_goals=np.asarray(goals),
                        update=np.int64(done), learner_steps=np.int64(done * config.buffer_size))
            os.makedirs(os.path.join(run_dir, "snapshots"), exist_ok=True)
            path = os.path.join(run_dir, "snapshots", f"tree_{done:06d}.npz")
            np.savez_compressed(path + ".tmp.npz", **snap)
            os.replace(path + ".tmp.npz", path)
        return {"eval_error": np.asarray(ev["eval_error"]).mean(-1), "eval_closest": np.asarray(ev["eval_closest"]).mean(-1)}

    return hook


# ---------------------------------------------------------------------------------------------- analysis
def load_goal_run(run_dir: str):
    with open(os.path.join(run_dir, "config.json")) as f:
        spec = json.load(f)
    with np.load(os.path.join(run_dir, "metrics.npz")) as data:
        metrics = {k: data[k] for k in data.files}
    for old, new in (("range_shoulder", "range_proximal"), ("range_elbow", "range_distal")):  # before 2026-12-15
        if old in metrics and new not in metrics:
            metrics[new] = metrics.pop(old)
    snaps = []
    for path in sorted(glob.glob(os.path.join(run_dir, "snapshots", "tree_*.npz"))):
        with np.load(path) as data:
            snaps.append({k: data[k] for k in data.files})
    return spec, metrics, snaps


def by_condition(spec, metrics):
    names = [c["name"] for c in spec["conditions"]]
    cond = np.asarray(metrics["condition"])
    return names, {name: cond == i for i, name in enumerate(names)}


def curve(x: np.ndarray, rows: np.ndarray):
    """Mean and standard error over learners at the columns where any learner has a value."""
    cols = np.isfinite(rows).any(axis=0)
    r = rows[:, cols]
    n = np.isfinite(r).sum(0)
    mean = np.nanmean(r, axis=0)
    se = np.nanstd(r, axis=0) / np.sqrt(np.maximum(n, 1))
    return x[cols], mean, se


def late_means(rows: np.ndarray, frac: float = 0.2) -> np.ndarray:
    """Each learner's mean over the last `frac` of its valued columns."""
    out = []
    for r in rows:
        v = r[np.isfinite(r)]
        out.append(np.mean(v[-max(1, int(round(frac * len(v)))):]) if len(v) else np.nan)
    return np.asarray(out)


def welch_t(a, b):
    from scipy import stats
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return np.nan, np.nan
    t = stats.ttest_ind(a, b, equal_var=False)
    return float(t.statistic), float(t.pvalue)


def plot_curves(ax, x, metrics, key, groups, names, ylabel):
    for name in names:
        if key not in metrics or not groups[name].any():
            continue
        xs, m, se = curve(x, metrics[key][groups[name]])
        line, = ax.plot(xs, m, label=name)
        ax.fill_between(xs, m - se, m + se, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("learner steps")
    ax.set_ylabel(ylabel)


def leaf_slice(snap, i, axes, fixed_axis, fixed_value, values, res=120, lower=None, upper=None):
    """[res, res] image of `values` of the leaf containing each grid point of a plane (axes (a, b), the
    `fixed_axis` coordinate, if any, fixed; None for a 2-D goal space); NaN outside every leaf."""
    bounds, leaf = snap["bounds"][i], snap["is_leaf"][i]
    a, b = axes
    ga = np.linspace(lower[a], upper[a], res, endpoint=False) + (upper[a] - lower[a]) / (2 * res)
    gb = np.linspace(lower[b], upper[b], res, endpoint=False) + (upper[b] - lower[b]) / (2 * res)
    pa, pb = np.meshgrid(ga, gb)
    pts = np.zeros(pa.shape + (bounds.shape[-1],))
    pts[..., a], pts[..., b] = pa, pb
    if fixed_axis is not None:
        pts[..., fixed_axis] = fixed_value
    img = np.full(pa.shape, np.nan)
    for n in np.flatnonzero(leaf):
        lo, hi = bounds[n, 0], bounds[n, 1]
        # Cell centres never lie on Y's (closed) upper faces, so the half-open test places each in one leaf.
        img[np.all((pts >= lo) & (pts < hi), axis=-1)] = values[n]
    return img


def draw_leaves(ax, bounds, leaf, a: int = 0, b: int = 1) -> None:
    """Outline every leaf box of one tree, projected on goal axes (a, b)."""
    from matplotlib.patches import Rectangle
    for n in np.flatnonzero(leaf):
        lo, hi = bounds[n, 0], bounds[n, 1]
        ax.add_patch(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b], fill=False, lw=0.6, alpha=0.5,
                               color="C0"))


def saver(run_dir: str, figures: List[str]):
    """save(fig, name): write the figure into run_dir and record its name in `figures`."""
    import matplotlib.pyplot as plt

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(os.path.join(run_dir, name), dpi=110)
        plt.close(fig)
        figures.append(name)
    return save


def training_figures(save, x, metrics, groups, names, chance: float, error_label: str,
                      joints=("shoulder", "elbow")) -> None:
    """fig_reachable, fig_eval_error and fig_mcsagg: the curves over training every SAGG study draws. `chance`:
    the fraction of uniform goals within reach; `joints`: names of the clock's two joint groups (the
    `range_proximal` and `range_distal` metrics)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    plot_curves(ax, x, metrics, "goal_reachable_frac", groups, names, "fraction of sampled goals within reach")
    ax.axhline(chance, color="k", ls=":", lw=1, label="uniform (volume)")
    ax.legend()
    save(fig, "fig_reachable.png")

    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    plot_curves(axs[0], x, metrics, "eval_error", groups, names, error_label)
    plot_curves(axs[1], x, metrics, "competence", groups, names, "competence of training attempts")
    axs[0].legend()
    save(fig, "fig_eval_error.png")

    mc = [n for n in ("SAGG-RIAC", "McSAGG") if n in groups]
    fig, axs = plt.subplots(1, 3, figsize=(14, 4))
    plot_curves(axs[0], x, metrics, "eval_error", groups, mc, error_label)
    plot_curves(axs[1], x, metrics, "psi", groups, mc, "ψ (SAGG-RIAC's clock runs but limits nothing)")
    for key, joint, ls in (("range_proximal", joints[0], "-"), ("range_distal", joints[1], "--")):
        if key in metrics and "McSAGG" in groups and groups["McSAGG"].any():
            xs, m, _ = curve(x, metrics[key][groups["McSAGG"]])
            axs[2].plot(xs, m, ls=ls, label=f"McSAGG {joint}")
    axs[2].set_xlabel("learner steps")
    axs[2].set_ylabel("joint command range")
    axs[0].legend()
    axs[2].legend()
    save(fig, "fig_mcsagg.png")


def snapshot_times(snaps, k: int = 4):
    """At most k snapshots spread over training, first and last included."""
    return snaps if len(snaps) <= k else [snaps[j] for j in np.linspace(0, len(snaps) - 1, k).astype(int)]


def uniform_reachable_fraction(lower, upper, reach=None, n=200_000, inside=None) -> float:
    """Monte-Carlo fraction of the goal box within reach: |g| <= reach, or `inside(points [n, D]) -> [n]`."""
    pts = lower + np.random.default_rng(0).random((n, len(lower))) * (upper - lower)
    return float(np.mean(inside(pts) if inside is not None else np.linalg.norm(pts, axis=1) <= reach))


# (metric, column title) of the report's table
TABLE_COLUMNS = (("goal_reachable_frac", "goals within reach"), ("competence", "competence"),
                 ("eval_error", "held-out error"), ("eval_closest", "held-out closest"))


CLAIMS = (  # (text, condition a, condition b, metric, a's value greater than b's?)
    ("(a) SAGG-RIAC samples more goals within reach than uniform goals", "SAGG-RIAC", "uniform",
     "goal_reachable_frac", True),
    ("(b) SAGG-RIAC reaches held-out goals more accurately than uniform goals", "SAGG-RIAC", "uniform",
     "eval_error", False),
    ("(b) SAGG-RIAC reaches held-out goals more accurately than the fixed targets", "SAGG-RIAC",
     "fixed targets", "eval_error", False),
    ("(c) McSAGG reaches held-out goals more accurately than SAGG-RIAC", "McSAGG", "SAGG-RIAC",
     "eval_error", False),
)


def late_values(metrics, names, groups, keys) -> Dict:
    """{(condition, metric): [learners] late values} (NaN where the metric is missing)."""
    return {(name, key): (late_means(metrics[key][groups[name]]) if key in metrics
                          else np.full(int(groups[name].sum()), np.nan))
            for name in names for key in keys}


def results_lines(spec, metrics, names, groups, eval_line, full_steps: int, full_seeds: int = 10,
                  columns=TABLE_COLUMNS, claims=CLAIMS, extra=()) -> List[str]:
    """The report's table of late values per condition, the claims with Welch t-tests, McSAGG's ψ, the first and
    last held-out error (`eval_line(first, last) -> str`), `extra` lines, and the plain statement that a run
    shorter than `full_steps` or with fewer than `full_seeds` seeds per condition shows nothing."""
    lines = ["Late = each learner's mean over the last 20% of its values; ± = SD over seeds.", "",
             "| condition | learners | " + " | ".join(f"{title} (late)" for _, title in columns) + " | leaves (end) |",
             "|---|---|" + "---|" * len(columns) + "---|"]
    late = late_values(metrics, names, groups, [k for k, _ in columns] + [c[3] for c in claims])
    for name in names:
        sel = groups[name]
        row = [name, str(int(sel.sum()))]
        for key, _ in columns:
            v = late[(name, key)]
            row.append(f"{np.nanmean(v):.3f} ± {np.nanstd(v):.3f}" if np.isfinite(v).any() else "n/a")
        leaves = metrics["goal_leaves"][sel][:, -1] if "goal_leaves" in metrics else np.full(sel.sum(), np.nan)
        row.append(f"{np.nanmean(leaves):.1f}")
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## What held", ""]

    for text, a, b, key, greater in claims:
        if a not in groups or b not in groups:
            continue
        va, vb = late[(a, key)], late[(b, key)]
        t, p = welch_t(va, vb)
        ma, mb = np.nanmean(va), np.nanmean(vb)
        held = np.isfinite(p) and p < 0.05 and ((ma > mb) if greater else (ma < mb))
        verdict = "held" if held else ("not shown" if np.isfinite(p) else "untested (too few learners)")
        lines.append(f"- {text}: {a} {ma:.3f} vs {b} {mb:.3f} (Welch t = {t:.2f}, p = {p:.3g}) — **{verdict}**.")
    if "psi" in metrics and "McSAGG" in groups:
        psi = metrics["psi"][groups["McSAGG"]][:, -1]
        lines.append(f"- McSAGG's ψ at the end: {np.nanmean(psi):.3f} ± {np.nanstd(psi):.3f} (from "
                     f"{np.nanmean(metrics['psi'][groups['McSAGG']][:, 0]):.3f}).")
    if "eval_error" in metrics:  # how far reaching got at all: the first and the last evaluation, all learners
        first, last = first_last(metrics["eval_error"])
        lines.append(eval_line(first, last))
    lines += list(extra)
    seeds = min(int(m.sum()) for m in groups.values())
    if seeds < full_seeds or int(spec["steps"]) < full_steps:
        lines += ["", f"With {seeds} seed(s) per condition and {int(spec['steps']):,} steps this is a smoke test of "
                  "the pipeline, not evidence either way: the claims need the full budget and seeds."]
    return lines


def first_last(rows: np.ndarray):
    """Mean over learners of each learner's first and last finite value."""
    vals = [r[np.isfinite(r)] for r in rows if np.isfinite(r).any()]
    return np.nanmean([v[0] for v in vals]), np.nanmean([v[-1] for v in vals])


def figure_lines(figures) -> List[str]:
    return ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
