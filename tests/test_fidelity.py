"""The faithful reacher (issue 12): ISI carry-over, the constant hand observation, ML-Agents' onset gating, traced
env fields, calibration of each preset against FIDELITY.md, and old run directories."""

import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sra.envs as envs
from sra import sweep
from sra.config import Config, Hyper, preset
from sra.envs.wrappers import wrap_for_training
from sra.curricula import penalty_coefficients

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


# --------------------------------------------------------------------------------------------- carry-over
@pytest.fixture(scope="module")
def carry_over_stack():
    env = envs.make("sequential_reacher", "paper", episode_length=10, isi=400, touch_radius=1e-3)
    w = wrap_for_training(env, 2)
    return env, jax.jit(w.reset), jax.jit(w.step)


def _stepped_to_episode_end(stack, carry: bool):
    """Two envs, 10-decision episodes, no touches (tiny radius); env 0 is put 7 decisions into an ISI of 100 at
    the episode's last decision, env 1 is not in an ISI. Returns (the state before, after that decision). The
    carry-over is set as a learner's traced env field (`with_params`, as the loop installs `Hyper.env`), so both
    settings step one compiled program; test_a_learner_with_traced_env_fields_equals_the_static_program holds
    traced fields to the static config."""
    env, reset, step = stack
    s = reset(jax.random.split(jax.random.PRNGKey(3), 2))
    s = jax.vmap(env.with_params, in_axes=(0, None))(s, {"isi_carry_over": float(carry)})
    for _ in range(9):
        s = step(s, jnp.full((2, 4), 0.7))
    s = s.replace(info=dict(s.info, isi_left=jnp.asarray([7, 0], jnp.int32)))
    return env, s, step(s, jnp.full((2, 4), 0.7))


@pytest.mark.parametrize("carry", [True, False])
def test_isi_carries_over_the_reset_and_only_the_arm_resets(carry_over_stack, carry):
    env, before, after = _stepped_to_episode_end(carry_over_stack, carry)
    assert np.all(np.asarray(after.done) == 1.0)  # the time limit ended both episodes
    # The arm is reset (hanging at rest), the clock restarts, in both envs.
    np.testing.assert_allclose(np.asarray(after.pipeline_state.qpos), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(after.pipeline_state.qvel), 0.0, atol=1e-6)
    assert np.all(np.asarray(after.info["t"]) == 0)
    # Env 0's ISI runs on (7 - 1 decisions left) with the ISI flag up; env 1 starts with a target: no leak.
    left = np.asarray(after.info["isi_left"])
    assert left.tolist() == ([6, 0] if carry else [0, 0])
    assert np.asarray(after.obs)[:, 36].tolist() == ([1.0, 0.0] if carry else [0.0, 0.0])
    # The targets are the fresh episode's draws (OnEpisodeBegin redraws active and next).
    assert np.all(np.asarray(after.info["active"]) != np.asarray(after.info["next"]))


def test_carried_isi_blocks_touches_then_the_next_target_appears():
    """A touch radius that covers the rest position: a carried ISI blocks the touch until it ends."""
    env = envs.make("sequential_reacher", "paper", episode_length=5, isi=4 * 8, touch_radius=10.0)
    w = wrap_for_training(env, 1)
    s = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), 1))
    step = jax.jit(w.step)
    touched, isi = [], []
    for _ in range(15):
        s = step(s, jnp.zeros((1, 4)))
        touched.append(float(s.metrics["touched"][0]))
        isi.append(float(s.obs[0, 36]))
    # Touch at decision 1, ISI for 8 decisions (across the reset after decision 5), touch again at decision 10.
    assert touched == [1.0] + [0.0] * 8 + [1.0] + [0.0] * 5
    assert isi[:8] == [1.0] * 8 and isi[8] == 0.0


# --------------------------------------------------------------------------------------------- hand obs
def test_constant_hand_observation_is_the_forearm_frame_offset():
    """`paper` (the true hand) and `unity` (the constant hand) differ only in traced fields: both through one
    compiled step, unity's values installed as a learner's (test_a_learner_with_traced_env_fields_equals_the_static_program
    holds traced fields to the static config)."""
    from sra.envs.reacher import TRACED_PARAMS, encode_params
    env = envs.make("sequential_reacher", "paper")
    unity = dataclasses.asdict(envs.make_config("sequential_reacher", "unity"))
    assert unity["hand_obs"] == "constant" and env.config.hand_obs == "true"
    paper = dataclasses.asdict(env.config)
    assert {k for k in paper if paper[k] != unity[k]} <= set(TRACED_PARAMS)  # the one program is unity's too
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    action = jnp.asarray([0.9, -0.4, 0.6, 0.8])
    for constant in (False, True):
        s = reset(jax.random.PRNGKey(0))
        if constant:
            s = env.with_params(s, encode_params({k: unity[k] for k in TRACED_PARAMS}))
        for _ in range(5):
            s = step(s, action)
        hand = np.asarray(env.hand_position(s))
        if not constant:
            np.testing.assert_allclose(np.asarray(s.obs[29:32]), hand, atol=1e-6)
        else:
            local = np.asarray(env.mj_model.site_pos[env.mj_model.site("hand").id])
            np.testing.assert_allclose(np.asarray(s.obs[29:32]), local, atol=1e-6)
            assert np.linalg.norm(hand - local) > 1.0  # the arm moved, the observation did not


