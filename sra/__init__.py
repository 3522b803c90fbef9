"""sra: a JAX/MJX training stack for developmental-robotics experiments."""

import contextlib as _contextlib
import io as _io

__version__ = "0.1.0"

# mujoco.mjx prints "Failed to import warp" on import when the optional Warp backend is absent; sra uses
# the JAX backend only, so that line is noise for every user. Import it once here with stdout captured.
with _contextlib.redirect_stdout(_io.StringIO()):
    try:
        import mujoco.mjx  # noqa: F401
    except ImportError:  # surfaced with a real message where the envs import it
        pass

_LAZY = {"load": "sra.agent", "rollout": "sra.agent", "Agent": "sra.agent", "from_result": "sra.agent"}


def __getattr__(name):
    """`sra.load`, `sra.rollout`, `sra.Agent` (sra.agent) and the submodules (`sra.render`, ...), imported on
    first use so that `import sra` stays light."""
    import importlib
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    try:
        return importlib.import_module(f"sra.{name}")
    except ModuleNotFoundError:
        raise AttributeError(f"module 'sra' has no attribute {name!r}") from None
