"""The locomotion critical period (sweeps/walker_critical_period.py) and the walker's energy penalty
(`WalkerConfig.energy_penalty`): the energy term by hand on made-up states, the field off as the walker without it,
and one tiny run of the study through `train.py --sweep walker_critical_period` whose REPORT.md is checked.

Compiles, with most of XLA's optimisations off: one walker step with the penalty (the coefficient is state and the
MJX model an argument, so coefficients 0 and 0.5 and a torque-free model share it) and one tiny training program (2
onsets x 2 betas x 2 seeds, 2 updates of 1 env x 256 decisions, 64-decision episodes so that episodes finish); with
them on, the two steps (with and without the penalty) that the bitwise field-off test compares. The hand computation of
the energy runs on CPU MuJoCo."""

import copy
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import mujoco
from mujoco import mjx

import sra.envs as envs
from cli_helpers import optimised_compile, train_main
from sra import study
from sra.config import Hyper
from sra.curricula import PenaltyOnset, curricula_for
from sra.envs.base import LOOP, episode_stats_of, loop_inputs_of, signals_of
from sra.envs.walker import ENERGY_METRICS, ENERGY_STATS, EPISODE_STATS, STEP_METRICS, WalkerConfig
from sweeps import walker_critical_period as wcp

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

EPISODE = 16
SEEDS = (0, 1)
ONSET = 256  # one update of the smoke run (1 env x 256 decisions): lesson 2 starts with its second update


def _stepper(env):
    """jit(step) with the MJX model an argument (the same program for a torque-free copy of the model)."""
    def step(state, action, model=None):
        e = copy.copy(env)
        e.mjx_model = env.mjx_model if model is None else model
        return e.step(state, action)
    jitted = jax.jit(lambda model, state, action: step(state, action, model))
    # Committed inputs: a hand-made state (`_made_state`) mixes committed leaves with new uncommitted ones, another
    # signature to the jitted step than its own output, which would compile it again.
    device = jax.local_devices()[0]

    def call(state, action, model=None):
        return jitted(*jax.device_put((env.mjx_model if model is None else model, state, action), device))
    return call


@pytest.fixture(scope="module")
def on():
    env = envs.make("walker", episode_length=EPISODE, energy_penalty=True)
    return env, _stepper(env)


@pytest.fixture(scope="module")
def reset_on(on):
    """The penalised walker's reset, compiled (eager, MJX's walker reset dispatches op by op for ~10 s)."""
    return jax.jit(on[0].reset)


@pytest.fixture(scope="module")
def off():
    return envs.make("walker", episode_length=EPISODE)


def _made_state(reset, coef: float):
    """A hand-made state: the rest posture with the joints swinging (±2 rad/s, alternating) and penalty_coef."""
    s = reset(jax.random.PRNGKey(3))
    data = s.pipeline_state
    qvel = data.qvel.at[6:].set(jnp.asarray([2.0, -2.0] * 4, jnp.float32))
    loop = dict(s.info[LOOP], penalty_coef=jnp.float32(coef))
    return s.replace(pipeline_state=data.replace(qvel=qvel), info=dict(s.info, **{LOOP: loop}))


ACTION = jnp.asarray([1.0, -1.0, 0.5, 1.0, -0.7, 0.2, -1.0, 0.9], jnp.float32)