# --------------------------------------------------------------------------------------------- onset gating
def test_gating_waits_for_min_lesson_length_episodes_and_each_env_switches_at_its_episode_start():
    h = Hyper.create(onset=0.0, penalty=0.5, onset_gating=1.0, min_lesson_length=100.0)
    current = jnp.asarray([0.0, 0.0, 0.0], jnp.float32)
    starting = jnp.asarray([True, False, True])
    # Fewer than 100 finished episodes: no env switches, even at its episode start.
    np.testing.assert_array_equal(penalty_coefficients(current, starting, 10**6, 99, h), [0.0, 0.0, 0.0])
    # From 100 on, only envs at an episode start take the new value; the others keep theirs.
    np.testing.assert_array_equal(penalty_coefficients(current, starting, 10**6, 100, h), [0.5, 0.0, 0.5])
    # The onset (in learner steps) still has to be reached.
    late = h.replace(onset=jnp.float32(2e6))
    np.testing.assert_array_equal(penalty_coefficients(current, starting, 10**6, 500, late), [0.0, 0.0, 0.0])
    # Ungated: every env, at once, from the onset.
    free = h.replace(onset_gating=jnp.float32(0.0))
    np.testing.assert_array_equal(penalty_coefficients(current, starting, 0, 0, free), [0.5, 0.5, 0.5])


def test_gated_onset_zero_on_a_tiny_run():
    """4 envs x 8-decision episodes, 32-decision rollouts: 16 episodes per update. Gated onset 0 with
    min_lesson_length 40 starts lesson 2 in update 3 (40 episodes end at decision 80); ungated in update 1."""
    # The arm on its hand-derived dynamics (half MJX's compile time): this is the curriculum's timing, not physics.
    cfg, h = preset("tiny", total_steps=4 * 128, env_overrides=(("episode_length", 8), ("dynamics", "analytic")))
    h = h.replace(onset=jnp.float32(0.0), min_lesson_length=jnp.float32(40.0))
    learners = sweep.grid(h, [0], onset_gating=[0.0, 1.0])
    res = sweep.run(cfg, learners, None, progress=False)
    lesson = res.metrics["lesson"]
    assert lesson[0].tolist() == [2.0, 2.0, 2.0, 2.0]
    assert lesson[1].tolist() == [1.0, 1.0, 2.0, 2.0]
    # Before the switch the gated learner pays nothing for moving.
    assert res.metrics["penalty_coef"][1, :2].tolist() == [0.0, 0.0]


# --------------------------------------------------------------------------------------------- traced = static
@pytest.fixture(scope="module")
def traced_vs_static():
    # Both programs on the arm's hand-derived dynamics (half MJX's compile time; the claim is traced = static).
    over = (("episode_length", 40), ("touch_radius", 9.5), ("isi", 30), ("dynamics", "analytic"))
    out = {}
    for name, env_preset, cond in (("static", "unity", {}), ("traced", "paper", {"env_preset": "unity"})):
        cfg, h = preset("tiny", total_steps=3 * 128, env_preset=env_preset, env_overrides=over)
        learners = sweep.from_conditions(h.replace(onset=jnp.float32(0.0)), [0, 1], [dict(name="x", **cond)],
                                         config=cfg)
        out[name] = sweep.run(cfg, learners, None, progress=False).metrics
    return out


def test_a_learner_with_traced_env_fields_equals_the_static_program(traced_vs_static):
    a, b = traced_vs_static["static"], traced_vs_static["traced"]
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert np.nansum(a["touches"]) > 0  # the comparison covers touches and the ISI


