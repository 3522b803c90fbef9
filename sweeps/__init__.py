"""Studies, one file each. A study is a module with `NAME`, `DESCRIPTION`, `DEFAULTS` and either `axes(...)` (a
product grid of Hyper axes) or `learners(base, seeds)` (its own conditions); optionally `on_chunk(config, learners,
run_dir)` (a hook run after every chunk) and `analyse(run_dir)` (its report)."""

from sweeps import critical_period, fidelity, sagg_reacher, sagg_walker

SWEEPS = {m.NAME: m for m in (critical_period, fidelity, sagg_reacher, sagg_walker)}
