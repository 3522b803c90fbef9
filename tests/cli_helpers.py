"""Helpers the test modules share: train.py's `main` in the test process (no interpreter start-up, shares compiled
programs), XLA's optimisations switched for a module or a claim about optimised programs, a frame's green pixels."""

import contextlib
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


@contextlib.contextmanager
def most_optimisations_off(off: bool):
    """`jax_disable_most_optimizations` set to `off` for what is compiled inside, restored after (conftest.py's
    quick_compile modules run inside `most_optimisations_off(True)`)."""
    import jax
    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", off)
    try:
        yield
    finally:
        jax.config.update("jax_disable_most_optimizations", before)


def optimised_compile():
    """XLA's optimisations on for what is compiled inside, in a module marked quick_compile (conftest.py): for claims
    that hold of optimised programs only, such as a switch at its neutral value compiling to the program without it
    bit for bit (with most optimisations off, the switch's arithmetic by zero stays in the program, and so does its
    rounding). Call the programs to be compared first inside it: a jitted function keeps the code of its first
    compile, whatever this setting is later."""
    return most_optimisations_off(False)


def green(frame):
    """Mask of a rendered frame's pixels in the active target's (and a goal's) green."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (g > 120) & (g > r + 60) & (g > b + 60)
