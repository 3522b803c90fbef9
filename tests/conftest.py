"""Shared test setup.

No persistent XLA compilation cache by default: on the 2-core CI machine, writing one of the later training
programs to it aborted the whole pytest process (in `put_executable_and_time`, after ~180 tests, never when the
module ran alone), and a killed process can leave an entry that aborts XLA when read back. Programs are shared
within a module through module-scoped fixtures instead, and each module's compiled programs are dropped after it
(`_drop_compiled_programs`), which keeps the process's memory flat over the suite. `SRA_TEST_JAX_CACHE=1` turns a
fresh per-session cache back on (shared with the subprocesses the tests start) for local iteration. sra-play's own
cache (`--compile-cache`, default under ~/.cache) is off for the suite too (`SRA_COMPILE_CACHE=""`, inherited by
subprocesses); test_agent checks it with a cache of its own.

XLA compiles the suite's programs at backend optimisation level 1 (LLVM -O1) instead of its default 2, and with
XLA:CPU's classic elemental emitters instead of its MLIR fusion emitters (`--xla_cpu_use_fusion_emitters=false`):
most of the suite's time is compiling, which level 1 cuts by about a third and the classic emitters by about a third
again, while the training-heavy tests run as fast (level 0 made them much slower). Only float rounding changes (the
golden runs stay within their tolerances); programs users compile keep XLA's defaults. `XLA_FLAGS` naming either
setting wins; subprocesses inherit both. The flags are probed once in a subprocess first (an XLA that no longer knows
a flag aborts the process) and one it does not know is left out (jax 0.11's XLA has only the fusion emitters:
there the suite runs at level 1 with them). Programs carry no Python source locations (`NO_LOCATIONS`): XLA gets
smaller modules to compile, with the same results.

A module marked `pytestmark = pytest.mark.quick_compile` compiles with most of XLA's optimisations off
(`jax_disable_most_optimizations`: LLVM -O0 without its expensive passes), it and the subprocesses it starts: for the
modules whose many programs each run for a moment (env steps, hand-made states, a few tiny updates), compiling is
nearly all of their time and -O0 cuts it by a third to a half; the training-heavy modules stay at level 1, where
-O0's slower code would cost more than it saves. Only float rounding can change (a module compares its programs with
each other, compiled alike, or with references within tolerances). A claim that holds of optimised programs only (a
switch at its neutral value compiles to the program without it, bit for bit) compiles what it compares inside
`cli_helpers.optimised_compile()`. `SRA_TEST_NO_QUICK=1` ignores the marker (every module at level 1), to measure
whether a module still gains from it.
"""

import gc
import os
import subprocess
import sys
import tempfile

import pytest

TEST_XLA_FLAGS = ("--xla_backend_optimization_level=1", "--xla_cpu_use_fusion_emitters=false")


NO_LOCATIONS = {"JAX_TRACEBACK_IN_LOCATIONS_LIMIT": "0", "JAX_INCLUDE_FULL_TRACEBACKS_IN_LOCATIONS": "false"}
"""No Python source locations in the programs handed to XLA (only debugging metadata: the outputs are bit for bit the
same): lowering and compiling a `tiny` chunk costs 6-12 % less process CPU without them."""


def _xla_knows(flags: str) -> bool:
    """Whether this jaxlib's XLA accepts `flags` (an unknown one is a fatal error, so ask a throwaway process)."""
    code = "import jax; jax.numpy.zeros(1).block_until_ready()"
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    try:
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=120).returncode == 0
    except subprocess.TimeoutExpired:  # a stalled probe leaves the flag out rather than stopping the suite
        return False


def _add_test_xla_flags() -> None:
    """Append each of TEST_XLA_FLAGS that `XLA_FLAGS` does not set already (once per session: the workers and
    subprocesses inherit the result, and SRA_TEST_XLA_FLAGS marks a session that probed)."""
    if os.environ.get("SRA_TEST_XLA_FLAGS"):
        return
    given = os.environ.get("XLA_FLAGS", "")
    extra = [f for f in TEST_XLA_FLAGS if f.split("=")[0] not in given]
    if extra and not _xla_knows(" ".join(extra)):
        extra = [f for f in extra if _xla_knows(f)]
    os.environ["XLA_FLAGS"] = " ".join(filter(None, [given, *extra]))
    os.environ["SRA_TEST_XLA_FLAGS"] = " ".join(extra) or "none"


