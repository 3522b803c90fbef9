"""The plasticity-preserving learner's switches (Config.layer_norm, Config.shrink_perturb with Hyper.shrink and
Hyper.perturb): off, they change nothing; on, they do what they say; and the plasticity studies run end to end.

The arm steps with its hand-derived dynamics (`dynamics='analytic'`, half MJX's compile time): these are tests of
the networks and the learner, not of the physics."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cli_helpers import optimised_compile
from sra import ppo, sweep
from sra.config import Config, Hyper, preset
from sra.loop import check_hyper

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

TINY_STEPS = 3 * 128  # 3 updates of 4 envs x 32 decisions
ANALYTIC = (("dynamics", "analytic"),)


def _run(h, seeds=(0, 1), **config):
    cfg, _ = preset("tiny", total_steps=TINY_STEPS, updates_per_chunk=3, env_overrides=ANALYTIC, **config)
    return sweep.run(cfg, sweep.grid(h, list(seeds)), None, progress=False).metrics


@pytest.fixture(scope="module")
def base():
    return preset("tiny")[1].replace(onset=jnp.float32(0.0))


# ------------------------------------------------------------------------------------------------ switches off
def test_both_switches_are_off_by_default_and_the_networks_keep_their_module_tree():
    cfg = Config()
    assert (cfg.layer_norm, cfg.shrink_perturb) == (False, False)
    h = Hyper.create()
    assert (float(h.shrink), float(h.perturb)) == (0.0, 0.0)
    nets = ppo.make_networks(preset("tiny")[0], 2)
    params = ppo.init_params(nets, jax.random.PRNGKey(0), 5)
    assert set(params.actor["params"]) == {"MLP_0", "log_std"}
    assert set(params.actor["params"]["MLP_0"]) == {"Dense_0", "Dense_1", "Dense_2"}  # what old checkpoints hold
    assert set(params.critic["params"]["MLP_0"]) == {"Dense_0", "Dense_1", "Dense_2"}


@pytest.fixture(scope="module")
def off_and_zero(base):
    """The program without the switch, and the one with it holding a shrink = perturb = 0 learner beside one with
    shrink-and-perturb on (3 updates each), compiled with XLA's optimisations on: the bitwise claim below is about
    optimised programs."""
    def run(conds, **config):  # the same 4-learner table size in both programs (vmap's width is the program's)
        cfg = preset("tiny", total_steps=TINY_STEPS, updates_per_chunk=3, env_overrides=ANALYTIC, **config)[0]
        return sweep.run(cfg, sweep.from_conditions(base, [0, 1], conds), None, progress=False).metrics
    with optimised_compile():
        off = run([{"name": "a"}, {"name": "b"}])
        mixed = run([{"name": "zero"}, {"name": "on", "shrink": 0.1, "perturb": 0.05}], shrink_perturb=True)
    return off, mixed


def test_shrink_perturb_at_zero_is_the_program_without_it_bit_for_bit(off_and_zero):
    off, mixed = off_and_zero
    assert set(off) == set(mixed)
    compared = 0
    for k, v in off.items():
        if np.asarray(v).ndim and np.asarray(v).shape[0] == 4:  # per-learner metrics [L, U]
            np.testing.assert_array_equal(mixed[k][:2], v[:2], err_msg=k)
            compared += 1
    assert compared >= 15
    # ...while the learners with it on, same seeds, in the same program, learn something else.
    assert not np.array_equal(mixed["value_loss"][2:], off["value_loss"][2:])
    np.testing.assert_array_equal(mixed["value_loss"][2:, 0], off["value_loss"][2:, 0])  # S&P acts after update 1


# ------------------------------------------------------------------------------------------------ layer norm
def test_layer_norm_normalises_each_hidden_layer_per_sample():
    cfg = preset("tiny", layer_norm=True)[0]
    nets = ppo.make_networks(cfg, 3)
    params = ppo.init_params(nets, jax.random.PRNGKey(1), 7)
    assert set(params.actor["params"]["MLP_0"]) == {"Dense_0", "LayerNorm_0", "Dense_1", "LayerNorm_1", "Dense_2"}
    obs = 3.0 * jax.random.normal(jax.random.PRNGKey(2), (64, 7)) + 1.0
    for net, p in ((nets.actor, params.actor), (nets.critic, params.critic)):
        _, inter = net.apply(p, obs, capture_intermediates=True)
        mlp = inter["intermediates"]["MLP_0"]
        for i in range(len(cfg.hidden_sizes)):
            h = np.asarray(mlp[f"LayerNorm_{i}"]["__call__"][0])
            assert h.shape == (64, cfg.hidden_sizes[i])
            np.testing.assert_allclose(h.mean(axis=-1), 0.0, atol=1e-5)
            np.testing.assert_allclose(h.var(axis=-1), 1.0, rtol=1e-3)
            d = np.asarray(mlp[f"Dense_{i}"]["__call__"][0])  # what went in was not normalised
            assert np.abs(d.var(axis=-1) - 1.0).max() > 0.1


def test_layer_norm_trains_and_differs_from_the_mlp(base, off_and_zero):
    ln = _run(base, layer_norm=True)
    assert np.isfinite(ln["value_loss"]).all() and np.isfinite(ln["policy_loss"]).all()
    assert not np.array_equal(ln["value_loss"], off_and_zero[0]["value_loss"][:2])


# ------------------------------------------------------------------------------------------------ the math
def _hand_params():
    k = jnp.arange(12, dtype=jnp.float32).reshape(3, 4) - 5.0
    layer = {"kernel": k, "bias": jnp.full((4,), 2.0)}
    return ppo.Params({"params": {"MLP_0": {"Dense_0": layer, "LayerNorm_0": {"scale": jnp.full((4,), 3.0),
                                                                              "bias": jnp.full((4,), -1.0)}},
                                  "log_std": jnp.full((2,), -0.8)}},
                      {"params": {"MLP_0": {"Dense_0": dict(layer)}}})


def _init_like(params):
    """What the initialisers give: kernels random (here ones, to see the noise term), LayerNorm scale 1, the rest 0."""
    def leaf(path, p):
        name = path[-1].key
        parent = path[-2].key if len(path) > 1 else ""
        if name == "kernel":
            return jnp.ones_like(p)
        return jnp.ones_like(p) if (name == "scale" and parent.startswith("LayerNorm")) else jnp.zeros_like(p)
    return jax.tree_util.tree_map_with_path(leaf, params)


def test_shrink_half_without_noise_halves_every_weight():
    params = _hand_params()
    out = ppo.shrink_perturb(params, _init_like(params), jnp.float32(0.5), jnp.float32(0.0))
    a, b = out.actor["params"], params.actor["params"]
    np.testing.assert_array_equal(a["MLP_0"]["Dense_0"]["kernel"], b["MLP_0"]["Dense_0"]["kernel"] / 2)
    np.testing.assert_array_equal(a["MLP_0"]["Dense_0"]["bias"], b["MLP_0"]["Dense_0"]["bias"] / 2)
    np.testing.assert_array_equal(a["log_std"], b["log_std"] / 2)
    np.testing.assert_array_equal(out.critic["params"]["MLP_0"]["Dense_0"]["kernel"],
                                  params.critic["params"]["MLP_0"]["Dense_0"]["kernel"] / 2)
    # A LayerNorm scale (init 1) is pulled halfway to 1, not to 0; its bias (init 0) halves.
    np.testing.assert_array_equal(a["MLP_0"]["LayerNorm_0"]["scale"], np.full(4, 2.0))
    np.testing.assert_array_equal(a["MLP_0"]["LayerNorm_0"]["bias"], np.full(4, -0.5))


def test_zero_shrink_and_perturb_is_the_identity_exactly():
    params = _hand_params()
    fresh = jax.tree.map(lambda p: 1e3 * jnp.ones_like(p), params)
    out = ppo.shrink_perturb(params, fresh, jnp.float32(0.0), jnp.float32(0.0))
    for x, y in zip(jax.tree.leaves(out), jax.tree.leaves(params)):
        np.testing.assert_array_equal(x, y)


def test_perturb_adds_noise_of_each_layers_init_scale():
    cfg = preset("tiny", hidden_sizes=(256, 256))[0]
    nets = ppo.make_networks(cfg, 4)
    obs = 64
    params = ppo.init_params(nets, jax.random.PRNGKey(0), obs)
    fresh = ppo.init_params(nets, jax.random.PRNGKey(1), obs)
    sigma = 0.3
    out = ppo.shrink_perturb(params, fresh, jnp.float32(0.0), jnp.float32(sigma))
    mlp = lambda p: p.actor["params"]["MLP_0"]  # noqa: E731
    # variance_scaling(scale, fan_in): Var = scale / fan_in; the mean layer has ML-Agents' scale 0.01.
    for layer, fan_in, scale in (("Dense_0", obs, 1.0), ("Dense_1", 256, 1.0), ("Dense_2", 256, 0.01)):
        noise = np.asarray(mlp(out)[layer]["kernel"] - mlp(params)[layer]["kernel"])
        assert noise.std() == pytest.approx(sigma * np.sqrt(scale / fan_in), rel=0.1), layer
        np.testing.assert_array_equal(mlp(out)[layer]["bias"], mlp(params)[layer]["bias"])  # init 0: no noise


# ------------------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize("field,value,match", [
    ("shrink", -0.1, r"Hyper.shrink=-0.1 must be in \[0, 1\]"),
    ("shrink", 1.5, r"Hyper.shrink=1.5 must be in \[0, 1\]"),
    ("perturb", -1.0, r"Hyper.perturb=-1 must be a finite number >= 0"),
    ("perturb", float("inf"), r"Hyper.perturb=inf must be a finite number >= 0"),
])
def test_bad_shrink_or_perturb_is_one_line_naming_the_value(field, value, match):
    cfg, h = preset("tiny", shrink_perturb=True)
    learners = sweep.grid(h, [0], **{field: [0.0, value]})
    with pytest.raises(ValueError, match=match) as err:
        check_hyper(cfg, learners.hyper)
    assert "\n" not in str(err.value)


def test_shrink_without_the_static_switch_is_refused():
    cfg, h = preset("tiny")
    with pytest.raises(ValueError, match="need Config.shrink_perturb=True"):
        check_hyper(cfg, sweep.grid(h, [0], shrink=[0.0, 1e-4]).hyper)
    with pytest.raises(ValueError, match="layer_norm must be True or False, got 'yes'"):
        preset("tiny", layer_norm="yes")


def test_grid_sets_shrink_and_old_learner_tables_load_with_zero():
    h = preset("tiny")[1]
    learners = sweep.grid(h, [0, 1], shrink=[0.0, 1e-4])
    assert np.asarray(learners.hyper.shrink).tolist() == pytest.approx([0.0, 0.0, 1e-4, 1e-4])
    assert [c["name"] for c in learners.conditions] == ["shrink=0", "shrink=0.0001"]
    data = json.loads(json.dumps(learners.to_json()))
    for k in ("shrink", "perturb"):
        data["hyper"].pop(k)  # a run directory written before the fields existed
    again = sweep.Learners.from_json(data)
    assert np.asarray(again.hyper.shrink).tolist() == [0.0] * 4
    assert np.asarray(again.hyper.perturb).tolist() == [0.0] * 4


# ------------------------------------------------------------------------------------------------ the studies
def test_the_plasticity_study_runs_end_to_end(tmp_path):
    """train.py --sweep plasticity_ln at the tiny preset, 2 seeds, 4 updates (16-decision episodes, so some end):
    the study's static config reaches
    the program (LayerNorm, the S&P switch, the unity env), the learner table holds both arms' onsets, and the
    analysis writes each arm's REPORT.md and PLASTICITY.md."""
    from cli_helpers import train_main
    from sweeps.plasticity import ARMS
    out = tmp_path / "pl"
    rc = train_main("--sweep", "plasticity_ln", "--preset", "tiny", "--seeds", "2", "--steps", "512",
                    "--env-set", "episode_length=16", "--env-set", "dynamics=analytic",
                    "--updates-per-chunk", "2", "--option", "shrink=0.01", "--option", "perturb=0.001",
                    "--out", str(out), "--no-progress")
    assert rc == 0
    spec = json.loads((out / "config.json").read_text())
    assert spec["config"]["layer_norm"] is True and spec["config"]["shrink_perturb"] is True
    assert spec["config"]["env_preset"] == "unity"
    names = [c["name"] for c in spec["conditions"]]
    assert names == [f"{arm}: onset {o}, β=5e-3" for arm in ARMS["plasticity_ln"] for o in ("0", "400K", "800K", "2M")]
    hyper = spec["learners"]["hyper"]
    assert sorted(set(hyper["shrink"])) == pytest.approx([0.0, 0.01])
    assert sorted(set(hyper["perturb"])) == pytest.approx([0.0, 0.001])
    assert [int(s) for s in spec["learners"]["seed"]] == [0, 1] * 8
    report = (out / "PLASTICITY.md").read_text()
    assert "| 2M |" in report and "closed by S&P" in report
    for arm in ARMS["plasticity_ln"]:
        arm_dir = tmp_path / f"pl_{arm}"
        assert (arm_dir / "REPORT.md").exists(), arm
        arm_spec = json.loads((arm_dir / "config.json").read_text())
        assert [c["name"] for c in arm_spec["conditions"]] == [f"onset {o}, β=5e-3"
                                                              for o in ("0", "400K", "800K", "2M")]
        assert arm_spec["env_values"]["isi"] == 833  # the unity preset's


def test_the_plasticity_options_are_checked():
    from sweeps.plasticity import STUDIES
    cfg, h = preset("tiny", env_preset="unity", shrink_perturb=True)
    study = STUDIES["plasticity_sp"]
    with pytest.raises(ValueError, match=r"--option shrink='lots' is not a number"):
        study.learners(h, [0], cfg, options={"shrink": "lots"})
    learners = study.learners(h, [0], cfg, options={"shrink": "2"})
    with pytest.raises(ValueError, match=r"Hyper.shrink=2 must be in \[0, 1\]"):
        check_hyper(cfg, learners.hyper)
    assert os.path.basename(study.module.replace(".", "/")) == "plasticity"
