"""Orbax checkpoints of the whole training state of a run (all its learners) plus the run's JSON spec.

Layout of a run directory:
    config.json           what was run: Config, learner table (conditions, seeds, hypers), budget, env values
    checkpoints/<update>/  orbax StandardCheckpointer trees of the stacked TrainState (leading learner axis)

Saving goes through an orbax CheckpointManager (atomic: a step appears only once fully written; the
newest `max_to_keep` are kept), so an interrupted save never damages the previous checkpoint.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
from typing import Any, Optional

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp


class CheckpointError(RuntimeError):
    pass


def _manager(run_dir: str, max_to_keep: int = 2) -> ocp.CheckpointManager:
    path = os.path.abspath(os.path.join(run_dir, "checkpoints"))
    return ocp.CheckpointManager(path, options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True))


class Checkpointer:
    """Saves and restores the stacked TrainState of a run directory."""

    def __init__(self, run_dir: str, max_to_keep: int = 2):
        self.run_dir = run_dir
        self._mngr = _manager(run_dir, max_to_keep)

    def latest(self) -> Optional[int]:
        return self._mngr.latest_step()

    def save(self, update: int, state: Any) -> None:
        self._mngr.save(int(update), args=ocp.args.StandardSave(_saveable(state)))
        self._mngr.wait_until_finished()

    def restore(self, abstract_state: Any, update: Optional[int] = None) -> Any:
        """Restore into the structure/shapes/shardings of `abstract_state` (e.g. `abstract_like(state)`)."""
        update = self.latest() if update is None else update
        if update is None:
            raise CheckpointError(f"no checkpoint under {os.path.join(self.run_dir, 'checkpoints')}")
        _quiet_restore_stragglers()  # before the restore: a failing one's stragglers may come while it raises
        try:
            saved = self._mngr.restore(int(update), args=ocp.args.StandardRestore(_saveable(abstract_state)))
            return _unsaveable(saved, abstract_state)
        except Exception as e:  # orbax raises many types for truncated / mismatched trees
            raise CheckpointError(
                f"checkpoint {update} in {self.run_dir} could not be restored ({type(e).__name__}: "
                f"{str(e)[:300]}). It is corrupt or was written by a different configuration; the files "
                "were left untouched. Valid: a checkpoint written by `train.py` with the config.json beside it."
            ) from e

    def close(self) -> None:
        self._mngr.close()


def _quiet_restore_stragglers() -> None:
    """Keep a failed restore's stragglers quiet, so that its CheckpointError is the one line a user sees. When
    orbax's restore fails part-way, the rest of its concurrent work still ends after it:
    - tensorstore's I/O threads finish the reads orbax stopped waiting for and call back into the asyncio loop that
      orbax has closed by then; Python would print each `RuntimeError: Event loop is closed` (raised in asyncio's
      `call_soon_threadsafe`) as an ignored exception;
    - orbax's other metadata reads fail on the same damage, and asyncio logs each such task as "Task exception was
      never retrieved" when it is collected.
    Installed before the first restore (the first stragglers can come while orbax is still raising) and kept for the
    process: the unraisable-exception hook drops exactly the first kind and passes every other exception on to the
    hook it replaced; a filter on the `asyncio` logger drops exactly the second kind for orbax's tasks."""
    previous = sys.unraisablehook
    if getattr(previous, "quiets_restore_stragglers", False):
        return

    def hook(unraisable):
        tb = unraisable.exc_traceback
        if (unraisable.exc_type is RuntimeError and str(unraisable.exc_value) == "Event loop is closed"
                and tb is not None and tb.tb_frame.f_code.co_name == "call_soon_threadsafe"):
            return
        previous(unraisable)

    def orbax_task_left_unretrieved(record: logging.LogRecord) -> bool:
        text = record.getMessage()
        return not (text.startswith("Task exception was never retrieved") and "orbax" in text)

    hook.quiets_restore_stragglers = True
    sys.unraisablehook = hook
    logging.getLogger("asyncio").addFilter(orbax_task_left_unretrieved)


def _saveable(tree: Any) -> dict:
    """The tree's non-empty leaves keyed by position: orbax refuses zero-size arrays, and mjx.Data has
    several (no actuators, no contacts). The structure comes back from the abstract state on restore."""
    leaves = jax.tree.leaves(tree)
    return {f"{i:05d}": x for i, x in enumerate(leaves) if math.prod(x.shape) > 0}


def _unsaveable(saved: dict, abstract_state: Any) -> Any:
    leaves, treedef = jax.tree.flatten(abstract_state)
    out = []
    for i, x in enumerate(leaves):
        key = f"{i:05d}"
        out.append(saved[key] if key in saved else jax.device_put(jnp.zeros(x.shape, x.dtype), x.sharding))
    return jax.tree.unflatten(treedef, out)


def write_json(path: str, data: Any) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=_json_default)
    os.replace(tmp, path)


def read_json(path: str) -> Any:
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise CheckpointError(f"{path} does not exist: not a run directory written by train.py") from None
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path} is not valid JSON ({e}); the run directory is damaged") from None


def _json_default(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def abstract_like(tree: Any) -> Any:
    """ShapeDtypeStructs (with shardings) of a concrete pytree."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=getattr(x, "sharding", None)),
                        tree)
