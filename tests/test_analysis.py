"""sra.analysis: statistics against scipy/numpy, episode-weighted binning, the late window, the report, the CLI."""

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sra.analysis import (
    RunFormatError,
    UnknownMetricError,
    analyze,
    bin_updates,
    compute_results,
    findings,
    late_window,
    load_run,
    make_fake_run,
    split_half_sds,
    summarize,
    welch,
)
from sra.analysis.figures import FIGURES
from sra.analysis.findings import HELD, NOT_HELD, NOT_TESTABLE
from sra.analysis.report import FIGURE_DIR, SECTIONS
from sra.analysis.synthetic import LEVEL_STILL

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """4 onsets × 2 entropies × 3 seeds, the full 6M budget, data shaped like the paper's findings."""
    return make_fake_run(tmp_path_factory.mktemp("paper"), seeds=3, profile="paper")


@pytest.fixture(scope="module")
def paper_report(paper_run):
    return analyze(paper_run)


# --- statistics ---------------------------------------------------------------------------------------------


def test_split_half_recovers_known_sds():
    rng = np.random.default_rng(1)
    narrow, wide = rng.normal(0, 1, 400), rng.normal(5, 3, 400)
    sd_narrow, sd_wide = split_half_sds(narrow, 100, rng=0), split_half_sds(wide, 100, rng=0)
    assert sd_narrow.shape == sd_wide.shape == (200,)
    assert sd_narrow.mean() == pytest.approx(1.0, abs=0.1)
    assert sd_wide.mean() == pytest.approx(3.0, abs=0.3)
    test = welch(sd_wide, sd_narrow)
    assert test.t > 50 and test.p < 1e-10


def test_split_half_sds_are_sds_of_halves():
    x = np.array([0.0, 1.0, 5.0, 11.0])
    half_sds = {round(float(np.std(pair, ddof=1)), 12) for pair in itertools.combinations(x, 2)}
    sds = split_half_sds(x, 50, rng=3)
    assert {round(float(s), 12) for s in sds} <= half_sds
    # each split's two halves are complementary: the SD pair (first, second) must come from a partition
    partitions = {
        (round(float(np.std(a, ddof=1)), 12), round(float(np.std(np.setdiff1d(x, a), ddof=1)), 12))
        for a in itertools.combinations(x, 2)
    }
    assert set(zip(np.round(sds[:50], 12), np.round(sds[50:], 12))) <= partitions


def test_split_half_seeded():
    x = np.random.default_rng(0).normal(size=101)
    np.testing.assert_array_equal(split_half_sds(x, rng=7), split_half_sds(x, rng=7))
    assert not np.array_equal(split_half_sds(x, rng=7), split_half_sds(x, rng=8))
    assert np.isnan(split_half_sds([1.0, 2.0, np.nan], 10)).all()  # too few samples to split


def test_welch_matches_scipy_and_satterthwaite():
    rng = np.random.default_rng(2)
    a, b = rng.normal(0.5, 0.1, 30), rng.normal(0.3, 0.4, 50)
    ours = welch(np.append(a, np.nan), b)  # NaNs are dropped
    ref = stats.ttest_ind(a, b, equal_var=False)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    dof = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    assert ours.t == pytest.approx(ref.statistic, rel=1e-12)
    assert ours.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert ours.df == pytest.approx(dof, rel=1e-12)
    assert (ours.n_a, ours.n_b) == (30, 50)
    assert ours.favours_a() and not ours.favours_b()
    assert not welch([1.0], b).valid


# --- summaries ----------------------------------------------------------------------------------------------


def test_binning_weights_by_episodes():
    steps = np.array([20, 40, 50, 60, 80, 100])
    values = np.array([[1.0, 3.0, 9.0, np.nan, 2.0, 4.0]])
    episodes = np.array([[1.0, 3.0, 0.0, 5.0, 2.0, 2.0]])  # update at 50 ends bin 0 but has no episodes
    bin_end, binned = bin_updates(values, steps, 50, episodes)
    np.testing.assert_array_equal(bin_end, [50.0, 100.0])
    np.testing.assert_allclose(binned, [[(1 * 1 + 3 * 3) / 4, (2 * 2 + 4 * 2) / 4]])
    _, unweighted = bin_updates(values, steps, 50)
    np.testing.assert_allclose(unweighted, [[13 / 3, 3.0]])
    _, empty = bin_updates(values, steps, 50, np.zeros_like(episodes))
    assert np.isnan(empty).all()


