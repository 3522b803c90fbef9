"""The SAGG study on the goal-conditioned arm end to end (smoke size): seven conditions in one program, held-out
success saved per learner and evaluation, the oracle's goals all reachable, the report's learner-level claims.

Compiles one tiny program (7 learners) and its evaluation, the arm on its hand-derived dynamics
(`--env-set dynamics=analytic`, half MJX's compile time: the study's plumbing, not the physics, is tested here)."""

import re

import numpy as np
import pytest

from sweeps import sagg_reacher
from cli_helpers import train_main

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sagg_reacher") / "run"
    rc = train_main("--sweep", "sagg_reacher", "--seeds", "1", "--preset", "tiny", "--steps", "512",
                    "--env-set", "episode_length=8", "--env-set", "dynamics=analytic", "--out", str(out),
                    "--no-progress")
    assert rc == 0
    with np.load(out / "metrics.npz") as data:
        metrics = {k: data[k] for k in data.files}
    return out, metrics


def test_every_condition_in_one_program_with_held_out_success(run):
    out, m = run
    names = [c["name"] for c in sagg_reacher.CONDITIONS]
    assert m["condition"].tolist() == list(range(len(names)))
    evals = m["eval_success"]
    assert evals.shape[0] == len(names)
    finite = evals[:, np.isfinite(evals).all(0)]
    assert finite.shape[1] >= 1 and np.all((finite >= 0) & (finite <= 1))
    # The oracle draws only reachable goals; uniform over the box does not.
    oracle, uniform = names.index("oracle"), names.index("uniform")
    np.testing.assert_array_equal(m["goal_reachable_frac"][oracle], 1.0)
    assert np.all(m["goal_reachable_frac"][uniform] < 1.0)


def test_report_states_learner_level_claims(run):
    out, m = run
    report = (out / "REPORT.md").read_text()
    for name in [c["name"] for c in sagg_reacher.CONDITIONS]:
        assert f"| {name} |" in report
    claims = [ln for ln in report.splitlines() if ln.startswith("- (")]
    assert len(claims) == len(sagg_reacher.CLAIMS)
    for line in claims:  # one learner per condition: nothing can be tested, and the report says so
        assert re.search(r"\*\*(untested|held|not shown|reversed)\*\*", line), line
    assert "smoke test of the pipeline, not evidence either way" in report
    assert (out / "fig_eval_success.png").exists()


def test_a_slimmed_run_reanalyses_to_the_same_report(run, tmp_path):
    """`sagg_reacher.slim` (what the committed results keep: metrics.npz's ANALYSED columns, each condition's first
    learner's trees) leaves all the analysis reads: a slimmed copy re-analyses to the same REPORT.md and figures."""
    import shutil
    out, m = run
    copy = tmp_path / "run"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("checkpoints"))
    assert sagg_reacher.slim(str(copy)) > 0
    with np.load(copy / "metrics.npz") as data:
        kept = {k for k in data.files if data[k].ndim == 2}
    assert kept == set(sagg_reacher.ANALYSED) and len(m) > len(kept) + 10  # the PPO diagnostics are gone
    sagg_reacher.analyse(str(copy))
    assert (copy / "REPORT.md").read_text() == (out / "REPORT.md").read_text()
    figures = sorted(p.name for p in out.glob("fig_*.png"))
    assert figures and sorted(p.name for p in copy.glob("fig_*.png")) == figures
