"""A tiny study on the point mass (ARCHITECTURE.md, "Add a study"): SAGG-RIAC vs uniform goals, x seeds, one
program. It runs in about a minute on a CPU and reports, per condition, the fraction of self-generated goals the
mass can reach and the competence of its attempts, with Welch tests on one value per learner.

    python train.py --sweep point_mass_goals                 # 2 conditions x 4 seeds, 40,960 steps each
    python -m sweeps.point_mass_goals RUN_DIR                # rerun the analysis
"""

from __future__ import annotations

import os
import sys

import numpy as np

from sra.analysis import goals as GA
from sra.study import Study, register

CONDITIONS = (
    {"name": "SAGG-RIAC", "goal_sampler": 0.0},
    {"name": "uniform", "goal_sampler": 1.0},
)


def learners(base, seeds, config=None, options=None):
    from sra import sweep
    return sweep.from_conditions(base.replace(penalty=np.float32(0.0)), seeds, [dict(c) for c in CONDITIONS])


def analyse(run_dir: str) -> str:
    spec, metrics, _ = GA.load_goal_run(run_dir)
    names, groups = GA.by_condition(spec, metrics)
    lines = [f"# SAGG-RIAC vs uniform goals on the point mass ({STUDY.name})", "",
             "| condition | learners | goals within reach (late) | competence (late) |", "|---|---|---|---|"]
    late = GA.late_values(metrics, names, groups, ["goal_reachable_frac", "competence"])
    for name in names:
        cells = [f"{np.nanmean(late[(name, k)]):.3f} ± {np.nanstd(late[(name, k)]):.3f}"
                 for k in ("goal_reachable_frac", "competence")]
        lines.append(f"| {name} | {int(groups[name].sum())} | " + " | ".join(cells) + " |")
    t, p = GA.welch_t(late[("SAGG-RIAC", "goal_reachable_frac")], late[("uniform", "goal_reachable_frac")])
    lines += ["", f"SAGG-RIAC vs uniform, goals within reach: Welch t = {t:.2f}, p = {p:.3g} (one value per learner).",
              "A smoke-sized study: it shows the pipeline, not a result."]
    path = os.path.join(run_dir, "REPORT.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


STUDY = register(Study(
    name="point_mass_goals",
    description="SAGG-RIAC vs uniform goals on the point mass, x seeds (a tiny study: about a minute on a CPU)",
    preset="tiny",
    steps=40_960,
    seeds=4,
    config={"env": "point_mass", "goals": "switch", "goal_max_leaves": 16},
    conditions=learners,
    analyse=analyse,
    module="sweeps.point_mass_goals",
))


if __name__ == "__main__":
    print(analyse(sys.argv[1]))