def test_late_window_is_the_papers_20_summaries(paper_run):
    run = load_run(paper_run)
    summary = summarize(run)
    window = late_window(run, summary=summary)
    assert not run.partial and not window.scaled
    np.testing.assert_allclose(window.bin_end, 5e6 + 5e4 * np.arange(1, 21))
    assert window.values["return"].shape == (run.n_learners, 20)
    cond = run.conditions[0]
    assert window.by_condition("return")[cond.index].shape == (3, 20)
    assert window.samples("return", cond).size == 60
    np.testing.assert_allclose(window.learner_means("return", cond), window.values["return"][cond.learners].mean(1))


def test_late_window_scales_for_short_and_partial_runs(tmp_path):
    short = load_run(make_fake_run(tmp_path / "short", steps=1_200_000))
    window = late_window(short)
    assert window.scaled and not short.partial
    assert window.end == short.steps_reached and window.start == pytest.approx(short.steps_reached * 5 / 6)
    assert "scaled" in window.note
    partial = load_run(make_fake_run(tmp_path / "partial", updates=150))
    assert partial.partial and late_window(partial).scaled and "partial run" in late_window(partial).note


# --- report, findings, figures ------------------------------------------------------------------------------


def test_report_has_every_section_and_figure(paper_report):
    out = paper_report.parent
    text = paper_report.read_text()
    for section in SECTIONS:
        assert section in text
    for name in FIGURES.values():
        png = out / FIGURE_DIR / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert f"]({FIGURE_DIR}/{name})" in text
    assert "paper SD" in text and "t(396) = 522.94" in text and "0.72" in text  # the paper's numbers beside ours
    assert "| partial | no |" in text
    # the pooled tests are labelled as the paper's, pseudo-replicated, and never give the verdict column
    assert "pseudo-replicated" in text and "| finding | verdict (learners) | detectable at 80 % power |" in text
    assert "Env: env values not recorded." in text  # a synthetic run records no env


@pytest.fixture(scope="module")
def paper_run_20(tmp_path_factory):
    """The paper-like profile at 20 seeds: enough learners for learner-level verdicts."""
    return make_fake_run(tmp_path_factory.mktemp("paper20"), seeds=20, profile="paper")


def test_findings_hold_on_paper_like_data(paper_run_20):
    found = findings(compute_results(load_run(paper_run_20)))
    verdicts = {f.key: f.verdict for f in found}
    assert verdicts == dict.fromkeys(verdicts, "held") and len(verdicts) == 6
    assert {f.key: f.verdict_pooled for f in found} == dict.fromkeys(verdicts, "held")  # the paper's method agrees


def test_findings_flip_when_data_contradict_the_paper(tmp_path):
    run = load_run(make_fake_run(tmp_path, seeds=20, profile="contradict"))
    found = {f.key: f for f in findings(compute_results(run))}
    for key in ("reward", "variability", "slower", "centering", "centering_curriculum"):
        assert found[key].status == NOT_HELD and found[key].verdict == "not held: reversed in every check", key
    assert found["bimodal"].status != HELD  # no still learners anywhere
    still = [c for c in found["bimodal"].checks if "still fraction" in c.text]
    assert [c.status for c in still] == [NOT_HELD, NOT_HELD]


def test_a_still_group_at_every_onset_does_not_hold_finding_3(tmp_path):
    """The paper's contrast is still learners at onsets 0 and 2M and none at 400K/800K: with the same still fraction
    at every onset (as the faithful task at size) finding 3 is not held, and says what it excludes."""
    res = compute_results(load_run(make_fake_run(tmp_path, seeds=20, profile="level", rng=2)))
    finding = next(f for f in findings(res) if f.key == "bimodal")
    assert finding.status == NOT_HELD and finding.verdict.startswith("not held: a difference ≥ ")
    still = [c for c in finding.checks if "still fraction" in c.text]
    assert len(still) == 2  # one per β
    for check in still:
        n_still = round(20 * LEVEL_STILL)
        assert f"{2 * n_still} of 40 ({n_still} at 0, {n_still} at 2M) vs {2 * n_still} of 40" in check.text
        assert check.status == NOT_HELD and check.verdict.startswith("not held: an excess ≥ ")
        assert check.excluded > 0 and "Fisher's exact p = 1.000" in check.verdict
    reachers = [c for c in finding.checks if "reaching" in c.text]
    assert all("still learners excluded: 6 of 20 at 0, 12 of 40" in c.text for c in reachers)  # like with like


