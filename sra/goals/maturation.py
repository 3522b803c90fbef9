"""The maturational clock (McSAGG, Baranes & Oudeyer 2010): ψ grows with competence progress and opens each
joint's command range, proximal joints before distal ones."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax import lax

from sra.goals.tree import _concrete, _progress, compact


@struct.dataclass
class MaturationParams:
    """Traced parameters of the maturational clock (McSAGG, Baranes & Oudeyer 2010)."""

    rates: jax.Array
    """[J] k_i, how fast each joint's range opens with ψ; strictly decreasing, proximal joint first."""
    r_min: float = 0.0
    """Smallest command range of any joint (as a fraction of its full range)."""
    psi0: float = 0.1
    """ψ at the start."""
    lam: float = 1.0
    """λ, gain from competence progress to ψ increments."""
    maxinc: float = 0.01
    """Largest increment of ψ per update."""

    def __post_init__(self):
        rates = _concrete(self.rates)
        if rates is not None and (rates.ndim < 1 or np.any(rates <= 0) or np.any(np.diff(rates, axis=-1) >= 0)):
            raise ValueError(
                f"MaturationParams.rates={self.rates} must be a [J] array of positive, strictly decreasing rates "
                "(k_1 > k_2 > ... > 0, proximal joint first)"
            )
        for name, lo, hi in (("r_min", 0, 1), ("psi0", 0, 1), ("lam", 0, np.inf), ("maxinc", 0, np.inf)):
            v = _concrete(getattr(self, name))
            if v is not None and np.any((v < lo) | (v > hi)):
                raise ValueError(f"MaturationParams.{name}={getattr(self, name)} must be in [{lo}, {hi}]")


@struct.dataclass
class MaturationState:
    psi: jax.Array  # [] maturational time ψ in [0, 1]
    recent: jax.Array  # [W] latest competences, oldest first; the last `count` are real
    count: jax.Array  # [] int32
    progress: jax.Array  # [] competence progress CP of the last update


def maturation_init(params: MaturationParams, window: int = 20) -> MaturationState:
    """A clock at ψ = psi0 that measures competence progress over the `window` (even, ≥ 2) latest competences."""
    if window < 2 or window % 2:
        raise ValueError(f"maturation window={window!r} must be even and >= 2 (it is cut into two halves)")
    return MaturationState(
        psi=jnp.asarray(params.psi0, dtype=float),
        recent=jnp.zeros((window,)),
        count=jnp.zeros((), jnp.int32),
        progress=jnp.zeros(()),
    )


def maturation_update(state: MaturationState, competences, params: MaturationParams, valid=None) -> MaturationState:
    """Push competences [n] (oldest first); then ψ ← min(1, ψ + min(maxinc, λ·CP)) if CP > 0, else ψ stays.

    CP = (Σ newer half − Σ older half) / w over the w latest competences (the window, or what there is so far),
    the signed form of SAGG's interest: positive when competence improves.

    valid: optional [n] mask; only those competences are pushed, in order. With none valid the clock is left
    as it was (the same window must not grow ψ twice)."""
    w = state.recent.shape[0]
    competences = jnp.asarray(competences, state.recent.dtype).reshape(-1)
    if valid is None:
        n = competences.shape[0]
        recent = jnp.concatenate([state.recent, competences])[-w:]
    else:
        n, (competences,) = compact(jnp.asarray(valid).reshape(-1), competences)
        # The w latest of recent ++ competences[:n] are entries [n, n + w) of the concatenation.
        recent = lax.dynamic_slice(jnp.concatenate([state.recent, competences]), (n,), (w,))
    count = jnp.minimum(state.count + n, w)
    cp = _progress(recent, jnp.arange(w) >= w - count, w)
    grow = (cp > 0) & (n > 0)
    psi = jnp.where(grow, jnp.minimum(1.0, state.psi + jnp.minimum(params.maxinc, params.lam * cp)), state.psi)
    return MaturationState(psi=psi, recent=recent, count=count, progress=cp)


def joint_ranges(psi, rates, r_min=0.0) -> jax.Array:
    """Command range of each joint, r_i(ψ) = clip(k_i·ψ, r_min, 1): [J] for a scalar ψ ([..., J] for ψ [...]).

    Linear in ψ until it saturates, so with k_1 > k_2 > ... the proximal joint opens first and reaches its full
    range at ψ = 1/k_1; a joint with k_i ≥ 1 is fully open at ψ = 1."""
    return jnp.clip(jnp.asarray(psi)[..., None] * rates, r_min, 1.0)


def sensor_noise(psi, eps_min, eps_max) -> jax.Array:
    """Sensor noise level ε(ψ) = ε_max − (ε_max − ε_min)·ψ, falling from ε_max at birth to ε_min at maturity."""
    return eps_max - (eps_max - eps_min) * psi