def test_energy_by_hand_and_the_penalty_sign_and_coefficient(on, reset_on):
    env, step = on
    m = env.mj_model
    kp, kv = m.actuator_gainprm[:, 0], -m.actuator_biasprm[:, 2]
    limit = m.actuator_forcerange[:, 1]
    np.testing.assert_allclose(kp, 60.0)  # the servos of xmls/walker.xml
    np.testing.assert_allclose(kv, 2.0)
    np.testing.assert_allclose(limit, 15.0)
    s0, s5 = _made_state(reset_on, 0.0), _made_state(reset_on, 0.5)
    a, b = step(s0, ACTION), step(s5, ACTION)
    energy = float(a.metrics["energy"])
    # By hand, on CPU MuJoCo: servo torque tau = clip(kp (target - q) - kv qdot, ±15) and power |tau qdot| at each
    # substep's start, times dt, summed over the decision's substeps. (Pairing tau with the velocity after the
    # substep instead would give 26 % more here.)
    target = np.asarray(env._centre + env._half * ACTION, np.float64)
    d = mjx.get_data(m, s0.pipeline_state.replace(ctrl=env._centre + env._half * ACTION))
    hand = 0.0
    for _ in range(env.config.substeps):
        q, qd = d.qpos[7:].copy(), d.qvel[6:].copy()
        tau = np.clip(kp * (target - q) - kv * qd, -limit, limit)
        hand += env.config.dt * np.sum(np.abs(tau * qd))
        mujoco.mj_step(m, d)
    assert energy > 0.1  # the swinging joints against saturated servos: a real amount of work
    np.testing.assert_allclose(energy, hand, rtol=1e-5)
    # The same physics either way; the penalty only moves the reward, by -coef x energy.
    assert float(b.metrics["energy"]) == energy
    np.testing.assert_array_equal(np.asarray(a.obs), np.asarray(b.obs))
    np.testing.assert_allclose(float(b.reward) - float(a.reward), -0.5 * energy, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(b.metrics["penalty"]), 0.5 * energy, rtol=1e-6)
    assert float(a.metrics["penalty"]) == 0.0
    # The rest of the reward is the walker's own: velocity + alive - ctrl cost.
    cfg = env.config
    own = (cfg.forward_reward_weight * float(a.metrics["forward_velocity"])
           + cfg.healthy_reward * (1 - float(a.metrics["fallen"])) - float(a.metrics["ctrl_cost"]))
    np.testing.assert_allclose(float(a.reward), own, rtol=1e-5, atol=1e-6)


def test_energy_is_zero_without_torque_and_nonnegative(on, reset_on):
    env, step = on
    # A torque-free copy of the model: the joints still move (they swing and sag) but no actuator works.
    free = env.mjx_model.replace(actuator_gainprm=jnp.zeros_like(env.mjx_model.actuator_gainprm),
                                 actuator_biasprm=jnp.zeros_like(env.mjx_model.actuator_biasprm))
    after = step(_made_state(reset_on, 0.5), ACTION, free)
    assert float(after.metrics["energy"]) == 0.0
    assert float(after.metrics["penalty"]) == 0.0
    assert np.abs(np.asarray(after.pipeline_state.qvel[6:])).max() > 0.1  # it did move
    # With torque the energy is >= 0 whatever the action (absolute work: braking costs too).
    s = _made_state(reset_on, 0.0)
    for u in (-ACTION, jnp.zeros(8), jnp.ones(8)):
        assert float(step(s, u).metrics["energy"]) >= 0.0


