"""The compiled programs of a run: `jit(vmap(init))` and `jit(vmap(run_chunk))` over the (padded) learner axis,
sharded over every local device, cached per (config, padded size). `sra.sweep`'s host loop calls them."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from sra.config import Config
from sra.loop import cached_trainer


def _mesh_sharding() -> Tuple[NamedSharding, int]:
    devices = np.asarray(jax.devices())
    mesh = Mesh(devices, ("learners",))
    return NamedSharding(mesh, PartitionSpec("learners")), len(devices)


def pad(tree, size: int):
    """Pad the leading learner axis to `size` by repeating the last learner (its results are dropped)."""
    def pad(x):
        n = x.shape[0]
        if n == size:
            return x
        return jnp.concatenate([x, jnp.repeat(x[-1:], size - n, axis=0)], axis=0)
    return jax.tree.map(pad, tree)


@dataclasses.dataclass
class Programs:
    """The compiled functions of a run: init and one chunk, vmapped over (padded) learners and sharded."""

    init: Any
    chunk: Any
    sharding: NamedSharding
    padded: int
    evaluate: Any = None  # with a goal sampler: evaluate(state, hyper, goals [G, D]) -> {name: [L, G]}

    def place(self, tree):
        """`tree` (leading learner axis) padded to `padded` learners and laid out over the devices as `sra.sweep.run`
        lays out its inputs. Call the programs on placed inputs: an input placed otherwise (e.g. not yet on a
        device) is another signature to `jax.jit`, which compiles the program again for it."""
        from sra import distributed
        return distributed.global_tree(jax.device_get(pad(tree, self.padded)), self.sharding)


def compile_programs(config: Config, num_learners: int, sharded: bool = True) -> Programs:
    """The jitted programs for `num_learners` (padded to a multiple of the device count). Cached, so runs
    of the same config and size in one process share their compiled executables."""
    n_dev = len(jax.devices()) if sharded else 1
    return _programs(program_config(config), int(math.ceil(num_learners / n_dev) * n_dev), sharded)


def program_config(config: Config) -> Config:
    """`config` with its budget (`total_steps`, which only the host loop reads: it picks how many chunks to run)
    set to one chunk, so that runs differing only in budget (a resume with `--steps`, a shorter run of the same
    learner) share their compiled programs."""
    return dataclasses.replace(config, total_steps=config.buffer_size * config.updates_per_chunk)


@functools.lru_cache(maxsize=16)
def _programs(config: Config, padded: int, sharded: bool) -> Programs:
    trainer = cached_trainer(config)
    sharding, _ = _mesh_sharding()
    if not sharded:
        sharding = NamedSharding(Mesh(np.asarray(jax.devices()[:1]), ("learners",)), PartitionSpec("learners"))
    init = jax.jit(jax.vmap(trainer.init), out_shardings=sharding)
    # update0 (the chunk's first update, the same for every learner) stays unbatched: see sra.loop.
    chunk = jax.jit(jax.vmap(trainer.run_chunk, in_axes=(0, 0, None, None)), static_argnums=2,
                    out_shardings=sharding, donate_argnums=0)
    evaluate = None if trainer.evaluate is None else jax.jit(jax.vmap(trainer.evaluate, in_axes=(0, 0, None)))
    return Programs(init, chunk, sharding, padded, evaluate)
