"""PPO pieces: GAE against a plain loop, and probe envs that prove the whole learner correct."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sra import ppo
from sra.config import preset
from sra.loop import make_train

import probe_envs  # noqa: F401  (registers the probe envs)

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


def gae_reference(rewards, values, next_values, dones, terminations, gamma, lam):
    T, B = rewards.shape
    adv = np.zeros((T, B))
    for b in range(B):
        running = 0.0
        for t in reversed(range(T)):
            nv = 0.0 if terminations[t, b] else next_values[t, b]
            delta = rewards[t, b] + gamma * nv - values[t, b]
            running = delta + gamma * lam * (0.0 if dones[t, b] else running)
            adv[t, b] = running
    return adv


def test_gae_matches_python_loop_with_truncation():
    rng = np.random.default_rng(0)
    T, B = 37, 5
    rewards = rng.normal(size=(T, B))
    values = rng.normal(size=(T, B))
    next_values = np.concatenate([values[1:], rng.normal(size=(1, B))])
    dones = rng.random((T, B)) < 0.15
    terminations = dones & (rng.random((T, B)) < 0.5)  # the rest of the dones are truncations
    # On a truncated step next_value is V(final obs), not V(reset obs).
    next_values = np.where(dones & ~terminations, rng.normal(size=(T, B)) + 3.0, next_values)
    adv, ret = jax.jit(ppo.compute_gae)(*(jnp.asarray(x, jnp.float32) for x in
                                           (rewards, values, next_values, dones, terminations)), 0.99, 0.9)
    want = gae_reference(rewards, values, next_values, dones, terminations, 0.99, 0.9)
    np.testing.assert_allclose(adv, want, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(ret, want + values, rtol=1e-4, atol=1e-4)


def test_gaussian_log_prob_and_entropy():
    from scipy import stats
    x, mean, log_std = np.array([0.3, -1.2]), np.array([0.1, 0.5]), np.array([-0.2, 0.4])
    want = stats.norm(mean, np.exp(log_std)).logpdf(x).sum()
    assert float(ppo.gaussian_log_prob(x, mean, log_std)) == pytest.approx(want, rel=1e-5)
    want_h = stats.norm(mean, np.exp(log_std)).entropy().mean()
    assert float(ppo.gaussian_entropy(jnp.asarray(log_std))) == pytest.approx(want_h, rel=1e-5)


def test_schedules_decay_linearly_like_mlagents():
    cfg, h = preset("tiny", schedule_steps=1000)
    s0 = ppo.schedules(cfg, h, 0)
    s_half = ppo.schedules(cfg, h, 500)
    s_end = ppo.schedules(cfg, h, 5000)
    assert float(s0["learning_rate"]) == pytest.approx(3e-4)
    assert float(s_half["learning_rate"]) == pytest.approx(1.5e-4, rel=1e-3)
    assert float(s_end["learning_rate"]) == pytest.approx(1e-10, abs=1e-9)
    assert float(s_half["clip_eps"]) == pytest.approx(0.15, rel=1e-4)
    assert float(s_end["entropy_coef_now"]) == pytest.approx(1e-5, rel=1e-4)


def test_brax_conventions():
    """The four switches of the 'brax' preset, each against its definition."""
    cfg, h = preset("brax")
    assert (cfg.action_transform, cfg.advantage_norm, cfg.entropy_reduce, cfg.schedule) == (
        "tanh", "minibatch", "sum", "constant")
    raw = jnp.asarray([-10.0, -0.5, 0.0, 2.0, 4.0])
    np.testing.assert_allclose(ppo.to_env_action(cfg, raw), np.tanh(raw), rtol=1e-6)
    np.testing.assert_allclose(ppo.to_env_action(preset("mlagents")[0], raw), [-1, -0.5 / 3, 0, 2 / 3, 1], rtol=1e-6)
    log_std = jnp.asarray([-0.2, 0.4, 0.1, 0.0])
    assert float(ppo.gaussian_entropy(log_std, "sum")) == pytest.approx(4 * float(ppo.gaussian_entropy(log_std)))
    for steps in (0, 10 ** 6, 10 ** 9):  # constant: the initial values, however far into training
        s = ppo.schedules(cfg, h, steps)
        assert float(s["learning_rate"]) == pytest.approx(3e-4)
        assert float(s["clip_eps"]) == pytest.approx(0.2) and float(s["entropy_coef_now"]) == pytest.approx(5e-3)


def test_minibatch_advantage_norm_makes_the_loss_scale_free():
    """Per-minibatch normalisation: the loss of a*adv + b (a > 0) equals that of adv; without it, it does not."""
    rng = np.random.default_rng(0)
    n, obs_size = 64, 37
    mb = ppo.Batch(*(jnp.asarray(x, jnp.float32) for x in (
        rng.normal(size=(n, obs_size)), rng.normal(size=(n, 4)), rng.normal(size=n) - 5.0, rng.normal(size=n),
        rng.normal(size=n), rng.normal(size=n))))
    shifted = mb._replace(advantages=7.0 * mb.advantages + 3.0)
    losses = {}
    for norm in ("minibatch", "buffer"):
        cfg = preset("tiny", advantage_norm=norm)[0]
        nets = ppo.make_networks(cfg, 4)
        learner = ppo.init_learner(nets, jax.random.PRNGKey(0), obs_size)
        losses[norm] = [float(ppo.loss_fn(learner.params, nets, learner, b, 0.2, 0.0, 0.5)[1]["policy_loss"])
                        for b in (mb, shifted)]
    assert losses["minibatch"][0] == pytest.approx(losses["minibatch"][1], rel=1e-4)
    assert abs(losses["buffer"][0] - losses["buffer"][1]) > 0.1


def _train_probe(env, steps=6000, **fields):
    hyper = {k: fields.pop(k) for k in list(fields) if k in ("gamma",)}
    cfg, h = preset("tiny", env=env, total_steps=steps, num_envs=8, rollout_length=16, minibatch_size=32,
                    num_epochs=4, hidden_sizes=(16, 16), schedule_steps=10 ** 9, **fields)
    h = h.replace(**{k: jnp.float32(v) for k, v in {"learning_rate": 3e-3, "entropy_coef": 0.0, **hyper}.items()})
    tr = make_train(cfg)
    state, metrics = jax.jit(tr.train)(h, jax.random.PRNGKey(0))
    return tr, state


def _values(tr, state, obs):
    norm = ppo.normalize(tr.nets, state.learner, jnp.asarray(obs, jnp.float32))
    return np.asarray(ppo.value(tr.nets, state.learner.params, norm))


def test_probe_constant_value():
    tr, state = _train_probe("probe_value")
    assert _values(tr, state, [[1.0, 0.0]])[0] == pytest.approx(1.0, abs=0.05)


def test_probe_discount():
    tr, state = _train_probe("probe_discount", steps=12000, gamma=0.9)
    v = _values(tr, state, [[1.0, 0.0], [0.0, 1.0]])
    assert v[1] == pytest.approx(1.0, abs=0.08)
    assert v[0] == pytest.approx(0.9, abs=0.08)


@pytest.mark.parametrize("transform", ["clip", "tanh"])
def test_probe_best_action(transform):
    tr, state = _train_probe("probe_action", steps=12000, action_transform=transform)
    obs = jnp.asarray([[1.0, 1.0], [-1.0, 1.0]])
    norm = ppo.normalize(tr.nets, state.learner, obs)
    mean, _ = ppo.policy(tr.nets, state.learner.params, norm)
    assert float(mean[0, 0]) > 0.3 and float(mean[1, 0]) < -0.3


def test_probe_time_limit_bootstraps():
    tr, state = _train_probe("probe_timelimit", steps=12000, gamma=0.5)
    # 1 / (1 - 0.5) = 2 with bootstrapping through the time limit; 1 if it were treated as terminal.
    assert _values(tr, state, [[1.0, 0.0]])[0] == pytest.approx(2.0, abs=0.15)


def test_a_quick_compile_module_compiles_with_optimisations_off_and_its_subprocesses_too():
    assert jax.config.read("jax_disable_most_optimizations")  # conftest.py's quick_compile marker took effect
    assert os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS") == "1"
