"""SAGG-RIAC vs uniform goals vs fixed targets vs McSAGG with motor primitives on the quadruped (Baranes & Oudeyer
2013's locomotion experiment; `walker_primitives`).

The conditions, the batched program and the per-chunk hook are those of `sweeps.sagg_reacher` (`sra.analysis.goals`) (`Config.goals='switch'`,
traced `Hyper.goal_sampler` and `Hyper.maturation`: the study compiles once); only the env, the held-out goals and
the 2-D figures differ. One decision is one 1-s primitive (24 oscillator parameters) from the rest posture, and its
outcome is (forward displacement d m, heading change Δψ rad) in the box [−2, 2] × [−π, π], of which the reachable
ellipse (semi-axes 1 m, 2 rad) covers π·1·2 / (4·2π) = 25%. McSAGG's clock opens the hips' command range before the
knees' (the metrics' `range_proximal` / `range_distal` are hips / knees here).

    python train.py --sweep sagg_walker --updates-per-chunk 5      # 4 conditions x 10 seeds, 2M attempts each (GPU)
    python train.py --sweep sagg_walker --seed 0 --steps 256 --preset tiny --updates-per-chunk 1   # a CPU smoke run

Sizes: preset 'fast' (256 envs x 80-decision rollouts: 20,480 attempts per update and learner). An episode is
one decision, so the rollout length does nothing for credit assignment and only sets the sequential depth
(80 x 100 physics steps per update); many envs per learner is what keeps a GPU busy (40 learners x 256 envs =
10,240 walkers in parallel). `--updates-per-chunk 5` gives 20 held-out evaluations over the 100 updates instead
of the preset's 5 (the hook runs once per chunk). 256 tree leaves tile the goal plane into cells of ~0.25 m x
0.4 rad; with g_max 100 and ~20K attempts per update the tree should fill within the first updates.
Cost (measured on 2 shared CPU cores, jax 0.10.2): the smoke run above (4 learners x 2 updates of 4 envs x 32
primitives) takes 77 s wall, 40 s of it compiling the chunk, 1.6 GB RSS; 22 s when JAX's persistent compilation
cache (JAX_COMPILATION_CACHE_DIR) already holds the programs. The study itself is GPU work: 40 learners x 2M
primitives x 100 physics steps = 8e9 MJX steps (days on this CPU at ~200 primitives/s). Its GPU time is NOT
measured: at 5-20M walker physics steps/s (a guess for one H100/H200 at 10K envs; `python -m bench --only
walker` measures the joint-action walker, whose decisions/s x 5 substeps is the physics rate) it is ~7-27 min
plus compile; `--resume RUN_DIR` continues an interrupted run.

Held-out goals (`held_out_goals`): 32 fixed points inside the reachable ellipse, a polar grid in its normalised
coordinates (radii 0.2, 0.4, 0.6, 0.8 of the ellipse × 8 directions at 22.5° + k·45°), so none lies on the axes
where the 4 fixed targets (half the reach forward, back, left, right) sit: each is ≥ 0.25 from every fixed target.
The ellipse is an upper estimate of what one period reaches (see `WalkerPrimitivesConfig.reach_displacement`),
so the outer ring may be partly out of reach. The evaluation runs the deterministic policy for one primitive
from rest at each goal (the body as it is at that age: McSAGG with its current joint ranges); `eval_error` is
|goal − outcome|, and `eval_closest` is min(|goal|, eval_error) (the closest point of a 1-decision episode is its
start or its end), so the report leaves it out. Standing still scores |goal|: 0.772 on average over the set.

`analyse(run_dir)` writes REPORT.md (late values per condition, Welch t-tests, and whether anything was learnt at
all) and the figures:
  fig_reachable.png  fraction of sampled goals inside the ellipse over training (uniform: 0.25)
  fig_eval_error.png outcome error on the held-out goals vs learner steps, and the training competence
  fig_mcsagg.png     McSAGG vs SAGG: error, ψ and the hip / knee command ranges
  fig_regions.png    SAGG-RIAC's and McSAGG's region splits in the (d, Δψ) plane at four times, with the ellipse,
                     the fixed targets and the held-out goals
  fig_maps.png       leaf interest and mean competence over the goal plane (SAGG-RIAC, uniform's observer tree,
                     McSAGG)

    python -m sweeps.sagg_walker RUN_DIR    # rerun the analysis
"""

from __future__ import annotations

import os
import sys
from typing import List, Optional

import numpy as np

from sra.analysis import goals as GA
FULL_STEPS = 2_000_000
"""Shorter runs (or fewer than 10 seeds per condition) are reported as smoke tests."""
RADII = (0.2, 0.4, 0.6, 0.8)
DIRECTIONS = 8
NUM_TEST_GOALS = len(RADII) * DIRECTIONS


def env_config(config):
    """The walker's env config (goal box, reach ellipse) of a `Config`, without building the MJX model."""
    from sra import envs
    return envs.make_config(config.env, config.env_preset, **config.env_kwargs())


