"""One interface over every goal sampler (`make_sampler`), as the goal curriculum (sra.curricula) uses them."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from sra.goals.alpgmm import factory as _alpgmm
from sra.goals.baselines import reachable_sample, targets_init, targets_sample, uniform_init, uniform_sample
from sra.goals.tree import SaggConfig, SaggParams, init, sample, stats, update


SAMPLERS = ("sagg", "riac", "uniform", "fixed", "reachable", "alpgmm")
"""The samplers sra ships (`sampler_names()` includes any registered later)."""


class Sampler(NamedTuple):
    """One goal sampler behind the interface the training loop uses (all pure; `n` static)."""

    kind: str
    init: Callable[[], Any]
    """() -> state"""
    sample: Callable[..., jax.Array]
    """(key, state, n, params) -> goals [n, D]; params: what `traced_params(kind)` makes of the learner's traced
    values (a SaggParams for the region trees, None for a sampler without traced parameters)"""
    update: Callable[..., Any]
    """(state, goals [n, D], competences [n], params, valid [n] | None) -> state"""
    stats: Callable[[Any], Dict[str, jax.Array]]
    """state -> {n_leaves, n_splits, capacity_hits, points_inserted}: scalars"""


def _baseline_stats(state) -> Dict[str, jax.Array]:
    zero = jnp.zeros((), jnp.int32)
    return {"n_leaves": jnp.ones((), jnp.int32), "n_splits": zero, "capacity_hits": zero, "points_inserted": zero}


def _tree(kind: str):
    def factory(lower, upper, targets=None, config: SaggConfig | None = None, reachable=None) -> Sampler:
        dim = int(np.asarray(lower).shape[0])
        config = dataclasses.replace(config or SaggConfig(dim=dim), mode=kind)
        if config.dim != dim:
            raise ValueError(f"SaggConfig.dim={config.dim} but the goal box is {dim}-D")
        tree_stats = lambda s: {k: v for k, v in stats(s).items()  # noqa: E731
                                if k in ("n_leaves", "n_splits", "capacity_hits", "points_inserted")}
        return Sampler(kind, lambda: init(config, lower, upper), sample, update, tree_stats)
    return factory


def _uniform(lower, upper, targets=None, config=None, reachable=None) -> Sampler:
    return Sampler("uniform", lambda: uniform_init(lower, upper), uniform_sample,
                   lambda s, g, c, p=None, valid=None: s, _baseline_stats)


def _fixed(lower, upper, targets=None, config=None, reachable=None) -> Sampler:
    if targets is None:
        raise ValueError("the 'fixed' goal sampler needs the task's targets [K, D]")
    return Sampler("fixed", lambda: targets_init(targets), targets_sample,
                   lambda s, g, c, p=None, valid=None: s, _baseline_stats)


def _reachable(lower, upper, targets=None, config=None, reachable=None) -> Sampler:
    if reachable is None:
        raise ValueError("the 'reachable' goal sampler needs the task's reachable set (a function [..., D] -> [...])")
    return Sampler("reachable", lambda: uniform_init(lower, upper),
                   lambda key, s, n, p=None: reachable_sample(key, s, n, reachable),
                   lambda s, g, c, p=None, valid=None: s, _baseline_stats)


TREE_PARAMS = {
    "goal_p_mode1": (0.7, "SAGG mode 1: a region by interest, a uniform goal in it [spec: 0.7]."),
    "goal_p_mode2": (0.2, "SAGG mode 2: a uniform goal in the whole box [spec: 0.2]."),
    "goal_p_mode3": (0.1, "SAGG mode 3: a region by interest, a goal near its lowest-competence outcome [spec: 0.1]."),
    "goal_sigma": (0.1, "Mode 3's sigma as a fraction of the box's range [spec: 0.1]."),
}
"""The region trees' (sagg, riac) traced parameters: `SaggParams` per learner."""