def test_conditions_with_env_fields_validate():
    cfg, h = preset("tiny")
    with pytest.raises(ValueError, match="episode_length.*cannot vary per learner"):
        sweep.from_conditions(h, [0], [{"name": "x", "env": {"episode_length": 3}}], config=cfg)
    with pytest.raises(ValueError, match="hand_obs must be one of true, constant"):
        sweep.from_conditions(h, [0], [{"name": "x", "env": {"hand_obs": "sometimes"}}], config=cfg)
    learners = sweep.from_conditions(h, [0, 1], [{"name": "a", "env_preset": "unity"}, {"name": "b"}], config=cfg)
    # Every learner carries every traced field; the condition without env fields gets the static config's.
    assert learners.hyper.env["isi"].tolist() == [833.0, 833.0, 4167.0, 4167.0]
    assert learners.hyper.env["hand_obs"].tolist() == [1.0, 1.0, 0.0, 0.0]
    again = sweep.Learners.from_json(json.loads(json.dumps(learners.to_json())))
    assert again.hyper.env["isi"].tolist() == learners.hyper.env["isi"].tolist()


# --------------------------------------------------------------------------------------------- calibration
# Measured with sra.calibrate (seed 0; random: 16 envs x 2 episodes, scripted: 4 envs x 2 episodes), per episode:
# (return, touches, penalty). A preset that drifts from these values fails here. One entry has three measured values:
# unity/scripted's 8 episodes give penalty 0.430 (return 3.550) on some machines and 0.402 (3.596) on others with the
# same code and packages (0.430 under mujoco 4.1.0 and on 2026-12-21's AMD EPYC with avx512 under 4.2.0; 0.402 on
# 2026-12-20's machine and in CI under 4.2.0; 0.443 (3.565) under the suite's XLA flags since 2026-12-24, see
# conftest.py; 0.416 (3.556) with XLA's optimisations off, as this module compiles since its quick_compile marker): the
# scripted controller's trajectory in one episode diverges from float-level differences of the compiled program
# (touches 4.5 in every case). realtime/scripted has two: (10.16, 11.625, 0.204) under jax 0.10.2 on the development
# machines and in CI, and (10.397, 11.875, 0.2085) under jax 0.11.2 on an Intel Xeon (the GPU machine's CPUs,
# 2026-12-25: two touches more in 8 episodes; on another such host the same code gave the first). It must match one
# of them.
CALIBRATION = {
    ("paper", "random"): (-0.927, 0.375, 1.198),
    ("paper", "scripted"): (0.641, 1.0, 0.282),
    ("unity", "random"): (-0.792, 0.5625, 1.198),
    ("unity", "scripted"): ((3.596, 4.5, 0.402), (3.550, 4.5, 0.430), (3.565, 4.5, 0.443), (3.556, 4.5, 0.416)),
    ("realtime", "random"): (0.227, 0.719, 0.299),
    ("realtime", "scripted"): ((10.16, 11.625, 0.204), (10.397, 11.875, 0.2085)),
}


@pytest.mark.parametrize("preset_name", ["paper", "unity", "realtime"])
def test_calibration_of_each_preset(preset_name):
    from sra.calibrate import FIDELITY_RANDOM, calibrate
    runs = {}
    for policy, n_envs in (("random", 16), ("scripted", 4)):
        c = runs[policy] = calibrate(preset_name, policy, envs_=n_envs, episodes=2)
        want = CALIBRATION[(preset_name, policy)]
        modes = want if isinstance(want[0], tuple) else (want,)
        got = (c.ret, c.touches, c.penalty)
        assert any(got == pytest.approx(m, rel=0.02, abs=0.01) for m in modes), (policy, c, modes)
    # Against FIDELITY.md's random-policy table (one 32-env episode there; seed noise ~0.2 touches).
    fid = {"paper": "isi 4167, penalty per physics step", "unity": "isi 833, penalty per physics step",
           "realtime": "realtime"}[preset_name]
    ret, touches, penalty = FIDELITY_RANDOM[fid]
    c = runs["random"]  # the same 16-env, 2-episode random run as above
    assert c.penalty == pytest.approx(penalty, rel=0.1) and abs(c.touches - touches) < 0.4
    assert abs(c.ret - ret) < 0.35
    # Standing still scores 0 under every preset: the trap a penalised learner can fall into.
    still = calibrate(preset_name, "still", envs_=2, episodes=1)
    assert still.ret == 0.0 and still.touches == 0.0


def test_presets_share_one_calibration_program_per_policy_and_size():
    """The presets differ only in traced fields, so the three are one compiled program per policy and env count
    (the same numbers as a program per preset, bit for bit, when this was written); an override of a static field
    is a program of its own."""
    from sra import calibrate as C
    before = C._program.cache_info().currsize
    for preset in ("paper", "unity", "realtime"):  # the `still` runs above compiled at most this one program
        C.calibrate(preset, "still", envs_=2, episodes=1)
    assert C._program.cache_info().currsize - before <= 1
    assert C._static_and_traced("sequential_reacher", "unity", {})[0] == ()
    assert C._static_and_traced("sequential_reacher", "paper", {"episode_length": 20})[0] == (("episode_length", 20),)