os.environ["SRA_COMPILE_CACHE"] = ""
_add_test_xla_flags()
for _name, _value in NO_LOCATIONS.items():  # before jax is imported here, in the workers and in the subprocesses
    os.environ.setdefault(_name, _value)
if os.environ.get("SRA_TEST_JAX_CACHE") == "1":
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="sra-test-jax-cache-"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")


@pytest.fixture(autouse=True, scope="module")
def _drop_compiled_programs():
    """After each test module: forget its jitted programs (sra's lru caches and JAX's own)."""
    yield
    import jax
    from sra import calibrate, envs, loop, programs
    calibrate._program.cache_clear()
    envs._spec.cache_clear()  # the env objects `envs.spec` built (each holds its model's device arrays)
    programs._programs.cache_clear()
    loop.cached_trainer.cache_clear()
    jax.clear_caches()
    gc.collect()


QUICK_COMPILE = "quick_compile"


def pytest_configure(config):
    config.addinivalue_line("markers", f"{QUICK_COMPILE}: compile this module's programs with most XLA optimisations "
                            "off (conftest.py says when)")


@pytest.fixture(autouse=True, scope="module")
def _quick_compile(request):
    """In a module marked quick_compile: `jax_disable_most_optimizations` on for its programs and, through the
    environment, for the processes it starts; restored after the module (whose programs `_drop_compiled_programs`
    then forgets, so none compiled this way is reused by another module)."""
    if request.node.get_closest_marker(QUICK_COMPILE) is None or os.environ.get("SRA_TEST_NO_QUICK") == "1":
        yield
        return
    from cli_helpers import most_optimisations_off
    with pytest.MonkeyPatch.context() as mp, most_optimisations_off(True):
        mp.setenv("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")
        yield


SECONDS = {
    "test_env_contract": 120, "test_distributed": 98, "test_golden": 92, "test_notebooks": 75, "test_loop": 74,
    "test_cli_use": 70, "test_learning": 68, "test_fidelity": 63, "test_agent": 56, "test_walker_critical_period": 51,
    "test_envs": 50, "test_babbling": 44, "test_plasticity": 43, "test_sagg_walker": 41, "test_goal_reacher": 41,
    "test_walker": 31, "test_sagg_reacher": 29, "test_first_hour": 29, "test_point_mass": 28, "test_bench": 24,
    "test_alpgmm": 21, "test_analysis": 20, "test_ppo": 19, "test_hinge_chain": 16, "test_goals": 16,
    "test_render": 13, "test_core_names": 1, "test_analysis_stats": 1, "test_merge": 1, "test_docs": 1,
}
"""Each test file's seconds in a full run on the 2-core CPU (summed `--durations=0` after 2026-12-25's test cuts, two
workers, 634 s): the order the workers take files in. xdist hands whole files (`--dist loadfile`) to whichever
worker is nearly idle, in collection order, so the longest go first and the short ones even out the two workers'
end times (its default order, by number of tests, ran files of a few long tests such as test_learning last). A file
not listed goes first (its cost unknown); a stale number only costs balance."""


def pytest_collection_modifyitems(session, config, items):
    items.sort(key=lambda item: -SECONDS.get(item.path.stem, float("inf")))  # stable: a file's own order is kept


@pytest.fixture(scope="session")
def gl():
    """The headless OpenGL backend sra.render uses; skips (or, with SRA_REQUIRE_GL=1 as in CI, fails) when no
    OpenGL context can be made."""
    from sra import envs, render
    try:
        render.make_renderer(envs.make("point_mass").mj_model, 64, 48).close()
    except render.RenderError as e:
        if os.environ.get("SRA_REQUIRE_GL"):
            pytest.fail(f"SRA_REQUIRE_GL is set but rendering is unavailable: {e}")
        pytest.skip(f"no OpenGL backend for offscreen rendering: {e}")
    return render.gl_backend()
