"""The sagg_walker study (sweeps/sagg_walker.py): its learner table, its held-out goals, and one tiny run through
`train.py --sweep sagg_walker` (4 conditions x 2 seeds x 2 updates of 2 envs x 16 primitives, one chunk per
update, primitives of a quarter period) whose run directory and REPORT.md are checked against metrics.npz."""

import contextlib
import io
import json
import re

import numpy as np
import pytest
from scipy import stats

from cli_helpers import train_main
from sra import envs
from sra.config import Config, Hyper
from sra.loop import cached_trainer
from sra import study
from sweeps import sagg_walker

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

SEEDS = (0, 1)
NAMES = ["SAGG-RIAC", "uniform", "fixed targets", "McSAGG"]
SHORT_OMEGA = 8 * np.pi
"""The smoke run's primitives last a quarter period (25 physics steps instead of 100): what this module checks is
the study's plumbing, not what a 1-s gait reaches, and the period's physics steps were most of the run's time."""
FIGURES = ("fig_reachable.png", "fig_eval_error.png", "fig_mcsagg.png", "fig_regions.png", "fig_maps.png")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sagg_walker") / "run"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = train_main("--sweep", "sagg_walker", "--seeds", ",".join(map(str, SEEDS)), "--steps", "64", "--preset",
                        "tiny", "--envs-per-learner", "2", "--rollout-length", "16", "--minibatch-size", "16",
                        "--updates-per-chunk", "1", "--env-set", f"omega={SHORT_OMEGA}", "--out", str(out),
                        "--no-progress")
    assert rc == 0, printed.getvalue()[-2000:]
    with np.load(out / "metrics.npz") as data:
        metrics = {k: data[k] for k in data.files}
    spec = json.loads((out / "config.json").read_text())
    return out, spec, metrics, printed.getvalue()


def _late(rows):
    """Independent of the study's helper: each learner's mean over the last 20% (at least one) of its values."""
    out = []
    for r in rows:
        v = r[~np.isnan(r)]
        out.append(v[len(v) - max(1, int(round(0.2 * len(v)))):].mean())
    return np.asarray(out)