def _tree_params(values) -> SaggParams:
    return SaggParams(values["goal_p_mode1"], values["goal_p_mode2"], values["goal_p_mode3"], values["goal_sigma"])


_FACTORIES: Dict[str, Callable[..., Sampler]] = {}
_PARAMS: Dict[str, Dict[str, tuple]] = {}
_TRACED: Dict[str, Callable[[Dict[str, Any]], Any]] = {}
_LISTENERS: list = []


def register_sampler(kind: str, factory: Callable[..., Sampler], params: Dict[str, tuple] | None = None,
                     traced: Callable[[Dict[str, Any]], Any] | None = None) -> None:
    """Add a goal sampler: `factory(lower [D], upper [D], targets [K, D] | None, tree_config, reachable=None) ->
    Sampler` (`reachable`: the task's reachable set as a function [..., D] -> [...] bool); then `Config.goals=kind`
    (`--goals kind`) uses it. `params` declares its traced parameters per learner ({name: (default, doc)}; the
    goal curriculum carries them in `Hyper.curricula['goals']`, so they are sweep axes by name) and `traced(values)`
    turns the learner's values ({name: array}, at least those names) into the `params` its `sample` and `update`
    receive; without them they receive None. A name two samplers declare is one parameter (same default)."""
    params = dict(params or {})
    for name, (default, _) in params.items():
        for other, declared in _PARAMS.items():
            if name in declared and other != kind and float(declared[name][0]) != float(default):
                raise ValueError(f"sampler {kind!r} declares {name!r} with default {default!r}, but sampler "
                                 f"{other!r} has it with {declared[name][0]!r}")
    _FACTORIES[kind] = factory
    _PARAMS[kind] = params
    _TRACED[kind] = traced if traced is not None else (lambda values: None)
    for listener in _LISTENERS:
        listener(all_params())


def sampler_params(kind: str) -> Dict[str, tuple]:
    """The traced parameters sampler `kind` declares: {name: (default, doc)}."""
    return dict(_PARAMS[kind])


def all_params() -> Dict[str, tuple]:
    """Every registered sampler's traced parameters (one entry per name)."""
    return {name: p for params in _PARAMS.values() for name, p in params.items()}


def traced_params(kind: str, values: Dict[str, Any]):
    """What sampler `kind`'s sample and update receive for a learner's traced `values` (checked where concrete)."""
    return _TRACED[kind](values)


def on_new_params(listener: Callable[[Dict[str, tuple]], None]) -> None:
    """Call `listener(all_params())` whenever a sampler is registered (the goal curriculum extends its parameters)."""
    _LISTENERS.append(listener)


def sampler_names() -> tuple:
    return tuple(_FACTORIES)


def make_sampler(kind: str, lower, upper, targets=None, config: SaggConfig | None = None, reachable=None) -> Sampler:
    """The sampler `kind` over the goal box lower, upper [D]: 'sagg' / 'riac' (a region tree with `config`, whose
    mode is set to `kind`), 'uniform' (in the box), 'fixed' (uniformly one of `targets` [K, D]), 'reachable' (the
    oracle: uniform over the part of the box where `reachable` holds), 'alpgmm' (ALP-GMM, Portelas et al. 2019:
    a Gaussian mixture over recent (goal, absolute learning progress) points, `sra.goals.alpgmm`; `config` is
    ignored), or any registered with `register_sampler`."""
    if kind not in _FACTORIES:
        raise ValueError(f"unknown goal sampler {kind!r}; valid: {', '.join(_FACTORIES)}")
    return _FACTORIES[kind](lower, upper, targets, config, reachable=reachable)


register_sampler("sagg", _tree("sagg"), TREE_PARAMS, _tree_params)
register_sampler("riac", _tree("riac"), TREE_PARAMS, _tree_params)
register_sampler("uniform", _uniform)
register_sampler("fixed", _fixed)
register_sampler("reachable", _reachable)
register_sampler("alpgmm", _alpgmm)