def test_nulls_at_small_n_are_not_testable(paper_run):
    """3 learners per condition cannot detect a difference of one learner SD: a null there is 'not testable at this
    n', never 'not held'."""
    found = findings(compute_results(load_run(paper_run)))
    for f in found:
        for c in f.checks:
            assert c.status in (HELD, NOT_TESTABLE) or c.verdict.startswith("not held: reversed"), c.verdict
    assert any(c.verdict.startswith("not testable at this n") for f in found for c in f.checks)


def test_convergence_flags_end_points_of_rising_curves(tmp_path):
    """Synthetic curves approach their final values as 1 − exp(−t/τ) with τ = steps / 6: at 1.2M steps with a
    budget of 6M (τ = 1M) they are still rising in the late window, and every reward check says so."""
    rising = compute_results(load_run(make_fake_run(tmp_path / "rising", seeds=20, steps=6_000_000, updates=59,
                                                    entropies=(5e-3,))))
    slopes = [rising.slope("return", c) for c in rising.conditions]
    assert all(s.low > 0 for s in slopes)
    reward = next(f for f in findings(rising) if f.key == "reward")
    assert reward.n_unconverged == len(reward.checks) and "end points of unconverged curves" in reward.checks[0].convergence


def test_results_reproducible_by_seed(paper_run):
    run = load_run(paper_run)
    a, b, c = (compute_results(run, seed=s) for s in (0, 0, 1))
    cond = run.conditions[0].index
    np.testing.assert_array_equal(a.split_half["return"][cond], b.split_half["return"][cond])
    assert not np.array_equal(a.split_half["return"][cond], c.split_half["return"][cond])


def test_fine_onset_grid_and_partial_run(tmp_path):
    grid = make_fake_run(tmp_path / "grid", onsets=np.arange(0, 3_000_001, 100_000), entropies=(5e-3,), seeds=2,
                         steps=600_000)  # fmt: skip
    text = analyze(grid).read_text()
    assert "Late window scaled" in text and (grid / FIGURE_DIR / FIGURES["onset_curve"]).is_file()
    partial = make_fake_run(tmp_path / "partial", onsets=(0, 400_000), entropies=(0.0,), seeds=2, updates=100)
    text = analyze(partial, tmp_path / "out", figures=False).read_text()  # the text alone: no figures drawn
    assert "Partial run" in text and "Not drawn for this report" in text and not (tmp_path / "out" / FIGURE_DIR).exists()


