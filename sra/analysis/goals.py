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
import re
from typing import Dict, List, Optional

import numpy as np

from sra.analysis import stats as S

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


def sagg_learners(base, seeds, config=None, options=None, conditions=SAGG_CONDITIONS):
    """A SAGG study's learner table: `conditions` x seeds (no movement penalty: no curriculum here)."""
    from sra import sweep
    base = base.replace(penalty=np.float32(0.0), onset=np.float32(0.0))
    return sweep.from_conditions(base, seeds, [dict(c) for c in conditions])


def evaluation_hook(config, learners_table, run_dir: Optional[str], test_goals: np.ndarray):
    """A per-chunk hook that evaluates every learner's deterministic policy on `test_goals` [G, D] (metrics
    `eval_error`, `eval_closest`, `eval_success`, `eval_time_near`: means over the goals, see
    `GoalCurriculum.evaluator`) and at NUM_SNAPSHOTS points of training saves every
    learner's SAGG tree (and its per-goal errors) to snapshots/tree_<update>.npz. Shared by the SAGG studies."""
    import jax

    from sra import goals as G
    from sra.sweep import compile_programs

    programs = compile_programs(config, learners_table.size)
    goals = jax.numpy.asarray(test_goals)
    total = config.num_updates
    marks = sorted({max(1, int(round(total * (i + 1) / NUM_SNAPSHOTS))) for i in range(NUM_SNAPSHOTS)})
    saved = saved_marks(run_dir, marks)  # a resumed run: the marks its snapshots already cover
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
            snap.update({k: np.asarray(v)[:n] for k, v in ev.items()})
            snap.update(test_goals=np.asarray(goals),
                        update=np.int64(done), learner_steps=np.int64(done * config.buffer_size))
            os.makedirs(os.path.join(run_dir, "snapshots"), exist_ok=True)
            path = os.path.join(run_dir, "snapshots", f"tree_{done:06d}.npz")
            np.savez_compressed(path + ".tmp.npz", **snap)
            os.replace(path + ".tmp.npz", path)
        return {k: np.asarray(v).mean(-1) for k, v in ev.items()}

    return hook


def saved_marks(run_dir: Optional[str], marks) -> set:
    """The snapshot marks (updates) a run directory's snapshots already cover: every mark up to its latest
    snapshot's update (a resumed run then saves only the marks after it, not one more at its first chunk)."""
    paths = snapshot_paths(run_dir) if run_dir is not None else []
    last = max((int(os.path.basename(p)[len("tree_"):-len(".npz")]) for p in paths), default=0)
    return {m for m in marks if m <= last}


def snapshot_paths(run_dir: str) -> List[str]:
    """A run's tree snapshots in training order (snapshots/tree_<update>.npz; not a killed save's .tmp file)."""
    paths = glob.glob(os.path.join(run_dir, "snapshots", "tree_*.npz"))
    return sorted(p for p in paths if re.fullmatch(r"tree_\d+\.npz", os.path.basename(p)))


# ---------------------------------------------------------------------------------------------- analysis
def load_goal_run(run_dir: str):
    """(config.json's record, metrics.npz's columns, the tree snapshots in training order). A snapshot slimmed by
    `slim_snapshots` comes back at the run's full learner count, its dropped learners' rows NaN (False, -1)."""
    with open(os.path.join(run_dir, "config.json")) as f:
        spec = json.load(f)
    with np.load(os.path.join(run_dir, "metrics.npz")) as data:
        metrics = {k: data[k] for k in data.files}
    for old, new in (("range_shoulder", "range_proximal"), ("range_elbow", "range_distal")):  # before 2026-12-15
        if old in metrics and new not in metrics:
            metrics[new] = metrics.pop(old)
    snaps = []
    for path in snapshot_paths(run_dir):
        with np.load(path) as data:
            snap = {k: data[k] for k in data.files}
        if SLIM_KEY in snap:
            snap = _widen(snap, len(metrics["seed"]))
        snaps.append(snap)
    return spec, metrics, snaps


SLIM_KEY = "kept_learners"
"""In a slimmed snapshot: the learner indices (rows of the run's learner axis) whose trees it keeps."""