def held_out_goals(walker_config) -> np.ndarray:
    """[32, 2] held-out (d, Δψ) goals: a polar grid in the reachable ellipse's normalised coordinates (radii
    RADII, directions (2k + 1)·π/8), off the axes where the fixed targets lie."""
    semi = np.asarray([walker_config.reach_displacement, walker_config.reach_heading], np.float64)
    angle = (2 * np.arange(DIRECTIONS) + 1) * np.pi / DIRECTIONS  # (2k + 1) π / 8
    rho, theta = np.meshgrid(np.asarray(RADII), angle, indexing="ij")
    unit = np.stack([np.cos(theta), np.sin(theta)], -1) * rho[..., None]
    return (unit.reshape(-1, 2) * semi).astype(np.float32)


def eval_goal_set(config) -> np.ndarray:
    return held_out_goals(env_config(config))


def on_chunk(config, learners_table, run_dir: Optional[str]):
    """The per-chunk hook for `sra.sweep.run`: evaluation on the held-out goals, tree snapshots."""
    return GA.evaluation_hook(config, learners_table, run_dir, eval_goal_set(config))


# ---------------------------------------------------------------------------------------------- analysis
def _goal_plane(ax, wc, lower, upper, targets=None, test_goals=None, ellipse_color="k") -> None:
    """The goal plane's frame: limits, the reachable ellipse, and optionally the fixed targets and held-out goals."""
    from matplotlib.patches import Ellipse
    ax.add_patch(Ellipse((0, 0), 2 * wc.reach_displacement, 2 * wc.reach_heading, fill=False, ls="--",
                         color=ellipse_color, lw=1))
    if targets is not None:
        ax.plot(targets[:, 0], targets[:, 1], "x", color="C3", ms=5, label="fixed targets")
    if test_goals is not None:
        ax.plot(test_goals[:, 0], test_goals[:, 1], ".", color="C2", ms=3, label="held-out goals")
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_aspect("equal")
    ax.set_xlabel("forward displacement d (m)")
    ax.set_ylabel("heading change Δψ (rad)")


def analyse(run_dir: str) -> str:
    """Figures and REPORT.md for a sagg_walker run directory; returns the report's path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sra import envs
    from sra.config import Config

    spec, metrics, snaps = GA.load_goal_run(run_dir)
    names, groups = GA.by_condition(spec, metrics)
    x = np.asarray(metrics["learner_steps"], np.float64)
    config = Config.from_json(spec["config"])
    env = envs.make(config.env, config.env_preset, **config.env_kwargs())
    wc = env.config
    lower, upper = np.asarray(wc.goal_lower, float), np.asarray(wc.goal_upper, float)
    chance = uniform_reachable_fraction(env)
    figures: List[str] = []
    save = GA.saver(run_dir, figures)
    GA.training_figures(save, x, metrics, groups, names, chance, "held-out error |goal − outcome|",
                        joints=("hips", "knees"))

    if snaps:
        targets = env.fixed_targets()
        rows = [n for n in ("SAGG-RIAC", "McSAGG") if n in groups and groups[n].any()]
        times = GA.snapshot_times(snaps)
        fig, axs = plt.subplots(max(1, len(rows)), len(times), figsize=(3.8 * len(times), 4.6 * max(1, len(rows))),
                                squeeze=False)
        for row, name in enumerate(rows):
            i = int(np.flatnonzero(groups[name])[0])
            for col, snap in enumerate(times):
                ax = axs[row, col]
                leaf = snap["is_leaf"][i]
                GA.draw_leaves(ax, snap["bounds"][i], leaf)
                _goal_plane(ax, wc, lower, upper, targets, snap["test_goals"])
                ax.set_title(f"{name} learner {i}: {int(snap['learner_steps']):,} steps, {int(leaf.sum())} leaves",
                             fontsize=8)
        axs[0, -1].legend(fontsize=6, loc="upper right")
        fig.suptitle("SAGG region splits in the goal plane; dashed: the reachable ellipse "
                     f"({wc.reach_displacement:g} m, {wc.reach_heading:g} rad)")
        save(fig, "fig_regions.png")

        last = snaps[-1]
        show = [n for n in ("SAGG-RIAC", "uniform", "McSAGG") if n in groups and groups[n].any()]
        fig, axs = plt.subplots(max(1, len(show)), 2, figsize=(10, 4.2 * max(1, len(show))), squeeze=False)
        for row, name in enumerate(show):
            i = int(np.flatnonzero(groups[name])[0])
            for col, (key, cmap) in enumerate((("interest", "viridis"), ("mean_competence", "magma"))):
                img = GA.leaf_slice(last, i, (0, 1), None, None, last[key][i], lower=lower, upper=upper)
                ax = axs[row, col]
                im = ax.imshow(img, origin="lower", extent=(lower[0], upper[0], lower[1], upper[1]), cmap=cmap)
                _goal_plane(ax, wc, lower, upper, ellipse_color="w")
                ax.set_title(f"{name} learner {i}: {key.replace('_', ' ')}", fontsize=8)
                fig.colorbar(im, ax=ax, shrink=0.8)
        fig.suptitle(f"leaf interest and competence after {int(last['learner_steps']):,} steps (the uniform "
                     "learner's tree only observes its outcomes)")
        save(fig, "fig_maps.png")

    path = os.path.join(run_dir, "REPORT.md")
    with open(path, "w") as f:
        f.write(render_report(spec, metrics, snaps, names, groups, env, chance, figures))
    return path


def uniform_reachable_fraction(env) -> float:
    """Fraction of the goal box inside `env.reachable` (Monte Carlo; π·1·2 / (4·2π) = 0.25 with the defaults)."""
    return GA.uniform_reachable_fraction(env.goal_lower.astype(float), env.goal_upper.astype(float),
                                         inside=lambda p: np.asarray(env.reachable(p.astype(np.float32))))


LEARNT = 0.1
"""A condition has learnt to reach when its late held-out error is at least this fraction below standing still's."""


