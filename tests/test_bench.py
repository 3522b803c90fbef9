"""Smoke test of the benchmarks (bench/): the env and train benchmarks at tiny sizes write rows with the
expected keys and positive numbers, and the writer makes results.json and results.md from them. One batch
of 20 envs and one learner keep it to three CPU compiles (the train row's env-only column reuses the env
row's program); brax is left out (its CPU compile alone takes about a minute)."""

import dataclasses
import json
import math
import os
import sys

import pytest

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/ is not installed

from bench import __main__ as bench_main  # noqa: E402
from bench import common, env_throughput, train_throughput  # noqa: E402

DEVICE = {"device", "platform", "num_devices", "jax"}


def _positive(row, keys):
    for k in keys:
        assert isinstance(row[k], (int, float)) and math.isfinite(row[k]) and row[k] > 0, (k, row[k])


@pytest.fixture(scope="module")
def rows():
    common.COMPILER_OPTIONS["xla_llvm_disable_expensive_passes"] = True  # as `--quick` on CPU
    try:
        env = env_throughput.run(quick=True, batches=(20,), variants=False)
        train = train_throughput.run(quick=True, learners=(1,))
    finally:
        common.COMPILER_OPTIONS.clear()
    return env, train


def test_env_row(rows):
    (r,), _ = rows
    assert r["bench"] == "env" and r["batch"] == 20 and DEVICE <= set(r)
    _positive(r, ["env_decisions_per_s", "bare_decisions_per_s", "ratio_env_bare", "env_compile_s"])


def test_train_row(rows):
    _, (r,) = rows
    assert r["bench"] == "train" and r["learners"] == 1 and r["envs_per_learner"] == 20 and DEVICE <= set(r)
    _positive(r, ["train_decisions_per_s", "env_only_decisions_per_s", "ratio_train_env", "compile_s",
                  "seconds_per_update"])


def test_results_files(rows, tmp_path):
    env, train = rows
    bench_main.write_results(env, str(tmp_path), {"quick": True})
    kept = bench_main.write_results(train, str(tmp_path), {"quick": True})  # a later --only train run
    assert kept == 1
    data = json.loads((tmp_path / "results.json").read_text())
    assert [r["bench"] for r in data["rows"]] == ["env", "train"]
    # Every call that wrote the file stays in its provenance, with notes written beside them.
    assert [c["platform"] for c in data["meta"]["calls"]] == ["cpu", "cpu"]
    data["meta"]["note"] = "kept"
    (tmp_path / "results.json").write_text(json.dumps(data))
    md = (tmp_path / "results.md").read_text()
    assert "### env" in md and "### train" in md and "| cpu (cpu x1, jax" in md
    # The same rows again replace themselves; another size, variant or label adds a row beside them.
    assert bench_main.write_results(train, str(tmp_path), {"quick": True}) == 1
    for extra in ({"learners": 7}, {"variant": "tanh"}, {"label": "some XLA flags"}):
        before = len(json.loads((tmp_path / "results.json").read_text())["rows"])
        bench_main.write_results([dict(train[0], **extra)], str(tmp_path), {"quick": True})
        assert len(json.loads((tmp_path / "results.json").read_text())["rows"]) == before + 1, extra
    assert "### train (some XLA flags)" in (tmp_path / "results.md").read_text()
    meta = json.loads((tmp_path / "results.json").read_text())["meta"]
    assert meta["note"] == "kept" and len(meta["calls"]) == 6


def _dot_precisions(jaxpr):
    """The `precision` of every dot_general in `jaxpr` and the jaxprs nested in it (scan, cond and jit bodies)."""
    out = []
    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "dot_general":
            out.append(eqn.params["precision"])
        for v in eqn.params.values():
            for sub in v if isinstance(v, (tuple, list)) else (v,):
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    out += _dot_precisions(inner)
    return out


@pytest.mark.parametrize("precision, want", [("highest", "HIGHEST"), ("tensorfloat32", "HIGH")])
def test_stage_programs_trace_under_the_configs_matmul_precision(precision, want):
    """`bench --only stages` times each stage at the precision the update runs at: a GPU once multiplied the
    stages' networks in TF32 and the whole update in float32, and the difference showed up as the update's 'rest'."""
    import jax
    import jax.numpy as jnp
    from bench import stages
    from sra.config import Hyper
    from sra.loop import cached_trainer
    config = dataclasses.replace(train_throughput.bench_config(True), env_overrides=(("dynamics", "analytic"),),
                                 matmul_precision=precision)
    from sra import ppo
    _, policy, _, sgd = stages._stage_programs(config)
    hyper, key = Hyper.create(), jax.random.PRNGKey(1)
    state = jax.eval_shape(cached_trainer(config).init, hyper, key)
    n, obs_size = config.num_envs, state.env_state.obs.shape[-1]
    act_size = state.learner.params.actor["params"]["log_std"].shape[-1]
    f32 = lambda *shape: jax.ShapeDtypeStruct(shape, jnp.float32)  # noqa: E731
    samples = n * config.rollout_length
    batch = ppo.Batch(f32(samples, obs_size), f32(samples, act_size), *(f32(samples) for _ in range(4)))
    for jaxpr in (jax.make_jaxpr(policy)(state.learner, f32(n, obs_size), key),
                  jax.make_jaxpr(sgd)(state.learner, batch, hyper, key)):
        found = _dot_precisions(jaxpr.jaxpr)
        assert found and all(p is not None and {q.name for q in p} == {want} for p in found), found
