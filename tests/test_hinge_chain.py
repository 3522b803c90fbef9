"""The arm's hand-derived dynamics (`sra.envs.hinge_chain`, env field `dynamics='analytic'`) against MuJoCo's C
implementation at random states and against MJX along a 1000-decision trajectory."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from sra import envs
from sra.envs.hinge_chain import HingeChain, cholesky_solve
from sra.envs.reacher import ReacherConfig, load_model

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


@pytest.fixture(scope="module")
def arm():
    m = load_model(ReacherConfig())
    return m, HingeChain(m)


def _random_state(m, rng):
    d = mujoco.MjData(m)
    d.qpos[:] = rng.uniform(-3, 3, m.nq)
    d.qvel[:] = rng.uniform(-6, 6, m.nv)
    d.xfrc_applied[1:, :3] = rng.uniform(-5, 5, (m.nbody - 1, 3))
    d.xfrc_applied[1:, 3:] = rng.uniform(-50, 50, (m.nbody - 1, 3))
    return d


def _f32(x):
    return jnp.asarray(x, jnp.float32)


def test_kinematics_mass_matrix_and_forces_equal_mujocos(arm):
    m, chain = arm
    rng = np.random.default_rng(0)
    forces = jax.jit(chain.forces)
    kinematics = jax.jit(chain.kinematics)
    for _ in range(8):
        d = _random_state(m, rng)
        mujoco.mj_forward(m, d)
        kin = kinematics(_f32(d.qpos))
        for name in ("xpos", "xquat", "xipos", "xanchor", "xaxis"):
            np.testing.assert_allclose(kin[name], getattr(d, name), atol=1e-5, err_msg=name)
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, mass)
        got_m, got_f = forces(_f32(d.qpos), _f32(d.qvel), _f32(d.xfrc_applied))
        # float32 against MuJoCo's float64: relative to the largest entry.
        np.testing.assert_allclose(got_m, mass, atol=1e-6 * np.abs(mass).max())
        # qfrc_smooth = applied (xfrc) - damping - bias (gravity, Coriolis, centrifugal).
        np.testing.assert_allclose(got_f, d.qfrc_smooth, atol=2e-6 * np.abs(d.qfrc_smooth).max())
        assert np.abs(d.qfrc_bias).max() > 1.0  # the states exercise the bias force, not only gravity


def test_filled_kinematics_equal_mjxs():
    """What the analytic decision writes into the physics state after its last step: every field of
    `mjx.kinematics` (bodies, inertial frames, joints, geoms, sites)."""
    from mujoco import mjx
    env = envs.make("sequential_reacher", dynamics="analytic")
    data = jax.jit(env.reset)(jax.random.PRNGKey(0)).pipeline_state  # compiled: MJX op by op is ~4x slower
    fill = jax.jit(env._chain.fill_kinematics)
    kinematics = jax.jit(mjx.kinematics)
    for qpos in np.random.default_rng(3).uniform(-3, 3, (4, 4)):
        ref = kinematics(env.mjx_model, data.replace(qpos=_f32(qpos)))
        got = fill(data, _f32(qpos))
        for name in ("xpos", "xquat", "xmat", "xipos", "ximat", "xanchor", "xaxis", "geom_xpos", "geom_xmat",
                     "site_xpos", "site_xmat"):
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), atol=3e-6, err_msg=name)


def test_euler_step_equals_mujocos(arm):
    m, chain = arm
    rng = np.random.default_rng(1)
    step = jax.jit(chain.step)
    for _ in range(8):
        d = _random_state(m, rng)
        q, qd = step(_f32(d.qpos), _f32(d.qvel), _f32(d.xfrc_applied))
        mujoco.mj_step(m, d)  # Euler, damping implicit
        np.testing.assert_allclose(q, d.qpos, atol=1e-5)
        np.testing.assert_allclose(qd, d.qvel, atol=1e-4 * max(1.0, np.abs(d.qvel).max()))


def test_unrolled_cholesky_solves():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(4, 4))
    a = a @ a.T + 4 * np.eye(4)
    b = rng.normal(size=4)
    x = cholesky_solve([[_f32(v) for v in row] for row in a], [_f32(v) for v in b])
    np.testing.assert_allclose(np.asarray(jnp.stack(x)), np.linalg.solve(a, b), rtol=1e-5)


def test_each_decision_of_a_trajectory_equals_mjxs():
    """From every state of a 1000-decision MJX trajectory under random actions, one decision with each physics:
    joints, velocities and the observation (velocities up to ~30) within 1e-4 of max(1, |value before the decision|,
    |value after it|), the reward within 1e-4 of max(1, |reward|); and against float64 MuJoCo from the same states,
    the analytic velocities are as close as MJX's own float32 ones (free-running, the chaotic arm would part, as two
    MJX paths do). The goal reacher's arm is the same code (`sra.envs.reacher.Arm`). The scale counts the value
    before the decision because a float32 step's rounding follows the magnitudes it handles: a joint braked from 7 to
    0.06 rad/s carries the error of 7's arithmetic. Against the result alone the largest error was 1.2e-5 under jax
    0.10.2 but 1.0e-4 under 0.11.2 (an Intel Xeon, optimised) and 1.3e-4 under 0.12.1 (-O0; each version's
    trajectory, and so its worst decision, is another), all within 2.3e-5 of this scale (2026-12-25)."""
    reference, analytic = envs.make("sequential_reacher"), envs.make("sequential_reacher", dynamics="analytic")
    actions = jax.random.uniform(jax.random.PRNGKey(1), (1000, 4), minval=-1.0, maxval=1.0)

    @jax.jit
    def both(key):
        def body(state, action):
            nxt = reference.step(state, action)
            return nxt, (state, nxt)
        _, (states, ref) = jax.lax.scan(body, reference.reset(key), actions)
        return states, ref, jax.vmap(analytic.step)(states, actions)

    states, ref, got = both(jax.random.PRNGKey(0))
    assert float(jnp.abs(ref.pipeline_state.qvel).max()) > 1.0  # the arm swings
    for a, b, before, what in ((ref.pipeline_state.qpos, got.pipeline_state.qpos, states.pipeline_state.qpos, "qpos"),
                               (ref.pipeline_state.qvel, got.pipeline_state.qvel, states.pipeline_state.qvel, "qvel"),
                               (ref.obs, got.obs, states.obs, "obs"), (ref.reward, got.reward, ref.reward, "reward")):
        err = jnp.abs(a - b) / jnp.maximum(jnp.maximum(jnp.abs(a), jnp.abs(before)), 1.0)
        assert float(err.max()) < 1e-4, f"{what}: max error {float(err.max()):.2e} over 1000 decisions"

    m, cfg = reference.mj_model, reference.config
    d = mujoco.MjData(m)
    err_mjx, err_analytic = 0.0, 0.0
    for i in range(0, 1000, 10):
        d.qpos[:], d.qvel[:] = states.pipeline_state.qpos[i], states.pipeline_state.qvel[i]
        torque = np.clip(np.asarray(actions[i], np.float64), -1, 1) * cfg.torque_scale
        d.xfrc_applied[:] = 0.0
        d.xfrc_applied[1, 3:5], d.xfrc_applied[2, 3:5] = torque[:2], torque[2:]
        for _ in range(cfg.substeps):
            mujoco.mj_step(m, d)
            pairs = d.qvel.reshape(2, 2)
            norm = np.linalg.norm(pairs, axis=-1, keepdims=True)
            d.qvel[:] = (pairs * np.minimum(1.0, cfg.max_angular_velocity / np.maximum(norm, 1e-12))).reshape(4)
        err_mjx = max(err_mjx, np.abs(np.asarray(ref.pipeline_state.qvel[i]) - d.qvel).max())
        err_analytic = max(err_analytic, np.abs(np.asarray(got.pipeline_state.qvel[i]) - d.qvel).max())
    assert err_mjx > 0 and err_analytic < max(3 * err_mjx, 1e-5), (err_analytic, err_mjx)


def test_models_it_cannot_simulate_are_refused_and_the_field_is_checked():
    walker = envs.make("walker").mj_model
    with pytest.raises(ValueError, match="actuators"):
        HingeChain(walker)
    with pytest.raises(ValueError, match=r"dynamics must be one of mjx, analytic, got 'fast'"):
        envs.make_config("sequential_reacher", dynamics="fast")
    assert envs.make("goal_reacher", dynamics="analytic")._chain is not None
