"""Shared test setup: a persistent XLA compilation cache, so programs compiled by one test (or by a
`train.py` subprocess) are reused by the others instead of being compiled again."""

import os
import tempfile

# A fresh cache per test session (shared by its subprocesses and notebook kernels): an entry a killed process left
# half-written in a long-lived cache can abort XLA when it is read back.
_CACHE = os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="sra-test-jax-cache-"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
