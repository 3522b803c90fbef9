"""SAGG-RIAC, R-IAC, McSAGG and ALP-GMM against uniform goals, the oracle and fixed targets on the goal-conditioned
arm (Baranes & Oudeyer 2013; Portelas et al. 2019), one batched program.

Seven conditions × seeds: the sampler is a traced choice (`Config.goals='switch'` over `SAMPLERS`; each learner's
`Hyper.goal_sampler` picks SAGG-RIAC, uniform over the whole goal box, the sequential task's four fixed targets,
R-IAC's region rule, the oracle — uniform over the box's reachable part — or ALP-GMM; under vmap every learner
pays for all six samplers, which costs little next to the physics) and the maturational clock runs for everyone with
`Hyper.maturation` = 1 only for McSAGG, so the whole study compiles once. The learner is the one that learns to
reach (brax's conventions, tanh actions, 256-decision rollouts; results/goal_reacher_diagnosis).

    python train.py --sweep sagg_reacher                       # 7 conditions x 10 seeds, 5M steps each (GPU)
    python train.py --sweep sagg_reacher --seeds 1 --steps 512 --preset tiny --env-set episode_length=8   # smoke

Besides the per-update metrics, after every chunk `on_chunk` (a) evaluates the deterministic policy on 64 fixed
held-out goals, uniform over the reachable part of the box, of their own seed (`GoalTask.held_out_goals`):
`eval_success` (closest distance within the touch radius), `eval_time_near` (fraction of decisions within it),
`eval_error` (final distance), `eval_closest` — with the body as it is at that age (McSAGG: its current joint
ranges) — and (b) at about eight points of training saves every learner's SAGG tree under snapshots/ (for the
other samplers' learners an observer tree of their outcomes). `analyse(run_dir)` writes the figures and REPORT.md
(late values per condition; each claim as a learner-level difference with its 95 % CI and the detectable
difference; the share of the uniform-to-oracle gap each curriculum closes):
  fig_reachable.png    fraction of sampled goals within reach over training
  fig_eval_success.png held-out success over steps per condition, and every learner's late value as a point
  fig_eval_error.png   reaching error on the held-out goals vs learner steps
  fig_mcsagg.png       McSAGG vs SAGG: error, competence, ψ and the joint ranges
  fig_regions.png      a SAGG learner's region splits at several times, leaf boxes projected on x–y and x–z
  fig_maps.png         interest and competence of the leaves, slices through the shoulder (y = 0) and z = −8

    python -m sweeps.sagg_reacher RUN_DIR    # rerun the analysis

The study-independent pieces (the evaluation hook, the training figures, the results table and claims, the leaf
drawing and slicing helpers) live in `sra.analysis.goals`, shared with `sweeps.sagg_walker`.
"""

from __future__ import annotations

import os
import sys
from typing import List, Optional

import numpy as np

from sra.analysis import goals as GA

NUM_TEST_GOALS = 64
SAMPLERS = ("sagg", "uniform", "fixed", "riac", "reachable", "alpgmm")
"""`Config.switch_samplers` of the study; `Hyper.goal_sampler` indexes it."""
CONDITIONS = (
    {"name": "SAGG-RIAC", "goal_sampler": 0.0, "maturation": 0.0},
    {"name": "R-IAC", "goal_sampler": 3.0, "maturation": 0.0},
    {"name": "McSAGG", "goal_sampler": 0.0, "maturation": 1.0},
    {"name": "uniform", "goal_sampler": 1.0, "maturation": 0.0},
    {"name": "oracle", "goal_sampler": 4.0, "maturation": 0.0},
    {"name": "fixed targets", "goal_sampler": 2.0, "maturation": 0.0},
    {"name": "ALP-GMM", "goal_sampler": 5.0, "maturation": 0.0},
)
"""SAGG-RIAC, R-IAC (its region rule: every node selectable, fed the same competences), McSAGG, uniform goals over
the whole box, uniform goals over its reachable part (the oracle: what a perfect curriculum of where to aim could
at most add), the sequential task's four fixed targets, and ALP-GMM (Portelas et al. 2019: a Gaussian mixture
over (goal, absolute learning progress), `sra.goals.alpgmm`; runs made before it was added have six conditions)."""
CLAIMS = (
    ("(a) SAGG-RIAC samples more goals within reach than uniform goals", "SAGG-RIAC", "uniform",
     "goal_reachable_frac", True),
    ("(b) SAGG-RIAC reaches more held-out goals than uniform goals", "SAGG-RIAC", "uniform", "eval_success", True),
    ("(b') R-IAC reaches more held-out goals than uniform goals", "R-IAC", "uniform", "eval_success", True),
    ("(b'') the oracle reaches more held-out goals than uniform goals (is there a gap to close?)", "oracle",
     "uniform", "eval_success", True),
    ("(c) McSAGG reaches more held-out goals than SAGG-RIAC", "McSAGG", "SAGG-RIAC", "eval_success", True),
    ("(d) SAGG-RIAC reaches more held-out goals than the fixed targets", "SAGG-RIAC", "fixed targets",
     "eval_success", True),
    ("(e) ALP-GMM reaches more held-out goals than uniform goals", "ALP-GMM", "uniform", "eval_success", True),
    ("(e') ALP-GMM reaches more held-out goals than SAGG-RIAC", "ALP-GMM", "SAGG-RIAC", "eval_success", True),
)


