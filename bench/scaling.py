"""Wall-clock of training N learners at once (one jit(vmap) program) for a fixed number of updates.

Ideal: flat in N (the learner axis is batch). Reference: brax's PPO trains one learner at a time, so N
learners cost N x its time for the same updates (measured once, at N = 1, by brax_baseline). Plot:
`scaling.png`, wall-clock vs N (log x).
"""

from __future__ import annotations

import os
from typing import Dict, List, Optional, Sequence

from bench import common, train_throughput

LEARNERS = (1, 8, 64, 256, 1024)
QUICK_LEARNERS = (1, 2)  # = the quick train bench's, so no new compile


def run(quick: bool = False, learners: Optional[Sequence[int]] = None, with_brax: bool = True,
        out_dir: str = "bench") -> List[Dict]:
    config = train_throughput.bench_config(quick)
    updates = train_throughput.UPDATES
    brax_s = None
    if with_brax:
        from bench import brax_baseline
        brax_s = brax_baseline.throughput(config)["seconds_per_update"] * updates
    rows = []
    for n in learners or (QUICK_LEARNERS if quick else LEARNERS):
        t = train_throughput.measure(config, n)
        r = common.row(
            "scaling", learners=t["learners"], updates=updates, envs_per_learner=config.num_envs,
            rollout_length=config.rollout_length, wall_s=t["seconds"],
            wall_vs_one=None, brax_sequential_s=None if brax_s is None else brax_s * t["learners"],
            compile_s=t["compile_s"], peak_mib=t["peak_mib"])
        rows.append(r)
        print(f"scaling N={t['learners']}: {t['seconds']:.3f}s for {updates} updates"
              + ("" if brax_s is None else f" (brax sequential {r['brax_sequential_s']:.3f}s)"), flush=True)
    for r in rows:
        r["wall_vs_one"] = r["wall_s"] / rows[0]["wall_s"] if rows[0]["learners"] == 1 else None
    plot(rows, os.path.join(out_dir, "scaling.png"))
    return rows


def plot(rows: List[Dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["learners"] for r in rows]
    wall = [r["wall_s"] for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(n, wall, "o-", label="sra: N learners in one program")
    ax.axhline(wall[0], color="gray", ls="--", label="ideal (flat)")
    if rows[0]["brax_sequential_s"] is not None:
        ax.plot(n, [r["brax_sequential_s"] for r in rows], "s:", label="brax PPO, N runs one after another")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("learners N (x %d envs)" % rows[0]["envs_per_learner"])
    ax.set_ylabel("wall-clock for %d updates (s)" % rows[0]["updates"])
    ax.set_title(f"{rows[0]['device']} ({rows[0]['platform']}, jax {rows[0]['jax']})", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
