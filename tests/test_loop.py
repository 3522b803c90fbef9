"""The training loop, sweeps, checkpoints and the CLI.

The arm here steps with its hand-derived dynamics (`dynamics='analytic'`): nothing in this module is about the
physics, and its programs compile in about half the time of MJX's. The MJX path trains in test_golden,
test_fidelity and test_learning; tests/test_hinge_chain.py holds the two to each other."""

import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sra import sweep
from sra.checkpoint import CheckpointError
from sra.config import Config, Hyper, preset
from sra.loop import cached_trainer, metric_names
from cli_helpers import ROOT, train_main

ANALYTIC = (("dynamics", "analytic"),)


@pytest.fixture(scope="module")
def tiny():
    cfg, h = preset("tiny", total_steps=8 * 128, env_overrides=ANALYTIC)  # 8 updates of 4 envs x 32 decisions
    return cfg, h


def _run(cfg, learners, run_dir=None, **kw):
    return sweep.run(cfg, learners, None if run_dir is None else str(run_dir), progress=False, **kw)


@pytest.fixture(scope="module")
def pair(tiny):
    """Two learners with different hypers and seeds, run as one program."""
    cfg, h = tiny
    learners = sweep.grid(h, seeds=[0, 1], onset=[0.0, 512.0])
    pick = np.asarray([0, 3])  # (onset 0, seed 0) and (onset 512, seed 1)
    learners = sweep.Learners(learners.conditions, learners.condition[pick], learners.seed[pick],
                              jax.tree.map(lambda x: x[pick], learners.hyper))
    return learners, _run(cfg, learners)


def _one(learners, i):
    return sweep.Learners(learners.conditions, learners.condition[i:i + 1], learners.seed[i:i + 1],
                          jax.tree.map(lambda x: x[i:i + 1], learners.hyper))


