"""Using the command line as a new user would: interrupts, clean errors, extending a run, budgets, short runs.

TINY runs the arm on its hand-derived dynamics (`--env-set dynamics=analytic`, half MJX's compile time): these
tests are about the command line, not the physics; the default-config short run keeps MJX."""

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from cli_helpers import train_main

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ("--preset", "tiny", "--env-set", "episode_length=16", "--env-set", "dynamics=analytic", "--no-progress")


def _metrics(run_dir):
    with np.load(os.path.join(run_dir, "metrics.npz")) as npz:
        return {k: npz[k] for k in npz.files}


def _same(a, b):
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_sigint_mid_run_checkpoints_and_resume_equals_an_uninterrupted_run(tmp_path):
    steps = str(40 * 128)  # 40 updates, chunks of 2
    whole, cut = str(tmp_path / "whole"), str(tmp_path / "cut")
    assert train_main(*TINY, "--steps", steps, "--out", whole) == 0
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "train.py"), *TINY, "--steps", steps, "--out", cut],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    seen = []
    for line in proc.stdout:  # wait until training runs, then Ctrl-C
        seen.append(line)
        if line.startswith("update 4/"):
            proc.send_signal(signal.SIGINT)
            break
    out = "".join(seen) + proc.communicate(timeout=600)[0]
    assert proc.returncode == 130, out[-3000:]
    assert f"continue with: python train.py --resume {cut}" in out and "Traceback" not in out
    assert not os.path.exists(os.path.join(cut, "metrics.npz.tmp.npz"))
    assert train_main("--resume", cut, "--no-progress") == 0
    _same(_metrics(whole), _metrics(cut))


def test_resume_steps_extends_a_finished_run_as_if_it_had_that_budget(tmp_path):
    short, long_ = str(tmp_path / "short"), str(tmp_path / "long")
    assert train_main(*TINY, "--steps", str(4 * 128), "--out", short) == 0
    assert train_main(*TINY, "--steps", str(8 * 128), "--out", long_) == 0
    assert train_main("--resume", short, "--steps", str(8 * 128), "--no-progress") == 0
    _same(_metrics(long_), _metrics(short))
    assert json.load(open(os.path.join(short, "config.json")))["steps"] == 8 * 128
    assert train_main("--resume", short, "--steps", "256", "--no-progress") == 2  # a run is not shortened