def test_field_off_is_the_walker_without_it(on, off, reset_on):
    env_on, env_off = on[0], off
    plain = envs.make("walker", episode_length=EPISODE, energy_penalty=False)
    for env in (env_off, plain):  # off: the declarations of the walker before the field existed
        assert env.loop_inputs() == {} and loop_inputs_of(env) == {}
        assert env.step_metrics == STEP_METRICS and env.episode_stats == EPISODE_STATS
        assert "step_metrics" not in vars(env) and "episode_stats" not in vars(env)
        assert curricula_for(_config(), env, 1, None) == ()
    assert env_on.step_metrics == STEP_METRICS + ENERGY_METRICS
    assert env_on.episode_stats == EPISODE_STATS + ENERGY_STATS
    assert set(env_on.loop_inputs()) == {"penalty_coef"} and float(env_on.loop_inputs()["penalty_coef"]) == 0.0
    assert [type(c) for c in curricula_for(_config(), env_on, 1, None)] == [PenaltyOnset]
    # Bitwise: with the coefficient at its default 0 the penalised walker is the plain one, decision after decision
    # (steps of their own, compiled with XLA's optimisations on: a claim about optimised programs).
    s_on, s_off = reset_on(jax.random.PRNGKey(5)), jax.jit(env_off.reset)(jax.random.PRNGKey(5))
    np.testing.assert_array_equal(np.asarray(s_on.obs), np.asarray(s_off.obs))
    step_on, step_off = _stepper(env_on), _stepper(env_off)
    with optimised_compile():  # the first decision compiles both steps
        for k in jax.random.split(jax.random.PRNGKey(6), 6):
            u = jax.random.uniform(k, (8,), minval=-1.0, maxval=1.0)
            s_on, s_off = step_on(s_on, u), step_off(s_off, u)
            np.testing.assert_array_equal(np.asarray(s_on.obs), np.asarray(s_off.obs))
            assert np.asarray(s_on.reward).tobytes() == np.asarray(s_off.reward).tobytes()
            for key in STEP_METRICS:
                assert np.asarray(s_on.metrics[key]).tobytes() == np.asarray(s_off.metrics[key]).tobytes(), key
    assert plain.config == env_off.config  # naming the field False is building the walker without it


def test_the_env_contract_with_the_field_on(on, reset_on):
    """What tests/test_env_contract.py checks of registered envs (which run with the field off), for the field on:
    reset and step states share one structure, the loop input survives a step, the declared signals are there."""
    env, step = on
    s0 = reset_on(jax.random.PRNGKey(7))
    s1 = step(s0, ACTION)
    leaves = lambda s: jax.tree.leaves(jax.tree.map(lambda x: (jnp.shape(x), jnp.result_type(x)), s))  # noqa: E731
    assert jax.tree.structure(s0) == jax.tree.structure(s1) and leaves(s0) == leaves(s1)
    assert set(s1.info[LOOP]) == {"penalty_coef"} and float(s1.info[LOOP]["penalty_coef"]) == 0.0
    assert {"rng", "truncation", "t"} <= set(s1.info)
    signals = set(signals_of(episode_stats_of(env))) - {"reward", "length"}
    assert signals <= set(s1.metrics) and set(env.step_metrics) <= set(s0.metrics)
    assert {"energy", "energy_penalty"} <= {st.name for st in episode_stats_of(env)}


def _config():
    from sra.config import Config
    return Config(env="walker")


def test_field_validated_and_the_primitive_walker_unaffected():
    with pytest.raises(ValueError, match=r"energy_penalty must be True or False, got 'yes'"):
        WalkerConfig(energy_penalty="yes").validate()
    with pytest.raises(ValueError, match=r"energy_penalty.*true or false.*1"):
        envs.make_config("walker", energy_penalty=1)
    with pytest.raises(ValueError, match=r"energy_penalty=True: walker_primitives has no energy penalty.*valid: False"):
        envs.make_config("walker_primitives", energy_penalty=True)
    prim = envs.make("walker_primitives")
    assert set(prim.loop_inputs()) == {"goal_pending"}  # GoalTask's, through Walker.loop_inputs
    assert "energy" not in prim.step_metrics and "penalty_coef" not in loop_inputs_of(prim)


