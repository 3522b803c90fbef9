"""A fixed-capacity memory of (motor command, outcome) pairs with a vectorised nearest-neighbour search.

Goal babbling's sensorimotor models are non-parametric: everything the learner knows is the list of (m, s) it
has tried. Here that list is two arrays of fixed capacity C (a ring: once full, the oldest pair is overwritten
and counted in `dropped`), so the whole experiment is one `lax.scan` with static shapes and vmaps over seeds.
A query compares against all C slots at once (masked where empty): O(C·D) work per query, one fused
reduction, never O(n²) per step. With C = the action budget nothing is ever dropped.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

SPACES = ("m", "s")


@struct.dataclass
class Memory:
    m: jax.Array  # [C, Dm] motor commands, slot i % C holds the i-th pair inserted
    s: jax.Array  # [C, Ds] their outcomes
    n: jax.Array  # [] int32, pairs inserted so far (may exceed C; then the oldest were overwritten)

    @property
    def capacity(self) -> int:
        return self.m.shape[-2]


def memory_init(capacity: int, m_dim: int, s_dim: int, dtype=jnp.float32) -> Memory:
    """An empty memory of `capacity` (m [m_dim], s [s_dim]) pairs."""
    for name, v in (("capacity", capacity), ("m_dim", m_dim), ("s_dim", s_dim)):
        if int(v) != v or v < 1:
            raise ValueError(f"memory {name}={v!r} must be an integer >= 1")
    return Memory(m=jnp.zeros((capacity, m_dim), dtype), s=jnp.zeros((capacity, s_dim), dtype),
                  n=jnp.zeros((), jnp.int32))


def memory_add(mem: Memory, m, s, store=True) -> Memory:
    """Store one pair (m [Dm], s [Ds]) in the next slot (overwriting the oldest once full); a traced `store`
    False leaves the memory as it was (e.g. a move back to a posture already stored)."""
    slot = mem.n % mem.capacity
    store = jnp.asarray(store, bool)
    m = jnp.where(store, jnp.asarray(m, mem.m.dtype), mem.m[slot])
    s = jnp.where(store, jnp.asarray(s, mem.s.dtype), mem.s[slot])
    return mem.replace(m=mem.m.at[slot].set(m), s=mem.s.at[slot].set(s), n=mem.n + store.astype(jnp.int32))


def valid(mem: Memory) -> jax.Array:
    """[C] slots that hold a pair."""
    return jnp.arange(mem.capacity) < jnp.minimum(mem.n, mem.capacity)


def stats(mem: Memory) -> dict:
    """{size, capacity, dropped}: pairs held, slots, pairs overwritten (0 unless the budget exceeds capacity)."""
    return {"size": jnp.minimum(mem.n, mem.capacity), "capacity": jnp.int32(mem.capacity),
            "dropped": jnp.maximum(mem.n - mem.capacity, 0)}


def _points(mem: Memory, space: str) -> jax.Array:
    if space not in SPACES:
        raise ValueError(f"memory space={space!r} is unknown; valid: {SPACES} (motor commands, outcomes)")
    return mem.m if space == "m" else mem.s


UNROLL_DIMS = 16
"""Spaces of at most this many dimensions sum their squared differences column by column (one elementwise loop
over the C slots per column) instead of reducing each slot's short row: on the CPU the row reduction over a minor
axis of 2 is poorly vectorised (10K slots, 2-D outcomes: ~35 vs ~90 µs per query); above ~24 dimensions the row
form is faster. Every strategy's results were bit-identical to the row form's (two arms, all strategies)."""


def sq_distances(mem: Memory, x, space: str) -> jax.Array:
    """[C] squared Euclidean distances from x to every stored point of `space` ('m' or 's'); +inf where empty."""
    points = _points(mem, space)
    diff = jnp.square(points - x)
    if points.shape[-1] <= UNROLL_DIMS:
        d2 = diff[..., 0]
        for d in range(1, points.shape[-1]):
            d2 = d2 + diff[..., d]
    else:
        d2 = jnp.sum(diff, axis=-1)
    return jnp.where(valid(mem), d2, jnp.inf)


def first_argmin(d2: jax.Array) -> jax.Array:
    """The first index of d2's minimum ([C] -> []), as `jnp.argmin`, from two plain reductions (min, then the
    smallest index that attains it), which vectorise on the CPU where argmin's (value, index) reduction does not
    (10K slots: ~9 vs ~35 µs). A NaN minimum gives the last index (argmin would give the first NaN's)."""
    c = d2.shape[-1]
    hit = d2 == jnp.min(d2)
    return jnp.minimum(jnp.min(jnp.where(hit, jnp.arange(c, dtype=jnp.int32), c)), c - 1)


def nearest(mem: Memory, x, space: str):
    """(index [], squared distance []) of the stored point of `space` nearest to x (the lowest slot among ties:
    the oldest pair until the ring wraps).
    An empty memory gives index 0 and distance +inf."""
    d2 = sq_distances(mem, x, space)
    i = first_argmin(d2)
    return i, d2[i]


def k_nearest(mem: Memory, x, space: str, k: int):
    """(indices [k], squared distances [k]) of the k stored points of `space` nearest to x, nearest first;
    slots beyond what is stored come last with distance +inf."""
    if not 1 <= k <= mem.capacity:
        raise ValueError(f"k={k!r} nearest neighbours must be in [1, capacity={mem.capacity}]")
    neg, idx = jax.lax.top_k(-sq_distances(mem, x, space), k)
    return idx, -neg