def test_coinciding_conditions_are_not_testable(tmp_path, paper_run_20):
    """Conditions that are one program under the run's budget (config.json's `coinciding_conditions`, as a sweep
    records them): a check between two of them reads "not testable: a and b are the same program under this budget
    (why)", never held, not held or reversed; checks against conditions outside the group stay as they were, a set
    contrast whose sides hold the same programs is not testable, and the report names the groups at its top."""
    import re
    import shutil
    from sra.analysis.io import RECORDED_ONLY, coinciding_conditions
    for name in ("config.json", "metrics.npz"):
        shutil.copy(paper_run_20 / name, tmp_path / name)
    config = json.loads((tmp_path / "config.json").read_text())
    names = [c["name"] for c in config["conditions"]]  # onset0_beta0, onset400K_beta0, ..., onset2M_beta5e-3
    late = [n for n in names if n.endswith("_beta0") and not n.startswith("onset0_")]
    config["coinciding_conditions"] = [late, [n for n in names if n.endswith("_beta5e-3")]]
    (tmp_path / "config.json").write_text(json.dumps(config))
    before = {f.key: f for f in findings(compute_results(load_run(paper_run_20)))}
    res = compute_results(load_run(tmp_path))
    assert [names for names, _ in res.coinciding] == [tuple(g) for g in config["coinciding_conditions"]]
    after = {f.key: f for f in findings(res)}
    inside = re.compile(r"^β=0: .*?onset (400K|800K|2M) − onset (400K|800K|2M) \(claim")
    n_inside = n_all = 0
    for key, f in after.items():
        for old, new in zip(before[key].checks, f.checks, strict=True):
            if inside.search(new.text) or new.text.startswith("β=5e-3:"):  # two conditions of one group
                n_inside += bool(inside.search(new.text))
                n_all += new.text.startswith("β=5e-3:")
                assert new.status == NOT_TESTABLE and new.passed is None and new.pooled is None, new.verdict
                assert re.fullmatch(r"not testable: onset\S+( and|,) .+ are the same program under this budget "
                                    rf"\({RECORDED_ONLY}\)", new.verdict), new.verdict
            else:
                assert (new.status, new.verdict) == (old.status, old.verdict), (key, new.text)
    assert n_inside == 6 and n_all == 14  # β=0: 400K/800K vs 2M in findings 1, 4, 6; β=5e-3: every comparison
    assert after["reward"].verdict == ("held (2 of 8 checks testable; 6 compare conditions that are the same program "
                                       "under this budget)")
    assert after["slower"].verdict == "not testable: the compared conditions are the same program under this budget"
    still = next(c for c in after["bimodal"].checks if c.text.startswith("β=0: still fraction"))
    assert still.status == HELD and still.text.endswith(
        "under this budget onset2M_beta0 is the same program as onset400K_beta0 and onset800K_beta0, so the contrast "
        "rests on the other conditions")
    text = analyze(tmp_path, figures=False).read_text()  # the report's text is what this test reads
    top = text[:text.index("## Run")]
    assert "**Coinciding conditions:** 7 of 8 conditions are the same program" in top
    assert f"> - `onset400K_beta0`, `onset800K_beta0`, `onset2M_beta0`: {RECORDED_ONLY}" in top
    rows = [ln for ln in text.splitlines() if ln.startswith("| 0 | onset ")]  # the reward table's β=0 pairs
    assert len(rows) == 6 and all(ln.endswith("| not testable: the same program |") == ("onset 0 |" not in ln)
                                  for ln in rows), rows
    # Without a record: worked out from the run's config (old layouts that cannot be read count as none).
    assert coinciding_conditions({}) == () and coinciding_conditions({"coinciding_conditions": []}) == ()
    assert coinciding_conditions({"config": {"env": "nowhere"}, "learners": {"seed": [0]}}) == ()
    assert coinciding_conditions({"coinciding_conditions": [["a", "b"]]}) == ((("a", "b"), RECORDED_ONLY),)


# --- bad input ------------------------------------------------------------------------------------------------


def test_bad_input_names_the_path(tmp_path, paper_run):
    with pytest.raises(RunFormatError, match="does not exist"):
        load_run(tmp_path / "nowhere")
    (tmp_path / "no_npz").mkdir()
    (tmp_path / "no_npz" / "config.json").write_text((paper_run / "config.json").read_text())
    with pytest.raises(RunFormatError, match=r"no_npz/metrics\.npz"):
        load_run(tmp_path / "no_npz")
    (tmp_path / "no_npz" / "metrics.npz").write_bytes(b"not a zip file")
    with pytest.raises(RunFormatError, match="not an .npz archive"):
        load_run(tmp_path / "no_npz")
    arrays = dict(np.load(paper_run / "metrics.npz"))
    del arrays["touches"]
    np.savez(tmp_path / "no_npz" / "metrics.npz", **arrays)
    with pytest.raises(RunFormatError, match="touches"):
        load_run(tmp_path / "no_npz")
    with pytest.raises(UnknownMetricError, match="'speed'.*available"):
        load_run(paper_run).metric("speed")
    config = json.loads((paper_run / "config.json").read_text())
    config["conditions"] = config["conditions"][:2]
    (tmp_path / "no_npz" / "config.json").write_text(json.dumps(config))
    np.savez(tmp_path / "no_npz" / "metrics.npz", **dict(np.load(paper_run / "metrics.npz")))
    with pytest.raises(RunFormatError, match="not an index"):
        load_run(tmp_path / "no_npz")