def _widen(snap, n: int):
    """A slimmed snapshot's per-learner arrays at all `n` learners again: the kept rows in place, the rest NaN
    (float), False (bool) or -1 (integer)."""
    kept = np.asarray(snap.pop(SLIM_KEY))
    out = {}
    for k, v in snap.items():
        if _per_learner(k, v, kept.size):
            fill = np.nan if v.dtype.kind == "f" else (False if v.dtype == bool else -1)
            full = np.full((n,) + v.shape[1:], fill, v.dtype)
            full[kept] = v
            v = full
        out[k] = v
    return out


def _per_learner(key: str, value: np.ndarray, n: int) -> bool:
    """Whether a snapshot's array has one row per learner of `n` (the held-out goals are shared by all)."""
    return value.ndim > 0 and value.shape[0] == n and key != "test_goals"


def _learner_count(run_dir: str) -> int:
    with np.load(os.path.join(run_dir, "metrics.npz")) as data:
        return len(data["seed"])


def slim_snapshots(run_dir: str, keep) -> int:
    """Rewrite a run's tree snapshots to keep only the learners `keep` (indices), e.g. to commit a large run's
    results: the figures draw one learner a condition. Returns the bytes the snapshots take afterwards."""
    keep = np.unique(np.asarray(keep, np.int64))
    n = _learner_count(run_dir)
    if keep.size == 0 or keep[0] < 0 or keep[-1] >= n:
        raise ValueError(f"keep must be learner indices in 0..{n - 1}, got {keep.tolist()}")
    total = 0
    for path in snapshot_paths(run_dir):
        with np.load(path) as data:
            snap = {k: data[k] for k in data.files}
        if SLIM_KEY in snap:
            snap = _widen(snap, n)
        slim = {k: (v[keep] if _per_learner(k, v, n) else v) for k, v in snap.items()}
        slim[SLIM_KEY] = keep
        np.savez_compressed(path + ".tmp.npz", **slim)
        os.replace(path + ".tmp.npz", path)
        total += os.path.getsize(path)
    return total


def slim_metrics(run_dir: str, keep) -> int:
    """Rewrite a run's metrics.npz with only the per-update columns `keep` (and every per-learner or per-update
    array of one dimension: condition, seed, the learner steps, ...), compressed. Returns its bytes afterwards."""
    path = os.path.join(run_dir, "metrics.npz")
    with np.load(path) as data:
        missing = sorted(set(keep) - set(data.files))
        if missing:
            raise ValueError(f"keep names columns metrics.npz lacks: {', '.join(missing)}; "
                             f"it has {', '.join(data.files)}")
        out = {k: data[k] for k in data.files if k in set(keep) or data[k].ndim < 2}
    np.savez_compressed(path + ".tmp.npz", **out)
    os.replace(path + ".tmp.npz", path)
    return os.path.getsize(path)


