"""One interface over every goal sampler (`make_sampler`), as the goal curriculum (sra.curricula) uses them."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from sra.goals.alpgmm import factory as _alpgmm
from sra.goals.baselines import reachable_sample, targets_init, targets_sample, uniform_init, uniform_sample
from sra.goals.tree import SaggConfig, init, sample, stats, update


SAMPLERS = ("sagg", "riac", "uniform", "fixed", "reachable", "alpgmm")
"""The samplers sra ships (`sampler_names()` includes any registered later)."""


class Sampler(NamedTuple):
    """One goal sampler behind the interface the training loop uses (all pure; `n` static)."""

    kind: str
    init: Callable[[], Any]
    """() -> state"""
    sample: Callable[..., jax.Array]
    """(key, state, n, params: SaggParams) -> goals [n, D]"""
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


_FACTORIES: Dict[str, Callable[..., Sampler]] = {}


def register_sampler(kind: str, factory: Callable[..., Sampler]) -> None:
    """Add a goal sampler: `factory(lower [D], upper [D], targets [K, D] | None, tree_config, reachable=None) ->
    Sampler` (`reachable`: the task's reachable set as a function [..., D] -> [...] bool); then `Config.goals=kind`
    (`--goals kind`) uses it."""
    _FACTORIES[kind] = factory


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


register_sampler("sagg", _tree("sagg"))
register_sampler("riac", _tree("riac"))
register_sampler("uniform", _uniform)
register_sampler("fixed", _fixed)
register_sampler("reachable", _reachable)
register_sampler("alpgmm", _alpgmm)