def test_loader_accepts_the_training_codes_layout(tmp_path, paper_run):
    """Extra [L] arrays (the learner table's `penalty`) and conditions that omit an unswept field load."""
    arrays = dict(np.load(paper_run / "metrics.npz"))
    arrays["penalty"] = np.full(arrays["condition"].shape, 1e-3)
    np.savez_compressed(tmp_path / "metrics.npz", **arrays)
    config = json.loads((paper_run / "config.json").read_text())
    for cond in config["conditions"]:
        del cond["entropy_coef"]
    (tmp_path / "config.json").write_text(json.dumps(config))
    run = load_run(tmp_path)
    assert "penalty" in run.learner_extras and "penalty" not in run.metrics
    assert [c.entropy_coef for c in run.conditions] == pytest.approx([0.0] * 4 + [5e-3] * 4)
    assert run.conditions[5].label == "onset 400K, β=5e-3"


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "sra.analysis", *map(str, args)], cwd=REPO, capture_output=True, text=True, timeout=60
    )


def test_cli(tmp_path, paper_run, capsys):
    """The entry point as a user runs it (a process of its own), the report alone (`--no-figures`: paper_report
    draws every figure through the same `analyze`); its errors (test_cli_errors_are_one_line_with_exit_2 has the
    flag errors) as one line."""
    out = tmp_path / "out"
    ok = _cli(paper_run, "--out", out, "--window", "5e6:6e6", "--seed", "3", "--no-figures")
    assert ok.returncode == 0, ok.stderr
    assert str(out / "REPORT.md") in ok.stdout and (out / "REPORT.md").is_file()
    assert "Not drawn for this report" in (out / "REPORT.md").read_text() and not (out / FIGURE_DIR).exists()
    missing = _cli(tmp_path / "nowhere")
    assert missing.returncode == 2
    assert str(tmp_path / "nowhere") in missing.stderr and "Traceback" not in missing.stderr
    from sra.analysis.__main__ import main
    assert main([str(paper_run), "--out", str(out), "--metrics", "approx_kl,speed", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "'speed'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("args, says", [
    (["--splitz", "3"], "unknown flag --splitz (did you mean --splits?)"),
    (["--window", "6e6"], "argument --window: expected START:END in learner steps"),
    (["--seed", "abc"], "argument --seed: invalid int value: 'abc'"),
    (["--splits", "0"], "--splits must be at least 1, got 0"),
])
def test_cli_errors_are_one_line_with_exit_2(args, says, tmp_path, capsys, monkeypatch):
    """sra-analyse's bad flags and values: one line naming the fix and a --help pointer, exit 2, no usage block."""
    from sra.analysis.__main__ import main
    monkeypatch.setattr(sys, "argv", ["/venv/bin/sra-analyse"])
    with pytest.raises(SystemExit) as exited:
        main([str(tmp_path), *args])
    captured = capsys.readouterr()
    assert exited.value.code == 2 and captured.out == ""
    assert captured.err.startswith("sra-analyse: error: ") and says in captured.err, captured.err
    assert len(captured.err.strip().splitlines()) == 1 and "usage:" not in captured.err
    assert captured.err.rstrip().endswith("(sra-analyse --help lists the flags)")


def test_committed_results_reanalyse_identically(tmp_path):
    """A committed results directory's REPORT.md is what the analysis makes of its metrics today (only the run
    directory's path differs)."""
    import shutil
    src = Path(__file__).resolve().parents[1] / "results" / "critical_period_unity_cpu"
    for name in ("config.json", "metrics.npz"):
        shutil.copy(src / name, tmp_path / name)
    report = analyze(tmp_path).read_text().splitlines()
    committed = (src / "REPORT.md").read_text().splitlines()
    strip = lambda lines: [ln for ln in lines if not ln.startswith("| run directory") and not ln.startswith("# ")]  # noqa: E731
    assert strip(report) == strip(committed)


def test_one_seed_per_condition_reports_without_warnings(tmp_path):
    # A one-seed sweep (`--seeds 1`, as a first tiny try) has no spread per condition: its report says "–" for
    # the SDs, and neither the analysis nor numpy prints "Degrees of freedom <= 0" warnings after the run.
    import warnings
    run = make_fake_run(tmp_path, seeds=1, profile="paper")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        text = analyze(run).read_text()
    assert "learner SDs – vs –" in text