def first_of_each_condition(metrics) -> np.ndarray:
    """The learner index of each condition's first learner (what the studies' region figures draw); `metrics` a
    run's columns or its directory."""
    if isinstance(metrics, (str, os.PathLike)):
        with np.load(os.path.join(metrics, "metrics.npz")) as data:
            metrics = {"condition": data["condition"]}
    _, first = np.unique(np.asarray(metrics["condition"]), return_index=True)
    return np.sort(first)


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

    if "eval_success" in metrics:
        fig, axs = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 2]})
        plot_curves(axs[0], x, metrics, "eval_success", groups, names, "held-out success (closest ≤ radius)")
        axs[0].set_ylim(-0.02, 1.02)
        axs[0].legend(fontsize=7)
        late = [late_means(metrics["eval_success"][groups[n]]) for n in names]
        rng = np.random.default_rng(0)
        for i, v in enumerate(late):  # every learner a point: success is often bimodal over seeds
            axs[1].scatter(i + rng.uniform(-0.15, 0.15, v.size), v, s=12, alpha=0.7)
            axs[1].errorbar(i + 0.3, np.nanmean(v), yerr=1.96 * S.sample_sd(v) / np.sqrt(max(v.size, 1))
                            if v.size > 1 else 0, fmt="k_", capsize=3)
        axs[1].set_xticks(range(len(names)), names, rotation=30, fontsize=7)
        axs[1].set_ylim(-0.02, 1.02)
        axs[1].set_ylabel("late held-out success per learner (mean, 95 % CI)")
        save(fig, "fig_eval_success.png")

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
                 ("eval_error", "held-out error"), ("eval_closest", "held-out closest"),
                 ("eval_success", "held-out success"))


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
        lines.append(claim_line(text, a, b, late[(a, key)], late[(b, key)], greater))
    if "psi" in metrics and "McSAGG" in groups:
        psi = metrics["psi"][groups["McSAGG"]][:, -1]
        lines.append(f"- McSAGG's ψ at the end: {np.nanmean(psi):.3f} ± {np.nanstd(psi):.3f} (from "
                     f"{np.nanmean(metrics['psi'][groups['McSAGG']][:, 0]):.3f}).")
    if "eval_error" in metrics:  # how far reaching got at all: the first and the last evaluation, all learners
        first, last = first_last(metrics["eval_error"])
        lines.append(eval_line(first, last))
    lines += outcome_lines(metrics, names, groups)
    lines += list(extra)
    seeds = min(int(m.sum()) for m in groups.values())
    planned = int(spec["steps"])
    reached = int(np.nanmax(metrics["learner_steps"])) if "learner_steps" in metrics else planned  # a stopped run
    steps = f"{reached:,} steps" + (f" (of {planned:,} planned: the run stopped early)" if reached < planned else "")
    if seeds < full_seeds or reached < full_steps:
        lines += ["", f"With {seeds} seed(s) per condition and {steps} this is a smoke test of "
                  "the pipeline, not evidence either way: the claims need the full budget and seeds."]
    return lines


REACHED = 0.5
"""A learner "reaches" when its late held-out success is at least this (success over seeds is often bimodal:
some learners take off, the others stay near 0, and a mean hides which)."""


