"""Competence of a goal-directed attempt (Baranes & Oudeyer 2013): how close the outcome came to the goal."""

from __future__ import annotations

import jax
import jax.numpy as jnp

COMPETENCE_KINDS = ("normalized", "squared")


def competence(goal, outcome, start, kind: str = "normalized") -> jax.Array:
    """Competence of reaching `outcome` when aiming at `goal` from `start` (all [..., D]); returns [...].

    'normalized': Γ = −‖goal − outcome‖ / ‖start − goal‖ clipped to [−1, 0] (0: reached; −1: no closer than the
    start). 'squared': −‖goal − outcome‖²."""
    miss = jnp.linalg.norm(jnp.asarray(goal) - outcome, axis=-1)
    if kind == "normalized":
        scale = jnp.maximum(jnp.linalg.norm(jnp.asarray(start) - goal, axis=-1), 1e-8)
        return jnp.clip(-miss / scale, -1.0, 0.0)
    if kind == "squared":
        return -(miss**2)
    raise ValueError(f"competence kind={kind!r} is unknown; valid: {COMPETENCE_KINDS}")
