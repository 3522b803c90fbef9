"""Studies, one file each: every module builds an `sra.study.Study` record and registers it (see sra/study.py and
ARCHITECTURE.md). Importing this package registers them all; an installed sra finds them through the `sra.studies`
entry points of pyproject.toml instead."""

from sweeps import (  # noqa: F401  (each registers its study)
    critical_period, fidelity, plasticity, point_mass_goals, sagg_reacher, sagg_walker, walker_critical_period)