ANALYSED = ("goal_reachable_frac", "competence", "eval_error", "eval_closest", "eval_success", "goal_leaves", "psi",
            "range_proximal", "range_distal")
"""The per-update columns of metrics.npz the analysis reads (the others: PPO's diagnostics and the loop's counters)."""


def slim(run_dir: str) -> int:
    """Shrink a run directory to what its analysis reads (metrics.npz's ANALYSED columns, the trees of each
    condition's first learner), as the committed results keep it; the report and figures re-made from it are the
    same. Returns the bytes of metrics.npz and the snapshots afterwards."""
    return GA.slim_metrics(run_dir, ANALYSED) + GA.slim_snapshots(run_dir, GA.first_of_each_condition(run_dir))


def learners(base, seeds, config=None, options=None):
    return GA.sagg_learners(base, seeds, config, options, conditions=CONDITIONS)


def eval_goal_set(config) -> np.ndarray:
    """The 64 held-out goals: uniform over the reachable part of the goal box, of their own seed
    (`GoalTask.held_out_goals`)."""
    from sra import envs
    return envs.spec(config).env.held_out_goals(NUM_TEST_GOALS)


def on_chunk(config, learners_table, run_dir: Optional[str]):
    """The per-chunk hook for `sra.sweep.run`: evaluation on the held-out goals, tree snapshots."""
    return GA.evaluation_hook(config, learners_table, run_dir, eval_goal_set(config))


