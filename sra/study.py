"""Studies, declared: a `Study` record and a registry.

A study is one file under `sweeps/` that builds a `Study` and registers it:

    STUDY = register(Study(name="critical_period", description="...", preset="mlagents", steps=6_000_000, seeds=5,
                           grid={"onset": (0, 4e5, 8e5, 2e6), "entropy_coef": (0.0, 5e-3)},
                           analyse=sra.analysis.analyse))

Its learners are either a product `grid` over traced fields (any `Hyper` field, or `env.<field>` for a traced env
field; `python train.py --sweep NAME --grid FIELD=VALUES` replaces an axis) × seeds, or what its `conditions`
function builds (`conditions(base, seeds, config, options) -> sra.sweep.Learners`, for studies whose conditions
are not a product, e.g. samplers or hypotheses). `config` fixes the static `Config` fields the study compares
(its env, its samplers: flags cannot change them); `hyper` sets traced fields of its base learner (e.g.
`{"penalty": 1e-3}`: a flag given to the run still wins, an axis of the grid over both); `options` names
study-specific `--option KEY=VALUE`s;
`on_chunk(config, learners, run_dir)` gives a per-chunk hook (an evaluation between chunks); `analyse(run_dir)`
writes its report.

The package never imports the studies: `train.py` imports `sweeps` (which registers them), and an installed sra
(`sra-train`) loads every entry point of the group `sra.studies` (pyproject.toml declares the package `sweeps`,
whose import registers all of them; another package can add its own entry point).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple

from sra.errors import check_known

ENTRY_POINT_GROUP = "sra.studies"


@dataclasses.dataclass(frozen=True)
class Study:
    name: str
    description: str
    preset: str = "mlagents"
    """The learner preset a run of the study uses unless `--preset` says otherwise."""
    steps: int = 6_000_000
    """Learner steps per learner unless `--steps` (or a learner preset's budget, when `--preset` is given)."""
    seeds: int = 5
    """Seeds per condition unless `--seeds`."""
    hyper: Mapping[str, float] = dataclasses.field(default_factory=dict)
    """Traced fields of the base learner the study fixes (any `Hyper` field: value), unless a flag says otherwise
    (a flag the run was given wins; an axis of `grid` wins over both)."""
    config: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """Static Config fields the study fixes (its env, its goal samplers)."""
    grid: Mapping[str, Sequence[float]] = dataclasses.field(default_factory=dict)
    """A product grid over traced fields: Hyper field (or `env.<field>`) -> values."""
    conditions: Optional[Callable] = None
    """conditions(base, seeds, config, options) -> Learners, instead of a grid."""
    options: Mapping[str, str] = dataclasses.field(default_factory=dict)
    """Study-specific options (`--option KEY=VALUE`): key -> help."""
    on_chunk: Optional[Callable] = None
    analyse: Optional[Callable] = None
    module: str = ""
    """Where the study is defined (`python -m MODULE RUN_DIR` reruns its analysis)."""

    def __post_init__(self):
        if (self.conditions is None) == (not self.grid):
            raise ValueError(f"study {self.name!r} needs exactly one of `grid` (a product over traced fields) and "
                             "`conditions` (a function building its learner table)")

    def learners(self, base, seeds: Sequence[int], config, grid: Optional[Mapping[str, Sequence[float]]] = None,
                 options: Optional[Mapping[str, str]] = None):
        """The learner table of a run: the grid (with `grid` replacing axes) x seeds, or `conditions(...)`."""
        from sra import sweep
        check_known(options or {}, self.options, "option(s)", f" for study {self.name!r}")
        if self.conditions is not None:
            if grid:
                raise ValueError(f"study {self.name!r} builds its own conditions; --grid does not apply (its "
                                 f"options: {', '.join(self.options) or 'none'})")
            return self.conditions(base, seeds, config, dict(options or {}))
        axes = {k: list(v) for k, v in self.grid.items()}
        axes.update({k: list(v) for k, v in (grid or {}).items()})
        return sweep.grid(base, seeds, **axes)


_REGISTRY: Dict[str, Study] = {}
_LOADED = False


def register(study: Study) -> Study:
    """Add (or replace) a study under its name; returns it."""
    _REGISTRY[study.name] = study
    return study


def _load_entry_points() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    from importlib import metadata
    try:
        points = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # Python < 3.10's API
        points = metadata.entry_points().get(ENTRY_POINT_GROUP, [])
    for point in points:
        obj = point.load()  # a module registers its studies on import; a Study object is registered here
        if isinstance(obj, Study):
            register(obj)


def studies() -> Dict[str, Study]:
    """Every registered study (those imported so far, and the installed entry points)."""
    _load_entry_points()
    return dict(_REGISTRY)


def get(name: str) -> Study:
    found = studies()
    if name not in found:
        raise ValueError(f"unknown sweep {name!r}; valid sweeps: {', '.join(sorted(found)) or 'none registered'}")
    return found[name]


def names() -> Tuple[str, ...]:
    return tuple(sorted(studies()))