def test_slimmed_tree_snapshots_load_at_full_size(tmp_path):
    """sra.analysis.goals.slim_snapshots keeps the trees of some learners (to commit a large run): loading gives every
    per-learner array back at the run's learner count, the kept rows exactly, the others NaN / False / -1, and the
    rest of a snapshot (held-out goals, its update) unchanged; slimming twice is slimming once."""
    from sra.analysis import goals as GA
    n, nodes, goals = 6, 5, 4
    rng = np.random.default_rng(0)
    (tmp_path / "config.json").write_text(json.dumps({"config": {}}))
    np.savez(tmp_path / "metrics.npz", seed=np.arange(n) % 2, condition=np.arange(n) // 2)
    (tmp_path / "snapshots").mkdir()
    snap = {"bounds": rng.normal(size=(n, nodes, 2, 3)).astype(np.float32), "is_leaf": rng.random((n, nodes)) < 0.5,
            "count": rng.integers(0, 9, (n, nodes)).astype(np.int32), "n_nodes": np.full(n, nodes, np.int32),
            "eval_success": rng.random((n, goals)).astype(np.float32),
            "test_goals": rng.normal(size=(goals, 3)).astype(np.float32), "update": np.int64(7),
            "learner_steps": np.int64(7168)}
    np.savez_compressed(tmp_path / "snapshots" / "tree_000007.npz", **snap)
    _, metrics, _ = GA.load_goal_run(str(tmp_path))
    keep = GA.first_of_each_condition(metrics)
    np.testing.assert_array_equal(keep, [0, 2, 4])
    for _ in range(2):
        assert GA.slim_snapshots(str(tmp_path), keep) > 0
        with np.load(tmp_path / "snapshots" / "tree_000007.npz") as data:
            assert data["bounds"].shape[0] == 3 and data[GA.SLIM_KEY].tolist() == [0, 2, 4]
        (got,) = GA.load_goal_run(str(tmp_path))[2]
        assert GA.SLIM_KEY not in got and set(got) == set(snap)
        for k in ("test_goals", "update", "learner_steps"):
            np.testing.assert_array_equal(got[k], snap[k])
        for k in ("bounds", "is_leaf", "count", "n_nodes", "eval_success"):
            assert got[k].shape == snap[k].shape and got[k].dtype == snap[k].dtype, k
            np.testing.assert_array_equal(got[k][keep], snap[k][keep])
        dropped = [1, 3, 5]
        assert np.isnan(got["bounds"][dropped]).all() and np.isnan(got["eval_success"][dropped]).all()
        assert not got["is_leaf"][dropped].any() and (got["count"][dropped] == -1).all()
    with pytest.raises(ValueError, match=r"keep must be learner indices in 0\.\.5, got \[6\]"):
        GA.slim_snapshots(str(tmp_path), [6])


def test_a_resumed_goal_run_saves_only_the_snapshots_after_its_last(tmp_path):
    """The SAGG studies' evaluation hook starts from `saved_marks`: a resumed run's existing snapshots cover every
    mark up to the latest of them (before, a resume wrote one more snapshot at its first chunk, e.g. update 1190
    between the marks 980 and 1230, which the figures then drew instead of a mark)."""
    from sra.analysis import goals as GA
    marks = [250, 490, 740, 980, 1230, 1470, 1720, 1960]
    assert GA.saved_marks(None, marks) == set() and GA.saved_marks(str(tmp_path), marks) == set()
    (tmp_path / "snapshots").mkdir()
    for u in (250, 490, 740, 980):
        np.savez(tmp_path / "snapshots" / f"tree_{u:06d}.npz", update=np.int64(u))
    np.savez(tmp_path / "snapshots" / "tree_001230.npz.tmp.npz", update=np.int64(1230))  # a save cut short
    assert GA.saved_marks(str(tmp_path), marks) == {250, 490, 740, 980}


def test_slim_metrics_keeps_the_named_columns_and_every_per_learner_one(tmp_path):
    from sra.analysis import goals as GA
    np.savez(tmp_path / "metrics.npz", seed=np.arange(3), learner_steps=np.arange(5) * 10,
             eval_success=np.ones((3, 5), np.float32), approx_kl=np.zeros((3, 5), np.float32))
    with pytest.raises(ValueError, match=r"keep names columns metrics.npz lacks: nope; it has "):
        GA.slim_metrics(str(tmp_path), ["eval_success", "nope"])
    assert GA.slim_metrics(str(tmp_path), ["eval_success"]) > 0
    with np.load(tmp_path / "metrics.npz") as data:
        assert sorted(data.files) == ["eval_success", "learner_steps", "seed"]
        np.testing.assert_array_equal(data["eval_success"], 1.0)