@pytest.mark.parametrize("args,message", [
    (("--lr", "-1"), "--lr must be a finite number > 0, got -1.0"),
    (("--penalty", "-0.1"), "--penalty must be a finite number >= 0"),
    (("--env-set", "episode_length=abc"), "env field episode_length of 'sequential_reacher' must be an integer, got 'abc'"),
    (("--resume", "/nonexistent/run"), "/nonexistent/run/config.json does not exist"),
    (("--grid", "onsett=0,1"), "unknown Hyper field(s) ['onsett']"),
    (("--option", "groups=paper"), "--option ['groups'] needs --sweep"),
    (("--sweep", "fidelity", "--option", "nope=1", "--preset", "tiny"), "unknown option(s) nope for study 'fidelity'"),
    (("--compile-cache", __file__), f"--compile-cache {__file__} is a file, not a directory"),
])
def test_user_errors_exit_2_with_one_line(args, message, capsys):
    assert train_main(*args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_out_is_a_file_and_resume_with_other_flags(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert train_main(*TINY, "--out", str(f)) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    run = str(tmp_path / "r")
    assert train_main(*TINY, "--steps", "256", "--out", run) == 0
    capsys.readouterr()
    assert train_main("--resume", run, "--lr", "0.1") == 2
    err = capsys.readouterr().err
    assert "--lr would change it" in err and "--steps N extends" in err
    # An expected error's traceback with --debug.
    with pytest.raises(ValueError):
        train_main("--lr", "-1", "--debug")


def test_short_runs_give_summaries_with_data(tmp_path, capsys):
    """A 100K-step run of the default learner finishes episodes in every summary bin (no blank figure, no NaN)."""
    from sra.analysis import load_run, summarize
    out = str(tmp_path / "short")
    assert train_main("--steps", "100000", "--out", out, "--no-progress") == 0
    text = capsys.readouterr().out
    assert "nan" not in text.split("return per episode:")[1].splitlines()[0], text
    run = load_run(out)
    s = summarize(run)
    assert np.isfinite(s["return"]).all() and s["return"].shape[1] >= 4, s["return"]


def test_a_sweep_with_preset_tiny_uses_the_presets_budget(tmp_path, capsys):
    out = str(tmp_path / "tiny")
    assert train_main("--sweep", "critical_period", "--preset", "tiny", "--seeds", "2", "--out", out,
                      "--no-progress", "--env-set", "episode_length=16", "--env-set", "dynamics=analytic") == 0
    spec = json.load(open(os.path.join(out, "config.json")))
    assert spec["steps"] == 512 and spec["learner_preset"] == "tiny"  # tiny's budget finishes 16-decision episodes
    text = capsys.readouterr().out
    assert "budget:    512 learner steps per learner" in text
    assert "learner:   preset 'tiny'" in spec["settings"] and "isi=4167" in spec["settings"]
    # The onsets 400K, 800K and 2M fall after the 512 steps: per β, three conditions are one program, said at the
    # start and recorded for the report.
    groups = [["onset 400K, β=0", "onset 800K, β=0", "onset 2M, β=0"],
              ["onset 400K, β=0.005", "onset 800K, β=0.005", "onset 2M, β=0.005"]]
    assert spec["coinciding_conditions"] == groups
    assert text.index("warning: 6 of 8 conditions coincide") < text.index("compiling the training program")
    warning = text[text.index("warning: 6 of 8 conditions coincide"):]
    assert "'onset 400K, β=0', 'onset 800K, β=0', 'onset 2M, β=0': onsets 400K, 800K, 2M fall after" in warning
    # The sweep's REPORT says so at its top and marks every check between two conditions of a group "not testable"
    # (never held, not held or reversed: two seeds of one program differ by noise alone); checks against onset 0,
    # outside the groups, stay tests.
    report = open(os.path.join(out, "REPORT.md")).read()
    top = report[:report.index("## Run")]
    assert "**Coinciding conditions:** 6 of 8 conditions are the same program under this run's budget" in top, top
    assert "- `onset 400K, β=0`, `onset 800K, β=0`, `onset 2M, β=0`: onsets 400K, 800K, 2M fall after" in top, top
    checks = [ln for ln in report.splitlines() if ln.startswith("    - ") and " · " in ln]
    inside = [ln for ln in checks if re.search(r"onset (400K|800K|2M) − onset (400K|800K|2M) ", ln)]
    assert len(inside) == 12, inside  # per β: reward and ISI centring 400K/800K vs 2M, response time 2M vs 400K/800K
    for line in inside:
        verdict = line.split("**")[1]
        assert re.fullmatch(r"not testable: onset (400K|800K|2M), β=0(\.005)? and onset (400K|800K|2M), β=0(\.005)? "
                            r"are the same program under this budget \(onsets 400K, 800K, 2M fall after the run's "
                            r"last decision .*\)", verdict), verdict
    outside = [ln for ln in checks if re.search(r"onset 0 − onset|− onset 0 ", ln)]
    assert outside and not any("same program" in ln.split("**")[1] for ln in outside), outside
    finding = next(ln for ln in report.splitlines() if ln.startswith("- **4. Onset 2M agents respond"))
    assert finding.endswith("— not testable: the compared conditions are the same program under this budget")
    rows = [ln for ln in report.splitlines() if re.match(r"\| (reward \| )?(0|5e-3) \| onset (400K|800K|2M) \| "
                                                         r"onset (400K|800K|2M) \|", ln)]
    assert rows and all(ln.endswith("| not testable: the same program |") for ln in rows), rows


def test_cpu_devices_shard_the_learners_and_come_before_any_device_use(tmp_path, capsys):
    """--cpu-devices 2 runs the learners as two XLA CPU devices (a fresh process: the flag must come before
    anything touches a device), and in a process whose backend is up it is a one-line error. The same process
    keeps its compiled programs with --compile-cache (JAX's cache is per process, so it is tested here)."""
    out, cache = str(tmp_path / "two"), tmp_path / "xla"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), *TINY, "--seeds", "3", "--steps", "256",
                           "--cpu-devices", "2", "--out", out, "--no-progress", "--compile-cache", str(cache)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "on 2 CPU device(s)" in proc.stdout, proc.stdout[:1000]
    assert any(f.name.startswith("jit_run_chunk-") for f in cache.iterdir()), sorted(cache.iterdir())
    with np.load(os.path.join(out, "metrics.npz")) as m:
        assert m["return"].shape[0] == 3 and list(m["seed"]) == [0, 1, 2]  # the padded 4th learner dropped
    import jax
    jax.devices()  # this process's backend is up
    assert train_main(*TINY, "--cpu-devices", "2", "--out", str(tmp_path / "late")) == 2
    err = capsys.readouterr().err
    assert "--cpu-devices 2: jax_num_cpu_devices config should be updated before backends are initialized" in err
    assert len(err.strip().splitlines()) == 1 and not os.path.exists(tmp_path / "late")