# --------------------------------------------------------------------------------------------- old runs
def test_an_old_results_directory_loads_with_its_old_values():
    spec = json.load(open(os.path.join(ROOT, "results", "critical_period_cpu", "config.json")))
    cfg = Config.from_json(spec["config"])
    v = cfg.env_values()
    assert (cfg.env_preset, v["isi"], v["move_penalty_per"], v["isi_carry_over"]) == ("realtime", 250, "decision",
                                                                                       False)
    unity = Config.from_json(json.load(open(os.path.join(ROOT, "results", "critical_period_unity_cpu",
                                                         "config.json")))["config"])
    assert (unity.env_values()["isi"], unity.env_values()["move_penalty_per"]) == (42, "physics_step")
    assert Config.from_json(cfg.to_json()) == cfg  # a new config.json round-trips without the legacy mapping
    from sra.analysis import load_run
    from sra.analysis.report import _env_values
    run = load_run(os.path.join(ROOT, "results", "critical_period_cpu"))
    assert "isi 250" in _env_values(run.config) and "before the presets were renamed" in _env_values(run.config)


def test_isi_distance_is_pooled_over_isi_decisions_so_episodes_without_an_isi_do_not_count_as_zero():
    from sra.envs.base import episode_stats_of
    from sra.loop import _summarize
    env = envs.make("sequential_reacher")
    stats = [s for s in episode_stats_of(env) if s.name != "length"]
    done = jnp.asarray([[1.0, 1.0]])  # [T=1, B=2]: both envs finish an episode
    metrics = {"nonfinite": jnp.zeros((1, 2))}
    for s in stats:
        if s.pooled:
            metrics[f"ep_{s.name}_num"] = jnp.zeros((1, 2))
            metrics[f"ep_{s.name}_den"] = jnp.zeros((1, 2))
        else:
            metrics[f"ep_{s.name}"] = jnp.zeros((1, 2))
    # Env 0 spent 2 ISI decisions at distance 5 from the optimum; env 1 had no ISI at all (it never touched).
    metrics["ep_isi_distance_to_optimal_num"] = jnp.asarray([[10.0, 0.0]])
    metrics["ep_isi_distance_to_optimal_den"] = jnp.asarray([[2.0, 0.0]])
    traj = {"done": done, "reward": jnp.zeros((1, 2)), "metrics": metrics}
    learn = {k: jnp.float32(0.0) for k in ("policy_loss", "value_loss")}
    out = _summarize(traj, learn, jnp.int32(2), stats)
    assert float(out["isi_distance_to_optimal"]) == 5.0  # not 2.5
    metrics["ep_isi_distance_to_optimal_den"] = jnp.zeros((1, 2))
    assert np.isnan(float(_summarize(traj, learn, jnp.int32(2), stats)["isi_distance_to_optimal"]))


# --------------------------------------------------------------------------------------------- the split
def test_the_split_writes_each_groups_own_env_values(tmp_path):
    """A multi-group run (one program: the static env is `paper`'s; the unity group's learners carry ISI 833 and
    the constant hand as traced values) splits into directories whose config.json and REPORT.md state each group's
    own values — not the first group's, which is what the split once wrote for every group."""
    from sra.analysis import make_fake_run
    from sweeps.fidelity import split
    run = make_fake_run(tmp_path / "fidelity", onsets=(0, 400_000), entropies=(5e-3, 5e-3), seeds=2,
                        steps=200_000)
    spec = json.loads((run / "config.json").read_text())
    spec["env_values"] = dataclasses.asdict(envs.make_config("sequential_reacher", "paper"))  # the static program's
    for i, cond in enumerate(spec["conditions"]):
        group = "paper" if i < 2 else "unity"
        cond.update(group=group, env_preset=group, name=f"{group}: {cond['name']}")
    (run / "config.json").write_text(json.dumps(spec))
    arrays = dict(np.load(run / "metrics.npz"))
    unity = arrays["condition"] >= 2
    arrays["env_isi"] = np.where(unity, 833.0, 4167.0)
    arrays["env_hand_obs"] = np.where(unity, 1.0, 0.0)  # the traced encoding: 0 true, 1 constant
    np.savez(run / "metrics.npz", **arrays)
    out = split(str(run), str(tmp_path), analyse=True)
    assert set(out) == {"paper", "unity"}
    for group, isi, hand in (("paper", 4167, "true"), ("unity", 833, "constant")):
        config = json.loads(open(os.path.join(out[group], "config.json")).read())
        assert (config["env_values"]["isi"], config["env_values"]["hand_obs"]) == (isi, hand), group
        assert config["env_preset"] == group
        report = open(os.path.join(out[group], "REPORT.md")).read()
        assert f"Env: ISI {isi} physics steps, {hand} hand observation." in report
        assert f"isi {isi}," in report and f"hand_obs {hand}," in report and "contradicted" not in report