def test_the_study_record():
    s = study.get("walker_critical_period")
    assert s is wcp.STUDY and s.preset == "brax" and s.seeds == 20 and s.steps == wcp.STEPS > 2_000_000
    assert s.config == {"env": "walker", "rollout_length": 256, "env_overrides": (("energy_penalty", True),)}
    assert s.hyper == {"penalty": wcp.PENALTY} and wcp.PENALTY > 0
    table = s.learners(Hyper.create(), [0, 1], None)
    assert len(table.conditions) == 8 and table.size == 16
    np.testing.assert_array_equal(np.unique(np.asarray(table.hyper.onset)), [0, 4e5, 8e5, 2e6])
    np.testing.assert_allclose(np.unique(np.asarray(table.hyper.entropy_coef)), [0, 5e-3])
    wide = s.learners(Hyper.create(), [0], None, grid={"penalty": [0.01, 0.02]})  # the penalty as an axis
    np.testing.assert_allclose(np.unique(np.asarray(wide.hyper.penalty)), [0.01, 0.02])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("walker_cp") / "run"
    rc = train_main("--sweep", "walker_critical_period", "--seeds", ",".join(map(str, SEEDS)), "--steps", "512",
                    "--preset", "tiny", "--envs-per-learner", "1", "--updates-per-chunk", "1", "--onsets",
                    f"0,{ONSET}", "--env-set", "episode_length=64", "--out", str(out), "--no-progress")
    assert rc == 0
    with np.load(out / "metrics.npz") as data:
        metrics = {k: data[k] for k in data.files}
    return out, json.loads((out / "config.json").read_text()), metrics


def test_smoke_run_trains_the_penalised_walker_and_reports(run):
    out, spec, m = run
    names = [c["name"] for c in spec["conditions"]]
    assert spec["sweep"] == "walker_critical_period" and len(names) == 4
    assert spec["env_values"]["energy_penalty"] is True and spec["config"]["rollout_length"] == 256
    n, u = 8, 2
    for k in ("energy", "energy_penalty", "forward_velocity", "return"):
        assert m[k].shape == (n, u) and np.isfinite(m[k]).all(), k  # 64-decision episodes end in every update
    # The curriculum reached the walker: onset 0 pays the study's coefficient x the energy per decision all along;
    # onset 256 (the end of update 1) pays nothing in update 1 and the penalty in update 2.
    onset = m["onset"]
    np.testing.assert_allclose(m["penalty_coef"][onset == 0], wcp.PENALTY, rtol=1e-6)
    assert np.all(m["energy"] > 0)
    np.testing.assert_allclose(m["energy_penalty"][onset == 0], wcp.PENALTY * m["energy"][onset == 0], rtol=1e-4)
    late_start = m["energy_penalty"][onset == ONSET]
    assert np.all(late_start[:, 0] == 0) and np.all(late_start[:, 1] > 0)

    report = (out / "REPORT.md").read_text()
    assert report.startswith("# Locomotion critical period (walker_critical_period)")
    for name in names:
        assert f"| {name} |" in report, name
    assert "learner preset `tiny`" in report and "Smoke-sized run" in report
    assert "## Onsets compared" in report and "## Convergence of the late window" in report
    assert f"onset {ONSET} − onset 0" in report
    for f in ("fig_learners.png", "fig_curves.png"):
        assert (out / f).stat().st_size > 0 and f in report
    # The late values the report states are the learners' means over the last 20 % of updates.
    late = wcp.late_values(m["energy"])
    first = np.flatnonzero(m["condition"] == 0)
    assert f"{np.nanmean(late[first]):.3g} ± {np.nanstd(late[first], ddof=1):.2g}" in report


def test_the_committed_gpu_study_reanalyses_to_its_report(tmp_path):
    """results/walker_critical_period_gpu (160 learners, stopped at 3.5M of 4M steps) re-analyses to the committed
    REPORT.md, which says where the run stopped instead of calling it a smoke run."""
    import shutil
    src = pathlib.Path(__file__).resolve().parents[1] / "results" / "walker_critical_period_gpu"
    for name in ("config.json", "metrics.npz"):
        shutil.copy(src / name, tmp_path / name)
    wcp.analyse(str(tmp_path))
    report = (tmp_path / "REPORT.md").read_text()
    assert report == (src / "REPORT.md").read_text()
    assert "**Stopped at 3,507,200 of the planned 4,000,000 learner steps**" in report
    assert "Smoke-sized" not in report
