"""Goal babbling's actions per second (issue 15): each `sra.babbling` strategy on explauto's 50-joint arm
(`high_dim_high_s_range`) at 1 and 1024 seeds as one program, and the memory search's cost as the memory grows.

`strategies` rows: actions/s over all seeds (compile excluded, one open-loop evaluation at the end included);
memory capacity = the run's actions. `memory` rows: `goal` at 64 seeds, 500 actions, memory capacities 1K..64K
(the search scans every slot, filled or not, so this is its cost at that memory size): seconds per action should
grow linearly with the capacity (a vectorised O(C) scan), never quadratically. explauto's own actions/s on the
same arm are in results/explauto_compare/ (one CPU process, seeds one after another).
"""

from __future__ import annotations

import time
from typing import Dict, List

import jax

from bench import common
from sra import babbling as B

STRATEGIES = ("motor", "goal", "sagg", "mcsagg", "sagg_riac")


def _measure(env, name, seeds, actions, capacity=None):
    ev = B.inverse_error(env, env.sample_reachable(jax.random.PRNGKey(12345), 100))
    prog = B.study_program(env, [name], ev, actions, actions, capacity=capacity, record_goals=False)
    keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in range(seeds)])
    compiled, compile_s = common.compile_aot(prog, keys)
    jax.block_until_ready(compiled(keys))  # warm-up
    t = time.perf_counter()
    jax.block_until_ready(compiled(keys))
    run_s = time.perf_counter() - t
    return compile_s, run_s


def run(quick: bool = False) -> List[Dict]:
    env = B.make_arm("high_dim_high_s_range")
    rows = []
    sizes = ((1, 200), (8, 200)) if quick else ((1, 2000), (1024, 200))
    cpu = jax.devices()[0].platform == "cpu"
    for name in STRATEGIES:
        for seeds, actions in sizes:
            if cpu and name == "sagg_riac" and seeds > 64:
                # one 51 x 51 local fit per action per seed; at many seeds the program stalled on the 2-core CPU
                # (0 % CPU, XLA's threads all waiting: see BENCHMARKS.md); 64 seeds stand in (1024 is a GPU row)
                seeds = 64
            compile_s, run_s = _measure(env, name, seeds, actions)
            r = common.row("babbling", variant=name, learners=seeds, actions=actions, compile_s=compile_s,
                           run_s=run_s, actions_per_s=seeds * actions / run_s,
                           us_per_action_per_seed=1e6 * run_s / (seeds * actions))
            print(f"babbling {name} x{seeds}: {r['actions_per_s']:.0f} actions/s", flush=True)
            rows.append(r)
    for cap in ((1024, 4096) if quick else (1024, 4096, 16384, 65536)):
        seeds, actions = (8, 100) if quick else (64, 500)
        compile_s, run_s = _measure(env, "goal", seeds, actions, capacity=cap)
        rows.append(common.row("babbling_memory", variant="goal", learners=seeds, batch=cap, actions=actions,
                               run_s=run_s, us_per_action_per_seed=1e6 * run_s / (seeds * actions)))
        print(f"babbling memory {cap}: {rows[-1]['us_per_action_per_seed']:.1f} us/action/seed", flush=True)
    return rows