def analyse(run_dir: str) -> str:
    """Figures and REPORT.md for a sagg_reacher run directory; returns the report's path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    spec, metrics, snaps = GA.load_goal_run(run_dir)
    names, groups = GA.by_condition(spec, metrics)
    x = np.asarray(metrics["learner_steps"], np.float64)
    env_cfg = dict(spec["config"].get("env_overrides", []))
    lower = np.asarray(env_cfg.get("goal_lower", (-16.0, -16.0, -20.0)), float)
    upper = np.asarray(env_cfg.get("goal_upper", (16.0, 16.0, 4.0)), float)
    reach = 13.02
    figures: List[str] = []
    save = GA.saver(run_dir, figures)
    GA.training_figures(save, x, metrics, groups, names, GA.uniform_reachable_fraction(lower, upper, reach),
                      "final distance to held-out goal")

    if snaps:
        sagg = np.flatnonzero(groups.get("SAGG-RIAC", np.zeros_like(metrics["condition"], bool)))
        i = int(sagg[0]) if sagg.size else 0
        times = GA.snapshot_times(snaps)
        fig, axs = plt.subplots(2, len(times), figsize=(3.6 * len(times), 7), squeeze=False)
        for col, snap in enumerate(times):
            bounds, leaf = snap["bounds"][i], snap["is_leaf"][i]
            for row, (a, b, label) in enumerate(((0, 1, "x–y"), (0, 2, "x–z"))):
                ax = axs[row, col]
                GA.draw_leaves(ax, bounds, leaf, a, b)
                ax.add_patch(Circle((0, 0), reach, fill=False, ls="--", color="k", lw=1))
                ax.set_xlim(lower[a], upper[a])
                ax.set_ylim(lower[b], upper[b])
                ax.set_aspect("equal")
                ax.set_title(f"{label}, {int(snap['learner_steps']):,} steps, {int(leaf.sum())} leaves", fontsize=8)
        fig.suptitle(f"region splits of {names[int(metrics['condition'][i])]} learner {i} (seed "
                     f"{int(metrics['seed'][i])}); dashed: reach {reach}")
        save(fig, "fig_regions.png")

        last = snaps[-1]
        show = [n for n in ("SAGG-RIAC", "uniform") if n in groups and groups[n].any()]
        fig, axs = plt.subplots(len(show) or 1, 4, figsize=(16, 3.8 * max(1, len(show))), squeeze=False)
        for row, name in enumerate(show):
            i = int(np.flatnonzero(groups[name])[0])
            for col, (key, (a, b, fixed, value), cmap) in enumerate((
                    ("interest", (0, 2, 1, 0.0), "viridis"), ("interest", (0, 1, 2, -8.0), "viridis"),
                    ("mean_competence", (0, 2, 1, 0.0), "magma"), ("mean_competence", (0, 1, 2, -8.0), "magma"))):
                img = GA.leaf_slice(last, i, (a, b), fixed, value, last[key][i], lower=lower, upper=upper)
                ax = axs[row, col]
                im = ax.imshow(img, origin="lower", extent=(lower[a], upper[a], lower[b], upper[b]), cmap=cmap)
                ax.add_patch(Circle((0, 0), reach if fixed == 1 else np.sqrt(max(reach**2 - 64, 0)), fill=False,
                                    ls="--", color="w", lw=1))
                ax.set_title(f"{name}: {key.replace('_', ' ')}, {'xyz'[fixed]} = {value:g}", fontsize=8)
                fig.colorbar(im, ax=ax, shrink=0.8)
        fig.suptitle(f"leaf interest and competence after {int(last['learner_steps']):,} steps (the uniform "
                     "learner's tree only observes its outcomes)")
        save(fig, "fig_maps.png")

    path = os.path.join(run_dir, "REPORT.md")
    with open(path, "w") as f:
        f.write(render_report(spec, metrics, snaps, names, groups, lower, upper, reach, figures))
    return path


def render_report(spec, metrics, snaps, names, groups, lower, upper, reach, figures) -> str:
    steps = int(np.asarray(metrics["learner_steps"])[-1])
    cfg = spec["config"]
    lines = [f"# SAGG-RIAC on the goal-conditioned arm ({NAME})", "",
             f"{len(metrics['seed'])} learners, {steps:,} learner steps each ({cfg['num_envs']} envs x "
             f"{cfg['rollout_length']}-decision rollouts), goal box {lower.tolist()} – {upper.tolist()}, reach {reach}; "
             f"a uniform goal lands within reach with probability {GA.uniform_reachable_fraction(lower, upper, reach):.3f}."]
    gap = GA.gap_closed_lines(metrics, groups, "eval_success", "uniform", "oracle", ("SAGG-RIAC", "R-IAC", "McSAGG"))
    lines += GA.results_lines(
        spec, metrics, names, groups, full_steps=STUDY.steps, claims=CLAIMS, extra=gap,
        eval_line=lambda first, last: (
            f"- Held-out reaching error, all learners: first evaluation {first:.2f}, last {last:.2f} (the held-out "
            "goals are within reach; an arm that learnt to reach free goals drives this towards the touch radius)."))
    lines += GA.figure_lines(figures)
    return "\n".join(lines) + "\n"


from sra.study import Study, register  # noqa: E402  (after the functions the record names)

STUDY = register(Study(
    name="sagg_reacher",
    description="SAGG-RIAC, R-IAC, McSAGG, ALP-GMM vs uniform goals, the oracle (uniform within reach) and fixed targets on "
                "the goal-conditioned arm, x seeds",
    # The learner that learns to reach (results/goal_reacher_diagnosis): brax's conventions (tanh actions), 20 envs x
    # 256-decision rollouts; 5M steps: at 3M its held-out success is 0.59-0.84 and still rising.
    preset="brax",
    steps=5_000_000,
    seeds=10,
    # 256 leaves: at ~50 attempts per update a 64-leaf tree is full after ~450K steps (measured, CPU).
    config={"env": "goal_reacher", "goals": "switch", "switch_samplers": SAMPLERS, "maturation": True,
            "goal_max_leaves": 256, "rollout_length": 256},
    conditions=learners,
    on_chunk=on_chunk,
    analyse=analyse,
    module="sweeps.sagg_reacher",
))
NAME = STUDY.name


if __name__ == "__main__":
    print(analyse(sys.argv[1]))
