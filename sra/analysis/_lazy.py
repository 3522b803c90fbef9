"""A module imported on its first attribute access.

scipy.stats and matplotlib take about a second to import on a small CPU, and every `train.py` process imports the
analysis package through the study registry without drawing or testing anything (`train.py --help` included);
with these, it pays only where a figure is drawn or a test is run.
"""

from __future__ import annotations

import importlib
from types import ModuleType


class LazyModule:
    """Stands for the module `name` and imports it when one of its attributes is first read."""

    def __init__(self, name: str):
        self._name = name
        self._module: ModuleType | None = None

    def __getattr__(self, attr: str):
        if self._module is None:
            self._module = importlib.import_module(self._name)
        return getattr(self._module, attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r} ({'imported' if self._module is not None else 'not imported yet'})>"
