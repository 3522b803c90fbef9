"""Run train.py's `main` in the test process (no interpreter start-up, shares compiled programs)."""

import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def train_main(*args) -> int:
    spec = importlib.util.spec_from_file_location("train_cli", os.path.join(ROOT, "train.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    try:
        return mod.main(list(args))
    except SystemExit as e:  # argparse's own errors
        return e.code