def outcome_lines(metrics, names, groups, key: str = "eval_success", baseline: str = "uniform") -> List[str]:
    """Per condition, for bimodal held-out success: how many learners reach (late success ≥ REACHED), Fisher's
    exact test against `baseline`'s count with the difference's 95 % CI and the excess detectable at 80 % power;
    and convergence, the mean over learners of the slope of `key` over the last fifth of the evaluations (per 1M
    learner steps, t 95 % CI): a CI above 0 says the end point is not a plateau."""
    if key not in metrics or "learner_steps" not in metrics:
        return []
    x = metrics[key]
    cols = np.flatnonzero(np.isfinite(x).any(axis=0))
    steps = np.asarray(metrics["learner_steps"], np.float64)
    steps = steps if steps.ndim == 1 else steps[0]
    if cols.size < 3:
        return []
    tail = cols[-max(3, cols.size // 5):]
    late = {n: late_means(x[groups[n]]) for n in names}
    lines = ["", f"Learners that reach (late held-out success ≥ {REACHED}; one value per learner), and convergence "
             f"(the slope of held-out success over the last {tail.size} evaluations, "
             f"{steps[tail[0]] / 1e6:.2f}M–{steps[tail[-1]] / 1e6:.2f}M steps, per 1M steps):", ""]
    for n in names:
        k, m = int((late[n] >= REACHED).sum()), int(np.isfinite(late[n]).sum())
        slope = S.slope_ci(S.learner_slopes(steps[tail], x[groups[n]][:, tail]))
        trend = ("still rising" if slope.valid and slope.low > 0 else "falling" if slope.valid and slope.high < 0
                 else "flat within its CI")
        vs = ""
        if baseline in late and n != baseline:
            kb, mb = int((late[baseline] >= REACHED).sum()), int(np.isfinite(late[baseline]).sum())
            f = S.fraction_difference(k, m, kb, mb)
            vs = (f"; against {baseline} ({kb}/{mb}) {f.estimate:+.2f}, 95 % CI {f.ci(2)}, Fisher's exact {S.format_p(f.p)}, "
                  f"detectable at 80 % power: +{f.detectable:.2f}")
        lines.append(f"- {n}: {k}/{m} reach{vs}; slope {slope.mean:+.3f} per 1M steps, 95 % CI "
                     f"[{slope.low:+.3f}, {slope.high:+.3f}] ({trend}).")
    return lines


def claim_line(text: str, a: str, b: str, va: np.ndarray, vb: np.ndarray, greater: bool) -> str:
    """One claim "a's learners > (or <) b's" from one late value per learner: the means, the difference a − b
    with its 95 % CI (Welch), the test, the smallest difference this n could detect at 80 % power, and the verdict:
    **held** (p < .05 in the claimed direction), **reversed** (p < .05 the other way), **not shown** (the CI says
    which differences the run excludes), or **untested** (fewer than 2 learners a side)."""
    from sra.analysis.stats import welch_difference
    d = welch_difference(va, vb, n_boot=0)
    head = (f"- {text}: {a} {d.mean_a:.3f} vs {b} {d.mean_b:.3f} (Welch t = {d.t:.2f}, p = {d.p:.3g}); "
            f"difference {d.estimate:+.3f}, 95 % CI [{d.low:+.3f}, {d.high:+.3f}], detectable at 80 % power: "
            f"{d.detectable:.3f}")
    if not d.valid:
        return f"- {text}: {a} {d.mean_a:.3f} vs {b} {d.mean_b:.3f} — **untested** (too few learners or no variance)."
    right = (d.estimate > 0) == greater
    if d.p < 0.05:
        return f"{head} — **{'held' if right else 'reversed'}**."
    bound = d.high if greater else -d.low  # the largest effect in the claimed direction the CI still allows
    return f"{head} — **not shown**: an advantage above {max(bound, 0.0):.3f} is excluded."


def gap_closed_lines(metrics, groups, key: str, floor: str, ceiling: str, conditions, n_boot: int = 4000,
                     seed: int = 0) -> List[str]:
    """How much of the gap between `floor` (uniform goals) and `ceiling` (the oracle) each condition closes, on each
    learner's late `key`: (mean_c − mean_floor) / (mean_ceiling − mean_floor), with a percentile bootstrap 95 % CI
    (learners resampled within each condition). Said plainly when there is no gap to close."""
    if key not in metrics or floor not in groups or ceiling not in groups:
        return []
    late = {n: late_means(metrics[key][groups[n]]) for n in (floor, ceiling, *conditions) if n in groups}
    late = {n: v[np.isfinite(v)] for n, v in late.items()}
    lo, hi = late[floor], late[ceiling]
    if lo.size < 2 or hi.size < 2:
        return []
    from sra.analysis.stats import welch_difference
    gap = welch_difference(hi, lo, n_boot=0)
    lines = [f"- The gap to close, {ceiling} − {floor} ({key}, late): {gap.estimate:+.3f}, 95 % CI "
             f"[{gap.low:+.3f}, {gap.high:+.3f}]."]
    if not (gap.valid and gap.low > 0):
        return lines + ["- The oracle does not beat uniform goals here, so there is no gap a curriculum could close "
                        "at this budget: the fraction closed is not defined."]
    rng = np.random.default_rng(seed)
    for name in conditions:
        if name not in late or late[name].size < 2:
            continue
        c = late[name]
        boot = []
        for _ in range(n_boot):
            bl, bh, bc = (rng.choice(x, x.size) for x in (lo, hi, c))
            den = bh.mean() - bl.mean()
            if den > 0:
                boot.append((bc.mean() - bl.mean()) / den)
        frac = (c.mean() - lo.mean()) / (hi.mean() - lo.mean())
        q = np.percentile(boot, [2.5, 97.5]) if boot else (np.nan, np.nan)
        lines.append(f"- {name} closes {frac:.2f} of it (bootstrap 95 % CI [{q[0]:.2f}, {q[1]:.2f}]; 0 = uniform, "
                     "1 = oracle).")
    return lines


def first_last(rows: np.ndarray):
    """Mean over learners of each learner's first and last finite value."""
    vals = [r[np.isfinite(r)] for r in rows if np.isfinite(r).any()]
    return np.nanmean([v[0] for v in vals]), np.nanmean([v[-1] for v in vals])


def figure_lines(figures) -> List[str]:
    return ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