def test_vmapped_hypers_equal_separate_runs(tiny, pair):
    cfg, _ = tiny
    learners, both = pair
    for i in range(2):
        one = _run(cfg, _one(learners, i))
        # Equal up to float rounding: the two programs are compiled for different batch shapes, and their rounding
        # differs by up to ~3e-6 after 8 updates under the suite's XLA flags (conftest.py; within 1e-6 under XLA's
        # default emitters); a hyper or seed wired to the wrong learner moves these weights by far more.
        for a, b in zip(jax.tree.leaves(both.state.learner.params), jax.tree.leaves(one.state.learner.params)):
            np.testing.assert_allclose(a[i], b[0], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(both.metrics["policy_loss"][i], one.metrics["policy_loss"][0],
                                   rtol=1e-4, atol=1e-6)
    trainer = cached_trainer(cfg)
    assert set(both.metrics) == set(metric_names(trainer.env, trainer.curricula)) == set(trainer.metric_names)
    assert both.metrics["policy_loss"].shape == (2, cfg.num_updates)


def test_whole_budget_train_equals_chunked_host_loop(tiny, pair):
    cfg, _ = tiny
    learners, both = pair
    state, metrics = jax.jit(jax.vmap(cached_trainer(cfg).train))(learners.hyper, learners.keys())
    np.testing.assert_allclose(metrics["policy_loss"], both.metrics["policy_loss"], rtol=1e-4, atol=1e-6)


def test_same_seed_same_result_different_seed_differs(tiny):
    cfg, h = tiny
    a = _run(cfg, sweep.grid(h, seeds=[4]))
    b = _run(cfg, sweep.grid(h, seeds=[4]))
    c = _run(cfg, sweep.grid(h, seeds=[5]))
    la, lb, lc = (jax.tree.leaves(r.state.learner.params) for r in (a, b, c))
    assert all(np.array_equal(x, y) for x, y in zip(la, lb))
    assert not all(np.array_equal(x, y) for x, y in zip(la, lc))


def test_curriculum_switches_penalty_at_onset(tiny):
    cfg, h = tiny
    onset = 3 * cfg.buffer_size  # learner steps
    res = _run(cfg, sweep.grid(h.replace(onset=jnp.float32(onset), penalty=jnp.float32(0.01)), seeds=[0]))
    steps = res.metrics["learner_steps"][0]
    # Lesson 2 from the first update whose rollout reached the onset.
    np.testing.assert_array_equal(res.metrics["lesson"][0], np.where(steps >= onset, 2.0, 1.0))
    np.testing.assert_allclose(res.metrics["penalty_coef"][0], np.where(steps >= onset, 0.01, 0.0), rtol=1e-6)


def test_sweep_run_directory(tmp_path, tiny, pair):
    cfg, _ = tiny
    learners, both = pair
    res = _run(cfg, learners, tmp_path / "run")
    np.testing.assert_array_equal(res.metrics["policy_loss"], both.metrics["policy_loss"])
    files = set(os.listdir(tmp_path / "run"))
    assert {"config.json", "metrics.npz", "progress.csv", "checkpoints"} <= files
    with np.load(tmp_path / "run" / "metrics.npz") as data:
        assert data["return"].shape == (2, cfg.num_updates)
        np.testing.assert_array_equal(data["seed"], [0, 1])
        np.testing.assert_array_equal(data["onset"], [0, 512])
        assert data["policy_entropy"].shape == (2, cfg.num_updates)
        assert data["learner_steps"].shape == (cfg.num_updates,)
    # The run directory is never overwritten by a new run.
    with pytest.raises(sweep.TrainingError, match="already holds a run"):
        _run(cfg, learners, tmp_path / "run")


def test_grid_enumerates_conditions_times_seeds():
    learners = sweep.grid(Hyper.create(), seeds=[0, 1, 2], onset=[0, 4e5], entropy_coef=[0.0, 5e-3])
    assert learners.size == 12 and len(learners.conditions) == 4
    assert [c["name"] for c in learners.conditions][:2] == ["onset 0, β=0", "onset 0, β=0.005"]
    np.testing.assert_array_equal(learners.seed, [0, 1, 2] * 4)
    np.testing.assert_allclose(np.asarray(learners.hyper.onset), [0] * 6 + [4e5] * 6)


def test_resume_equals_uninterrupted(tmp_path, tiny):
    cfg, h = tiny
    learners = sweep.grid(h, seeds=[3])
    full = _run(cfg, learners, tmp_path / "full")
    part = _run(cfg, learners, tmp_path / "cut", stop_after_updates=3, checkpoint_every=cfg.buffer_size)
    assert part.metrics["policy_loss"].shape[1] < cfg.num_updates
    resumed = _run(cfg, learners, tmp_path / "cut", resume=True)
    for a, b in zip(jax.tree.leaves(full.state.learner.params), jax.tree.leaves(resumed.state.learner.params)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(full.metrics["policy_loss"], resumed.metrics["policy_loss"])
    rows = open(tmp_path / "cut" / "progress.csv").read().strip().splitlines()
    assert len(rows) == 1 + cfg.num_updates  # header + one row per update, no duplicates after resume


@pytest.fixture(scope="module")
def short_episodes(tiny):
    """Episodes of 20 decisions in rollouts of 32: resets fall at a different step of every update."""
    cfg, h = tiny
    cfg = dataclasses.replace(cfg, env_overrides=(("episode_length", 20),) + ANALYTIC, total_steps=6 * cfg.buffer_size)
    return cfg, sweep.grid(h, seeds=[0, 1])


def test_fast_paths_equal_the_plain_program(tmp_path, short_episodes):
    """Scheduled resets and values after the rollout == resets on done and values in the loop."""
    cfg, learners = short_episodes
    assert cfg.scheduled_resets  # the default
    sched = _run(dataclasses.replace(cfg, values_after_rollout=True), learners, tmp_path / "sched")
    on_done = _run(dataclasses.replace(cfg, scheduled_resets=False, values_after_rollout=False), learners)
    assert cfg.num_updates == 6 and cfg.updates_per_chunk == 2  # three chunks: update0 = 0, 2, 4
    # 6 x 32 decisions per env = 9 whole episodes of 20 per env, 4 envs.
    assert sched.metrics["episodes"].sum(axis=1).tolist() == [36, 36]
    np.testing.assert_array_equal(sched.metrics["episodes"], on_done.metrics["episodes"])
    assert not sched.metrics["reset_misses"].any()
    # Equal up to float reassociation (batched vs per-step critic matmuls).
    for a, b in zip(jax.tree.leaves(sched.state.learner.params), jax.tree.leaves(on_done.state.learner.params)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)
    for k in ("return", "value_loss", "policy_loss"):
        np.testing.assert_allclose(sched.metrics[k], on_done.metrics[k], rtol=1e-3, atol=1e-5)
    # Resumed mid-run, the schedule continues from the checkpoint's update.
    fast = dataclasses.replace(cfg, values_after_rollout=True)
    _run(fast, learners, tmp_path / "cut", stop_after_updates=2, checkpoint_every=cfg.buffer_size)
    resumed = _run(fast, learners, tmp_path / "cut", resume=True)
    np.testing.assert_array_equal(resumed.metrics["return"], sched.metrics["return"])


def test_speed_switches_equal_the_default_program(tiny, pair):
    """The rollout and minibatch scans unrolled and the critic's two per-step passes as one: the default program's
    numbers up to float rounding (XLA fuses the unrolled or stacked operations differently: on the 2-core CPU each
    switch alone moved the parameters by <= 5e-7 after 8 updates; a changed loss or rollout moves them by ~1e-2)."""
    cfg, _ = tiny
    learners, default = pair
    fast = _run(dataclasses.replace(cfg, rollout_unroll=2, sgd_unroll=2, critic_one_pass=True), learners)
    for a, b in zip(jax.tree.leaves(fast.state.learner.params), jax.tree.leaves(default.state.learner.params)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
    for k in ("return", "value_loss", "policy_loss", "approx_kl"):
        np.testing.assert_allclose(fast.metrics[k], default.metrics[k], rtol=1e-4, atol=1e-6, equal_nan=True,
                                   err_msg=k)
    with pytest.raises(ValueError, match="critic_one_pass=True needs values_after_rollout=False"):
        dataclasses.replace(cfg, critic_one_pass=True, values_after_rollout=True).validate()


def test_matmul_precision_pin_leaves_the_cpu_path_unchanged(tiny, pair):
    """Config.matmul_precision (default 'highest', pinned so a GPU computes float32 products as the CPU does, not
    TF32) changes nothing on the CPU: XLA's own choice gives the same numbers, bit for bit."""
    cfg, _ = tiny
    learners, pinned = pair
    assert cfg.matmul_precision == "highest"
    xla_choice = _run(dataclasses.replace(cfg, matmul_precision="default"), learners)
    for a, b in zip(jax.tree.leaves(xla_choice.state.learner.params), jax.tree.leaves(pinned.state.learner.params)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(xla_choice.metrics["policy_loss"], pinned.metrics["policy_loss"])
    with pytest.raises(ValueError, match="unknown matmul_precision 'fp16'; valid: highest, tensorfloat32, default"):
        dataclasses.replace(cfg, matmul_precision="fp16").validate()


def test_runs_differing_only_in_budget_share_their_programs(tiny):
    """The budget is the host loop's (how many chunks to run): a longer run or a `--resume --steps` of the same
    learner reuses the compiled programs instead of compiling them again."""
    cfg, _ = tiny
    longer = dataclasses.replace(cfg, total_steps=5 * cfg.total_steps)
    assert sweep.compile_programs(longer, 2) is sweep.compile_programs(cfg, 2)
    assert sweep.compile_programs(dataclasses.replace(cfg, num_epochs=cfg.num_epochs + 1), 2) is not sweep.compile_programs(cfg, 2)


def test_reset_schedule_out_of_phase_is_caught(short_episodes):
    cfg, learners = short_episodes
    programs = sweep.compile_programs(dataclasses.replace(cfg, values_after_rollout=True), learners.size)  # cached
    hyper = programs.place(learners.hyper)  # placed as sweep.run places them: the same compiled programs
    state = programs.init(hyper, programs.place(learners.keys()))
    _, metrics = programs.chunk(state, hyper, 2, jnp.int32(1))  # the state is at update 0
    misses = np.asarray(metrics["reset_misses"])
    assert misses.sum() > 0
    with pytest.raises(sweep.TrainingError, match="off the fixed-length reset schedule.*scheduled_resets=False"):
        sweep._check_finite({k: np.asarray(v) for k, v in metrics.items()}, learners, 0)


def test_corrupt_checkpoint_is_a_clear_error_and_files_survive(tmp_path, tiny):
    cfg, h = tiny
    learners = sweep.grid(h, seeds=[0])
    run_dir = tmp_path / "run"
    sweep.run(cfg, learners, str(run_dir), progress=False, stop_after_updates=2, checkpoint_every=1)
    ckpt_dir = run_dir / "checkpoints"
    latest = max(int(p) for p in os.listdir(ckpt_dir) if p.isdigit())
    victims = [os.path.join(r, f) for r, _, fs in os.walk(ckpt_dir / str(latest)) for f in fs
               if not f.startswith("_") and os.path.getsize(os.path.join(r, f)) > 0]
    for v in victims:
        with open(v, "wb") as f:
            f.write(b"garbage")
    before = sorted(os.listdir(ckpt_dir))
    with pytest.raises(CheckpointError, match="could not be restored"):
        sweep.run(cfg, learners, str(run_dir), progress=False, resume=True)
    assert sorted(os.listdir(ckpt_dir)) == before
    # From the command line, in a process of its own: one line, without what orbax's concurrent work still printed
    # around it (tensorstore's "Event loop is closed" tracebacks, asyncio's "Task exception was never retrieved" for
    # orbax's other reads: sra.checkpoint drops exactly those).
    cli = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--resume", str(run_dir)],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert cli.returncode == 2 and "could not be restored" in cli.stderr, cli.stderr[-2000:]
    assert len(cli.stderr.strip().splitlines()) == 1, cli.stderr[-3000:]
    assert sorted(os.listdir(ckpt_dir)) == before


def test_config_errors_name_values():
    with pytest.raises(ValueError, match="not divisible by minibatch_size 500"):
        preset("mlagents", minibatch_size=500)
    with pytest.raises(ValueError, match="unknown preset 'fastest'.*mlagents"):
        preset("fastest")
    with pytest.raises(ValueError, match="unknown env 'walkr'"):
        preset("tiny", env="walkr")
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        preset("tiny", num_envs=0)
    with pytest.raises(ValueError, match="unknown Hyper field"):
        Hyper.create(entropi=0.1)
    with pytest.raises(ValueError, match="unknown Hyper field"):
        sweep.grid(Hyper.create(), [0], onsett=[1.0])


def test_config_json_roundtrip():
    cfg, _ = preset("tiny", env_overrides=(("sequence", (0, 1, 2, 3)), ("isi", 42)))
    again = Config.from_json(json.loads(json.dumps(cfg.to_json())))
    assert again == cfg


# ---------------------------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("args,message", [
    (("--preset", "fastest"), "unknown preset 'fastest'"),
    (("--preset", "tiny", "--minibatch-size", "100"), "not divisible by minibatch_size 100"),
    (("--sweep", "critical_period", "--onsets", "0:abc"), "--onsets"),
    (("--sweep", "nope"), "unknown sweep 'nope'; valid sweeps: critical_period"),
    (("--steps", "-5"), "steps must be a non-negative integer"),
    (("--env-set", "isii=3", "--preset", "tiny"), "unknown field(s) isii"),
    (("--env", "walker9",), "unknown env 'walker9'"),
    (("--seeds", "0,0"), "seeds must be distinct"),
])
def test_cli_bad_flags_are_clear_errors(capsys, args, message):
    assert train_main(*args) == 2
    assert message in capsys.readouterr().err


def test_onset_parsing():
    from sra.cli import UsageError, parse_float_list
    assert parse_float_list("0:3000000:100000", "--onsets", integer=True)[:3] == [0.0, 100000.0, 200000.0]
    assert len(parse_float_list("0:3000000:100000", "--onsets", integer=True)) == 30
    assert parse_float_list("0,4e5,8e5,2e6", "--onsets") == [0.0, 4e5, 8e5, 2e6]
    for bad in ("", "1:0:1", "0:10:0", "-1,2", "a,b", "1:2"):
        with pytest.raises(UsageError):
            parse_float_list(bad, "--onsets")


def test_train_py_end_to_end(tmp_path, capsys):
    """train.py's main in this process (test_cli_use starts it as a process): a 2-seed tiny run (the `pair`
    fixture's programs, so nothing compiles again), then a resume of the finished run."""
    out = tmp_path / "run"
    assert train_main("--preset", "tiny", "--steps", "512", "--seeds", "2", "--out", str(out), "--no-progress",
                      "--env-set", "dynamics=analytic") == 0
    assert f"results in {out}" in capsys.readouterr().out
    spec = json.load(open(out / "config.json"))
    assert spec["steps"] == 512 and len(spec["learners"]["seed"]) == 2
    assert train_main("--resume", str(out), "--no-progress") == 0


def test_cli_seeds_1_with_a_sweep_means_one_seed(monkeypatch, tmp_path):
    """`--seeds 1` is one seed per condition, not the sweep's default (the flag's default is 'unset')."""
    class Stop(Exception):
        pass

    sizes = []

    def fake_run(config, learners, *args, **kwargs):
        sizes.append(learners.size)
        raise Stop

    monkeypatch.setattr(sweep, "run", fake_run)
    for seeds, want in ((("--seeds", "1"), 8), ((), 8 * 5)):  # 4 onsets x 2 entropies x seeds
        with pytest.raises(Stop):
            train_main("--sweep", "critical_period", "--preset", "tiny", "--out", str(tmp_path / str(want)), *seeds)
    assert sizes == [8, 40]


def test_a_module_with_bitwise_claims_compiles_with_the_suites_optimisations():
    """Its equalities (vmapped = separate, chunked = whole budget, each switch = the default) are claims about
    optimised code: XLA with most optimisations off (the quick_compile modules, conftest.py) breaks some of them."""
    assert not jax.config.read("jax_disable_most_optimizations")
    assert os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS") in (None, "", "0")