def test_registered_with_four_conditions_in_one_program():
    assert study.get("sagg_walker") is sagg_walker.STUDY
    cfg = sagg_walker.STUDY.config
    assert cfg["env"] == "walker_primitives" and cfg["goals"] == "switch" and cfg["maturation"] is True
    table = sagg_walker.STUDY.learners(Hyper.create(), list(SEEDS), None)
    assert [c["name"] for c in table.conditions] == NAMES
    np.testing.assert_array_equal(table.condition, np.repeat(np.arange(4), 2))
    np.testing.assert_array_equal(table.seed, np.tile(SEEDS, 4))
    h = table.hyper
    # Config.SWITCH_SAMPLERS = (sagg, uniform, fixed); only McSAGG's clock limits its joints.
    np.testing.assert_array_equal(np.asarray(h.goal_sampler), [0, 0, 1, 1, 2, 2, 0, 0])
    np.testing.assert_array_equal(np.asarray(h.maturation), [0, 0, 0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(np.asarray(h.penalty), 0.0)


def test_held_out_goals_inside_the_ellipse_fixed_and_off_the_targets():
    wc = envs.make_config("walker_primitives")
    goals = sagg_walker.held_out_goals(wc)
    assert goals.shape == (32, 2) and goals.dtype == np.float32
    np.testing.assert_array_equal(goals, sagg_walker.held_out_goals(envs.make_config("walker_primitives")))
    semi = np.asarray([wc.reach_displacement, wc.reach_heading])
    rho = np.linalg.norm(goals / semi, axis=1)
    assert rho.max() <= 0.8 + 1e-6 and rho.min() >= 0.2 - 1e-6
    assert len(np.unique(goals.round(5), axis=0)) == 32
    targets = envs.make("walker_primitives").fixed_targets()
    dist = np.linalg.norm(goals[:, None] - targets[None], axis=-1)
    assert dist.min() > 2.5 * wc.success_radius  # 0.254: no held-out goal is a fixed target or near one
    # The set follows the env's reach estimate.
    small = envs.make_config("walker_primitives", reach_displacement=0.5, reach_heading=1.0)
    np.testing.assert_allclose(sagg_walker.held_out_goals(small), goals * [0.5, 0.5], rtol=1e-6)


def test_run_directory_metrics_and_snapshots(run):
    out, spec, m, _ = run
    assert spec["sweep"] == "sagg_walker" and [c["name"] for c in spec["conditions"]] == NAMES
    assert spec["config"]["env"] == "walker_primitives" and spec["config"]["goals"] == "switch"
    for f in ("REPORT.md", "progress.csv") + FIGURES:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    n, u = 8, 2
    for k in ("eval_error", "eval_closest", "goal_reachable_frac", "competence", "psi", "range_proximal"):
        assert m[k].shape == (n, u) and np.all(np.isfinite(m[k])), k
    cond = m["condition"]
    # Fixed targets all lie inside the reachable ellipse; the clock limits only McSAGG's joints.
    np.testing.assert_array_equal(m["goal_reachable_frac"][cond == 2], 1.0)
    np.testing.assert_array_equal(m["range_proximal"][cond != 3], 1.0)
    assert np.all(m["range_proximal"][cond == 3] < 1.0) and np.all(m["range_distal"][cond == 3] < 1.0)
    assert np.all(m["goal_leaves"][cond == 2, -1] == 4) and np.all(m["goal_leaves"][cond != 2, -1] > 4)

    config = Config.from_json(spec["config"])
    test_goals = sagg_walker.held_out_goals(cached_trainer(config).env.config)
    snaps = sorted((out / "snapshots").glob("tree_*.npz"))
    assert [p.name for p in snaps] == ["tree_000001.npz", "tree_000002.npz"]
    for col, path in enumerate(snaps):
        with np.load(path) as s:
            np.testing.assert_array_equal(s["test_goals"], test_goals)
            assert s["eval_error"].shape == (n, 32) and s["bounds"].shape[0] == n and s["bounds"].shape[-1] == 2
            assert int(s["update"]) == col + 1 and int(s["learner_steps"]) == (col + 1) * config.buffer_size
            # The metric is the mean over the held-out goals of the per-goal errors the snapshot keeps.
            np.testing.assert_allclose(s["eval_error"].mean(-1), m["eval_error"][:, col], rtol=1e-5)
            leaves = s["is_leaf"].sum(-1)
            np.testing.assert_array_equal(leaves, m["goal_leaves"][:, col])


def test_the_loops_goal_bookkeeping_on_the_walker(run):
    """The goal-conditioned loop's bookkeeping on the primitive walker, through `train.py` (one attempt and one
    episode per decision, every outcome reaching the sampler, the reward the competence), on this module's run."""
    _, spec, m, printed = run
    assert "goals within reach" in printed, printed[-2000:]  # the goal curriculum's end-of-run summary
    config = Config.from_json(spec["config"])
    per_update = config.num_envs * config.rollout_length
    np.testing.assert_array_equal(m["attempts"], per_update)
    np.testing.assert_array_equal(m["episodes"], per_update)
    np.testing.assert_array_equal(m["goal_points"], np.cumsum(m["attempts"], axis=1))
    assert np.all(m["attempts_dropped"] == 0) and np.all(m["reset_misses"] == 0) and np.all(m["nonfinite_env"] == 0)
    assert np.all((m["competence"] >= -1) & (m["competence"] <= 0))
    np.testing.assert_allclose(m["return"], m["competence"], rtol=1e-5)  # the reward is the competence
    drawn = m["condition"] != 2  # fixed targets all lie within reach
    assert np.all((m["goal_reachable_frac"][drawn] > 0) & (m["goal_reachable_frac"][drawn] < 1))
    for k in ("policy_loss", "value_loss", "policy_entropy", "distance_moved"):
        assert np.all(np.isfinite(m[k])), k


def _row(report, name):
    line = next(ln for ln in report.splitlines() if ln.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_report_numbers_match_the_metrics(run):
    out, _, m, _ = run
    report = (out / "REPORT.md").read_text()
    cond = m["condition"]
    for i, name in enumerate(NAMES):
        cells = _row(report, name)
        sel = cond == i
        assert cells[1] == str(int(sel.sum()))
        for cell, key in zip(cells[2:5], ("goal_reachable_frac", "competence", "eval_error")):
            late = _late(m[key][sel])
            assert cell == f"{late.mean():.3f} ± {late.std():.3f}", (name, key, cell)
        assert cells[5] == f"{m['goal_leaves'][sel][:, -1].mean():.1f}"

    claims = {"(a)": ("SAGG-RIAC", "uniform", "goal_reachable_frac"),
              "(c)": ("McSAGG", "SAGG-RIAC", "eval_error")}
    for tag, (a, b, key) in claims.items():
        va, vb = _late(m[key][cond == NAMES.index(a)]), _late(m[key][cond == NAMES.index(b)])
        t = stats.ttest_ind(va, vb, equal_var=False)
        line = next(ln for ln in report.splitlines() if ln.startswith(f"- {tag}"))
        assert f"{a} {va.mean():.3f} vs {b} {vb.mean():.3f} (Welch t = " in line, line
        got = re.search(r"Welch t = (-?[\d.]+), p = ([\d.e-]+)\)", line)
        # float64 statistics of float32 late values: the last printed digit of p may differ
        np.testing.assert_allclose([float(got.group(1)), float(got.group(2))], [t.statistic, t.pvalue], rtol=0.02,
                                   atol=0.006)
        assert re.search(r"\*\*(held|not shown|reversed)\*\*", line)
        assert "95 % CI [" in line and "detectable at 80 % power" in line

    standing = np.linalg.norm(sagg_walker.held_out_goals(envs.make_config("walker_primitives")), axis=1).mean()
    assert f"standing still scores {standing:.3f}" in report
    chance = re.search(r"lands inside it with probability (\d\.\d+)", report).group(1)
    assert abs(float(chance) - 0.25) < 0.005  # π·1·2 / (4·2π)
    assert f"ψ at the end: {m['psi'][cond == 3][:, -1].mean():.3f}" in report
    # A 2-update run must say that it shows nothing.
    assert "smoke test of the pipeline, not evidence either way" in report
    assert "has not learnt to walk to goals yet" in report
    for f in FIGURES:
        assert f"]({f})" in report
