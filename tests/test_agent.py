"""Use what you trained (sra.agent): load a learner from its run directory, act, roll out, play from the CLI.

The run's arm steps with its hand-derived dynamics (`dynamics='analytic'`, half MJX's compile time, here and in
every `sra-play` subprocess, which compiles its own rollout): loading and playing do not depend on the physics."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sra
from sra import sweep
from sra.analysis import goals as GA
from sra.config import preset
from sra.envs.goal_reacher import held_out_goals
from sra.loop import cached_trainer

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def goal_run(tmp_path_factory):
    """A tiny goal-reacher run of 2 learners with the SAGG studies' held-out evaluation after every chunk."""
    d = str(tmp_path_factory.mktemp("goal_run"))
    cfg, h = preset("tiny", env="goal_reacher", goals="sagg", total_steps=4 * 128,
                    env_overrides=(("episode_length", 8), ("dynamics", "analytic")))
    learners = sweep.grid(h, [3, 4])
    goals = held_out_goals(cached_trainer(cfg).env, 6)
    hook = GA.evaluation_hook(cfg, learners, d, goals)
    res = sweep.run(cfg, learners, d, progress=False, on_chunk=hook)
    return d, res, goals


def test_load_restores_the_trained_learner_exactly(goal_run):
    d, res, _ = goal_run
    agent = sra.load(d, learner=1)
    assert agent.seed == 4 and agent.index == 1 and agent.updates_done == res.config.num_updates
    for a, b in zip(jax.tree.leaves(agent.learner), jax.tree.leaves(res.state.learner)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b)[1])
    assert sra.load(d, learner=-1).seed == 4


def test_from_result_is_the_learner_load_restores(goal_run):
    d, res, _ = goal_run
    mem, disk = sra.from_result(res, learner=1), sra.load(d, learner=1)
    assert mem.seed == disk.seed == 4 and mem.updates_done == disk.updates_done == res.config.num_updates
    for a, b in zip(jax.tree.leaves(mem.state), jax.tree.leaves(disk.state)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    a, b = (sra.rollout(x, episodes=1, key=jax.random.PRNGKey(3)) for x in (mem, disk))
    np.testing.assert_array_equal(a.trajectory.qpos, b.trajectory.qpos)
    with pytest.raises(ValueError, match="out of range"):
        sra.from_result(res, learner=2)


def test_loaded_agent_reproduces_the_training_runs_deterministic_evaluation(goal_run):
    d, res, goals = goal_run
    agent = sra.load(d, learner=0)
    ev = agent.trainer.evaluate(agent.state, agent.hyper, jnp.asarray(goals))
    np.testing.assert_allclose(float(np.mean(ev["eval_error"])), res.metrics["eval_error"][0, -1], rtol=1e-5)


def test_rollout_episodes_and_policy(goal_run):
    d, _, _ = goal_run
    agent = sra.load(d)
    a = sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(7))
    b = sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(7))
    np.testing.assert_array_equal(a.trajectory.qpos, b.trajectory.qpos)
    assert a.trajectory.num_steps == 24 and a.episodes["length"].tolist() == [8.0, 8.0, 8.0]
    # Each episode's return is the sum of its decisions' rewards.
    np.testing.assert_allclose(a.episodes["return"], a.trajectory.reward.reshape(3, 8).sum(1), rtol=1e-5)
    assert set(a.episodes) >= {"return", "length", "touches", "distance_to_goal"}
    obs = jax.jit(agent.env.reset)(jax.random.PRNGKey(0)).obs
    mean = agent.policy(obs)
    assert mean.shape == (4,) and np.all(np.abs(mean) <= 1.0)
    np.testing.assert_array_equal(agent.policy(obs), mean)  # deterministic
    assert not np.allclose(agent.policy(obs, jax.random.PRNGKey(1)), mean)  # sampled
    with pytest.raises(ValueError, match="steps or episodes"):
        sra.rollout(agent, steps=5, episodes=1)