def learning_lines(metrics, names, groups, snaps, standing: float, radius: float) -> List[str]:
    """Per condition: late held-out error relative to standing still, and the held-out goals reached within the
    success radius at the last snapshot; then whether the reaching claims can mean anything."""
    lines, gains = [], []
    for name in names:
        if "eval_error" not in metrics:
            break
        late = GA.late_means(metrics["eval_error"][groups[name]])
        gain = 1.0 - np.nanmean(late) / standing
        gains.append(gain)
        reached = (f"; held-out goals within {radius:g} of their outcome at {int(snaps[-1]['learner_steps']):,} "
                   f"steps: {np.mean(snaps[-1]['eval_error'][groups[name]] <= radius):.3f}") if snaps else ""
        lines.append(f"- {name}: late held-out error {np.nanmean(late):.3f} = {100 * gain:.1f}% below standing "
                     f"still{reached}.")
    if gains and np.nanmax(gains) < LEARNT:
        lines.append(f"- No condition's policy reaches the held-out goals even {100 * LEARNT:.0f}% better than standing "
                     "still: it has not learnt to walk to goals yet, so the reaching comparisons (b) and (c) say "
                     "nothing about exploration; only (a), where the sampler puts its goals, is informative.")
    return lines


def render_report(spec, metrics, snaps, names, groups, env, chance, figures) -> str:
    wc = env.config
    steps = int(np.asarray(metrics["learner_steps"])[-1])
    cfg = spec["config"]
    test_goals = snaps[-1]["test_goals"] if snaps else held_out_goals(wc)
    standing = float(np.mean(np.linalg.norm(test_goals, axis=-1)))
    lines = [f"# SAGG-RIAC with motor primitives on the quadruped ({NAME})", "",
             f"{len(metrics['seed'])} learners, {steps:,} learner steps (1-s primitives, one attempt each) per "
             f"learner ({cfg['num_envs']} envs x {cfg['rollout_length']}-decision rollouts); goal box "
             f"[{wc.goal_lower[0]:g}, {wc.goal_upper[0]:g}] m x [{wc.goal_lower[1]:.3g}, {wc.goal_upper[1]:.3g}] rad "
             f"(d, Δψ), reachable ellipse of semi-axes "
             f"({wc.reach_displacement:g} m, {wc.reach_heading:g} rad); a uniform goal lands inside it with probability "
             f"{chance:.3f}. Held-out error: |goal − outcome| of one primitive from rest at "
             f"{len(test_goals)} fixed goals inside the ellipse; standing still scores {standing:.3f}.", ""]
    lines += GA.results_lines(
        spec, metrics, names, groups, full_steps=FULL_STEPS, columns=GA.TABLE_COLUMNS[:3],
        eval_line=lambda first, last: (
            f"- Held-out outcome error, all learners: first evaluation {first:.3f}, last {last:.3f} (standing "
            f"still: {standing:.3f}; success radius {wc.success_radius:g})."),
        extra=learning_lines(metrics, names, groups, snaps, standing, wc.success_radius))
    lines += GA.figure_lines(figures)
    return "\n".join(lines) + "\n"


from sra.study import Study, register  # noqa: E402  (after the functions the record names)

STUDY = register(Study(
    name="sagg_walker",
    description="SAGG-RIAC vs uniform goals vs fixed targets vs McSAGG with motor primitives on the quadruped, x "
                "seeds",
    preset="fast",     # 256 envs x 80-decision rollouts (one attempt per decision)
    steps=2_000_000,   # attempts per learner: 98 updates, rounded up to whole chunks
    seeds=10,
    config={"env": "walker_primitives", "goals": "switch", "maturation": True, "goal_max_leaves": 256},
    conditions=GA.sagg_learners,
    on_chunk=on_chunk,
    analyse=analyse,
    module="sweeps.sagg_walker",
))
NAME = STUDY.name


if __name__ == "__main__":
    print(analyse(sys.argv[1]))
