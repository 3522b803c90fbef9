"""What every benchmark shares: the device row, AOT compile timing, timed repeats, memory readings.

Timing discipline: a program is lowered and compiled ahead of time (`compile_s`), run once to warm up, then
run `repeats` times with `jax.block_until_ready` after each; the reported time is the median.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import jax


def device_info() -> Dict[str, Any]:
    d = jax.devices()[0]
    return {"device": d.device_kind, "platform": d.platform, "num_devices": jax.device_count(),
            "jax": jax.__version__}


def warn_about_environment() -> None:
    """GPU peak-memory readings mean little while XLA preallocates 75% of the card at start; compile times
    mean little when a persistent compilation cache answers them."""
    if jax.devices()[0].platform == "gpu" and os.environ.get("XLA_PYTHON_CLIENT_PREALLOCATE") != "false":
        print("WARNING: XLA_PYTHON_CLIENT_PREALLOCATE=false is not set: peak memory is not meaningful "
              "(set it before python starts)", file=sys.stderr)
    if jax.config.jax_compilation_cache_dir:
        print(f"WARNING: the persistent compilation cache is on ({jax.config.jax_compilation_cache_dir}): "
              "compile_s may be cache loads", file=sys.stderr)


def peak_bytes() -> Optional[int]:
    """Peak device bytes in use since the process started (a running maximum; None where unsupported)."""
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001  (CPU clients raise or return None depending on the version)
        return None
    return None if not stats else stats.get("peak_bytes_in_use")


def program_bytes(compiled) -> Optional[int]:
    """Arguments + outputs + temporaries of one compiled program, from XLA's memory analysis."""
    try:
        m = compiled.memory_analysis()
        return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
                   - m.alias_size_in_bytes)
    except Exception:  # noqa: BLE001
        return None


def mib(x: Optional[int]) -> Optional[float]:
    return None if x is None else round(x / 2**20, 1)


# XLA options for every compile_aot; `--quick` on CPU sets {"xla_llvm_disable_expensive_passes": True},
# which about halves CPU compile time of the MJX programs at a similar run time (a smoke run, not a number
# to report).
COMPILER_OPTIONS: Dict[str, Any] = {}


def compile_aot(fn: Callable, *args) -> Tuple[Any, float]:
    """(compiled program, seconds to trace + lower + compile). `fn` may already be jitted (then its static
    arguments are passed here and dropped from the compiled program's calls)."""
    t0 = time.perf_counter()
    jitted = fn if hasattr(fn, "lower") else jax.jit(fn)
    compiled = jitted.lower(*args).compile(compiler_options=COMPILER_OPTIONS or None)
    return compiled, time.perf_counter() - t0


def time_repeats(call: Callable[[], Any], repeats: int) -> Tuple[float, List[float]]:
    """Median seconds of `call()` over `repeats` runs after one warm-up run. `call` returns what to block
    on; it may chain state through a closure (for programs that donate their input)."""
    jax.block_until_ready(call())
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(call())
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def row(bench: str, **fields) -> Dict[str, Any]:
    return {"bench": bench, **fields, **device_info()}
