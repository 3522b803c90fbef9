"""Environment registry: `make(name, preset=..., **overrides)`."""

from __future__ import annotations

import dataclasses
from typing import Callable, Dict, Tuple

from sra.envs import goal_reacher, reacher, walker

# name -> (env class, config class, presets)
_REGISTRY: Dict[str, Tuple[Callable, type, dict]] = {
    "sequential_reacher": (reacher.SequentialReacher, reacher.ReacherConfig, reacher.PRESETS),
    "goal_reacher": (goal_reacher.GoalReacher, goal_reacher.GoalReacherConfig, goal_reacher.PRESETS),
    "walker": (walker.Walker, walker.WalkerConfig, walker.PRESETS),
    "walker_primitives": (walker.WalkerPrimitives, walker.WalkerPrimitivesConfig, walker.PRIMITIVE_PRESETS),
}


def register(name: str, env_cls: Callable, config_cls: type, presets: dict) -> None:
    _REGISTRY[name] = (env_cls, config_cls, presets)


def legacy_presets(name: str) -> dict:
    """{old preset name: (today's preset, overrides)} for configs written before the presets were renamed."""
    return dict(reacher.LEGACY_PRESETS) if name == "sequential_reacher" else {}


def names() -> Tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def make_config(name: str, preset: str = "paper", **overrides):
    """The env's config: `preset`'s values, then `overrides`. Unknown names raise ValueError."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    _, config_cls, presets = _REGISTRY[name]
    if preset not in presets:
        raise ValueError(f"unknown preset {preset!r} for env {name!r}; valid presets: {', '.join(presets)}")
    fields = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(
            f"unknown field(s) {', '.join(unknown)} for env {name!r}; valid fields: {', '.join(sorted(fields))}")
    values = dict(presets[preset])
    values.update(overrides)
    return config_cls(**values).validate()


def make(name: str, preset: str = "paper", **overrides):
    """Build env `name` with the values of `preset`, then `overrides` (fields of the env's config)."""
    env_cls = _REGISTRY[name][0] if name in _REGISTRY else None
    config = make_config(name, preset, **overrides)
    return env_cls(config)
