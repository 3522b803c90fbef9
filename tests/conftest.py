"""Shared test setup: a persistent XLA compilation cache, so programs compiled by one test (or by a
`train.py` subprocess) are reused by the others instead of being compiled again."""

import os
import tempfile

_CACHE = os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "sra-test-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
