"""Environment registry: `make(name, preset=..., **overrides)`."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Dict, NamedTuple, Optional, Tuple

from sra.envs import goal_reacher, point_mass, reacher, walker
from sra.errors import check_known

# name -> (env class, config class, presets)
_REGISTRY: Dict[str, Tuple[Callable, type, dict]] = {}
_LEARNER: Dict[str, dict] = {}


_NOTES: Dict[str, dict] = {}


def register(name: str, env_cls: Callable, config_cls: type, presets: dict, learner: Optional[dict] = None,
             preset_notes: Optional[dict] = None) -> None:
    """Add an env: its class, its config dataclass, its presets {name: field values} (one called 'paper' is the
    default), the learner defaults it trains with (`learner`: a learner preset under 'preset' and Config
    fields, used when the command line does not say otherwise) and a few words per preset for `--help`
    (`preset_notes`, optional)."""
    _REGISTRY[name] = (env_cls, config_cls, presets)
    _LEARNER[name] = dict(learner or {})
    _NOTES[name] = dict(preset_notes or {})


def describe_presets() -> str:
    """Every env's presets, with their notes: 'env: preset (note), preset; env: ...' (for `--help`)."""
    def one(name):
        notes = _NOTES.get(name, {})
        return ", ".join(f"{p} ({notes[p]})" if p in notes else p for p in _REGISTRY[name][2])
    return "; ".join(f"{name}: {one(name)}" for name in names())


def learner_defaults(name: str) -> dict:
    """The env's learner defaults: {'preset': learner preset, Config field: value, ...} ({} if none)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    return dict(_LEARNER.get(name, {}))


# The paper's task learns on the CPU-sized budget; the goal-conditioned arm and the walker learn with brax's PPO
# conventions and 256-decision rollouts (results/goal_reacher_diagnosis: ML-Agents' clip(±3)/3 actions leave the
# arm at 1.6 % held-out success after 3M steps, tanh actions reach 59-84 %; results/walker_cpu).
register("sequential_reacher", reacher.SequentialReacher, reacher.ReacherConfig, reacher.PRESETS, {"preset": "cpu"},
         reacher.PRESET_NOTES)
register("goal_reacher", goal_reacher.GoalReacher, goal_reacher.GoalReacherConfig, goal_reacher.PRESETS,
         {"preset": "brax", "rollout_length": 256})
register("walker", walker.Walker, walker.WalkerConfig, walker.PRESETS, {"preset": "brax", "rollout_length": 256})
register("walker_primitives", walker.WalkerPrimitives, walker.WalkerPrimitivesConfig, walker.PRIMITIVE_PRESETS,
         {"preset": "brax"})
register("point_mass", point_mass.PointMass, point_mass.PointMassConfig, point_mass.PRESETS, {"preset": "tiny"})


def legacy_presets(name: str) -> dict:
    """{old preset name: (today's preset, overrides)} for configs written before the presets were renamed."""
    return dict(reacher.LEGACY_PRESETS) if name == "sequential_reacher" else {}


def is_goal_task(name: str) -> bool:
    """The env reaches goals (a `sra.envs.base.GoalTask`): goal samplers apply to it."""
    from sra.envs.base import GoalTask
    return name in _REGISTRY and isinstance(_REGISTRY[name][0], type) and issubclass(_REGISTRY[name][0], GoalTask)


def names() -> Tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def make_config(name: str, preset: str = "paper", **overrides):
    """The env's config: `preset`'s values, then `overrides`. Unknown names raise ValueError."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    _, config_cls, presets = _REGISTRY[name]
    if preset not in presets:
        raise ValueError(f"unknown preset {preset!r} for env {name!r}; valid presets: {', '.join(presets)}")
    check_known(overrides, (f.name for f in dataclasses.fields(config_cls)), "field(s)", f" for env {name!r}",
                "valid fields")
    _check_types(config_cls, overrides, name)
    values = dict(presets[preset])
    values.update(overrides)
    return config_cls(**values).validate()


def _check_types(config_cls: type, overrides: dict, name: str) -> None:
    """An override of a numeric or boolean field must be a number or boolean (a typo such as episode_length=abc
    names the field instead of failing somewhere in the physics)."""
    defaults = {f.name: f.default for f in dataclasses.fields(config_cls)}
    for key, value in overrides.items():
        default = defaults.get(key)
        if isinstance(default, bool):
            ok = isinstance(value, bool)
            kind = "true or false"
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
            kind = "an integer"
        elif isinstance(default, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            kind = "a number"
        else:
            continue
        if not ok:
            raise ValueError(f"env field {key} of {name!r} must be {kind}, got {value!r}")


def make(name: str, preset: str = "paper", **overrides):
    """Build env `name` with the values of `preset`, then `overrides` (fields of the env's config)."""
    env_cls = _REGISTRY[name][0] if name in _REGISTRY else None
    config = make_config(name, preset, **overrides)
    return env_cls(config)


class Spec(NamedTuple):
    """What host code reads of a run's env, without a trainer (no networks, curricula or compiled functions): the
    env object itself (its host-side helpers: `held_out_goals`, `encode_params` / `decode_params`,
    `default_params`) and its declarations."""

    name: str
    env: Any
    observation_size: int
    action_size: int
    fixed_episode_length: Optional[int]
    """Decisions every episode lasts, if all do (else None)."""
    episode_stats: Tuple[Any, ...]
    """`return`, `length` and the env's declared `EpisodeStat`s (`sra.envs.base.episode_stats_of`)."""
    traced_params: Tuple[str, ...]
    loop_inputs: Tuple[str, ...]
    """The names of the values the training loop may write into `info['loop']`."""
    goal_conditioned: bool


def spec(config, preset: str = "paper", **overrides) -> Spec:
    """The env of a training `Config` (its `env`, `env_preset` and `env_overrides`), or of an env name with a
    preset and field overrides: built once per distinct env config in a process (cached), never compiled."""
    if isinstance(config, str):
        return _spec(config, preset, tuple(sorted(overrides.items())))
    return _spec(config.env, config.env_preset, tuple(sorted(config.env_kwargs().items())))


@functools.lru_cache(maxsize=32)
def _spec(name: str, preset: str, overrides: tuple) -> Spec:
    from sra.envs.base import episode_stats_of, loop_inputs_of
    env = make(name, preset, **dict(overrides))
    return Spec(name=name, env=env, observation_size=int(env.observation_size), action_size=int(env.action_size),
                fixed_episode_length=getattr(env, "fixed_episode_length", None),
                episode_stats=episode_stats_of(env), traced_params=tuple(getattr(env, "traced_params", ())),
                loop_inputs=tuple(loop_inputs_of(env)), goal_conditioned=bool(getattr(env, "goal_conditioned", False)))