def test_the_rollouts_quick_compile_is_the_default_codegens_rollout(goal_run, monkeypatch):
    """sra-play compiles its rollout with XLA:CPU's classic emitters (agent.QUICK_COMPILE): the same trajectory as
    XLA's fusion emitters give, up to float rounding; an XLA that lacks the option gets its defaults, not an error."""
    from sra import agent as A
    agent = sra.load(goal_run[0])
    quick = sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(7))
    cases = [({"xla_no_such_option": 1}, False)]
    if A.quick_compile_options() == A.QUICK_COMPILE:  # jax 0.10's XLA:CPU has the classic emitters
        cases.insert(0, ({"xla_cpu_use_fusion_emitters": True}, True))
    else:  # jax 0.11's has only the fusion emitters: the rollout compiles with the defaults, for that reason alone
        assert A.quick_compile_options() == {}
        with pytest.raises(jax.errors.JaxRuntimeError, match="No such compile option"):
            jax.jit(lambda x: x + 1, compiler_options=A.QUICK_COMPILE)(np.float32(0))
    try:
        for options, expect in cases:
            monkeypatch.setattr(A, "QUICK_COMPILE", options)
            monkeypatch.setattr(A, "_PLAYS", {})
            A.quick_compile_options.cache_clear()
            assert A.quick_compile_options() == (options if expect else {})
            other = sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(7))
            np.testing.assert_allclose(other.trajectory.qpos, quick.trajectory.qpos, rtol=1e-4, atol=1e-5)
            np.testing.assert_allclose(other.episodes["return"], quick.episodes["return"], rtol=1e-4, atol=1e-5)
    finally:
        A.quick_compile_options.cache_clear()
    monkeypatch.setattr(A, "quick_compile_options", lambda: {"xla_no_such_option": 1})  # play compiles with them
    monkeypatch.setattr(A, "_PLAYS", {})
    with pytest.raises(jax.errors.JaxRuntimeError, match="No such compile option"):
        sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(7))


def test_load_errors(tmp_path, goal_run):
    d, _, _ = goal_run
    with pytest.raises(FileNotFoundError, match="does not exist"):
        sra.load(str(tmp_path / "nope"))
    with pytest.raises(ValueError, match="out of range.*2 learner"):
        sra.load(d, learner=5)


def test_sra_play_prints_episodes_and_reuses_its_compiled_rollout(goal_run, tmp_path):
    d, _, _ = goal_run
    play = [sys.executable, "-m", "sra.agent"]
    cache = tmp_path / "xla"
    runs = [subprocess.run(play + [d, "--episodes", "2", "--compile-cache", str(cache)], capture_output=True,
                           text=True, timeout=600, cwd=ROOT) for _ in range(2)]
    for out in runs:
        assert out.returncode == 0, out.stderr[-2000:]
        assert "| episode | return | length |" in out.stdout and "| 2 |" in out.stdout
        assert "compilation cache" not in out.stderr, out.stderr[-2000:]  # no unreadable entry
    # The first process wrote the rollout's program; the second loaded it and played the same episodes.
    assert any(f.name.startswith("jit_run") for f in cache.iterdir()), sorted(cache.iterdir())
    assert runs[1].stdout == runs[0].stdout


def test_sra_play_of_a_missing_run_or_a_bad_cache_is_one_line_with_exit_2(tmp_path, capsys):
    from sra.agent import main
    assert main([str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    # A compile cache that is a file: named, before anything is loaded (train.py's --compile-cache says the same).
    assert main([str(tmp_path / "nope"), "--compile-cache", __file__]) == 2
    err = capsys.readouterr().err
    assert f"--compile-cache {__file__} is a file, not a directory" in err and len(err.strip().splitlines()) == 1, err


def test_the_rollout_compiled_ahead_from_shapes_is_the_one_played(goal_run, monkeypatch):
    """sra-play compiles its rollout from the run's shapes in a background thread while the checkpoint is restored
    (agent._compile_ahead): the play that follows runs that executable, not a second compile, with the trajectory
    of the plain jitted rollout; arguments it was not compiled for fall back to the jitted program."""
    from sra import agent as A
    d, _, _ = goal_run
    key = jax.random.PRNGKey(7)
    monkeypatch.setattr(A, "_PLAYS", {})
    plain = sra.rollout(sra.load(d, learner=1), episodes=3, key=key)
    monkeypatch.setattr(A, "_PLAYS", {})
    spec = A._read_run(d, learner=1)
    ahead = A._compile_ahead(spec, key=key, num_steps=24, actions="deterministic")
    agent = A._restore(spec)
    ahead.result()
    (program,) = A._PLAYS.values()
    jitted, calls = program.jitted, []
    program.jitted = lambda *args: calls.append(args) or jitted(*args)
    out = sra.rollout(agent, episodes=3, key=key)
    assert calls == []  # the compiled-ahead executable ran
    np.testing.assert_array_equal(out.trajectory.qpos, plain.trajectory.qpos)
    np.testing.assert_array_equal(out.episodes["return"], plain.episodes["return"])
    compiled = program.ahead.result()
    with pytest.raises(TypeError, match="Argument types differ"):  # what an executable says to other arguments
        compiled(agent.learner, agent.hyper, agent.state, jnp.zeros(3, jnp.uint32))
    other = sra.rollout(agent, episodes=3, key=jax.random.PRNGKey(8))
    assert calls == []
    program.ahead = type(program.ahead)()
    program.ahead.set_result(lambda *args: compiled(*args[:3], jnp.zeros(3, jnp.uint32)))  # always mismatched
    again = sra.rollout(agent, episodes=3, key=key)
    assert len(calls) == 1  # fell back to the jitted program
    np.testing.assert_array_equal(again.trajectory.qpos, plain.trajectory.qpos)
    assert not np.array_equal(other.trajectory.qpos, plain.trajectory.qpos)  # another key, the same executable
