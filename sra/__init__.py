"""sra: a JAX/MJX training stack for developmental-robotics experiments."""

__version__ = "0.1.0"


class _QuietMjxImport:
    """Import hook: mujoco.mjx prints "Failed to import warp" (to stdout) on import when the optional Warp backend is
    absent; sra runs MJX's JAX backend only, so that line is noise for every user. This finder runs mujoco.mjx's
    first import, whoever asks for it (sra's envs, brax, a user's own `from mujoco import mjx`), with stdout
    captured, then leaves `sys.meta_path`. It imports nothing itself: `import sra` stays light and the host-only
    tools (the analysis CLI) never load MJX (1-2 s of every such process)."""

    name = "mujoco.mjx"

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        import importlib.util
        import sys
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(fullname)  # the finders after this one (site-packages, editable installs)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        loader, run = spec.loader, spec.loader.exec_module

        def exec_module(module):
            import contextlib
            import io
            with contextlib.redirect_stdout(io.StringIO()):
                run(module)
        loader.exec_module = exec_module
        return spec


def _install_quiet_mjx_import() -> None:
    import sys
    if "mujoco.mjx" not in sys.modules and not any(isinstance(f, _QuietMjxImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _QuietMjxImport())


_install_quiet_mjx_import()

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
