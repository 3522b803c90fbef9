"""A researcher's first hour (issue 26): what a new user trips over, each as a test.

Videos on the default dependencies (the mp4 encoder is checked before anything is rendered, and spawned without the
fork warning), frames streamed to the file (memory bounded), one-line errors with exit status 2 (argparse's too),
`--out <file>` refused before the settings print, a resume that names its update and counts only its own steps,
which sweep conditions coincide under a budget, the settings block and the ETA after the compile.

One tiny point-mass run (module fixture: trained to update 2, then resumed to the end) serves the resume and
sra-play tests; the rendering tests skip without an OpenGL backend (see tests/test_render.py; SRA_REQUIRE_GL=1
makes that a failure).
"""

import json
import os
import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

from cli_helpers import train_main

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PM = ("--env", "point_mass", "--preset", "tiny", "--env-set", "episode_length=8", "--no-progress")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 4-update point-mass run, stopped after update 2 and resumed: (run dir, the resume's stdout)."""
    d = str(tmp_path_factory.mktemp("first_hour") / "pm")
    assert train_main(*PM, "--steps", str(4 * 128), "--stop-after", "2", "--out", d) == 0
    return d


@pytest.fixture(scope="module")
def resumed(run):
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert train_main("--resume", run, "--no-progress") == 0
    return out.getvalue()


# ------------------------------------------------------------------------------------------------ videos
def test_mp4_is_written_with_the_default_dependencies(tmp_path):
    """`pip install -e .` brings the mp4 encoder (imageio-ffmpeg's ffmpeg); sra needs nothing else to write one."""
    import tomllib
    deps = tomllib.loads(open(os.path.join(ROOT, "pyproject.toml")).read())["project"]["dependencies"]
    assert any(d.startswith("imageio-ffmpeg") for d in deps), deps
    from sra import render
    video = np.random.default_rng(0).integers(0, 255, (5, 25, 33, 3), dtype=np.uint8)  # odd sides
    path = render.save_video(video, tmp_path / "x.mp4", fps=10)
    probe = subprocess.run([render.ffmpeg_exe(), "-i", path, "-f", "null", "-"], capture_output=True, text=True)
    assert probe.returncode == 0 and "Video: h264" in probe.stderr and "34x26" in probe.stderr, probe.stderr[-2000:]


def test_mp4_without_an_encoder_fails_before_anything_is_loaded_or_rendered(monkeypatch, capsys, tmp_path):
    from sra import agent, render

    def no_ffmpeg():
        raise render.RenderError(f"writing .mp4 needs imageio-ffmpeg, which is not installed; {render.MP4_HELP}")

    def must_not_run(*a, **k):
        raise AssertionError("loaded or rendered before the video path was checked")

    monkeypatch.setattr(render, "ffmpeg_exe", no_ffmpeg)
    monkeypatch.setattr(agent, "load", must_not_run)
    monkeypatch.setattr(render, "iter_frames", must_not_run)
    assert agent.main([str(tmp_path), "--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install imageio-ffmpeg" in err and ".gif" in err, err
    for bad, says in ((tmp_path / "x.avi", "use .gif or .mp4"), (tmp_path / "no" / "x.gif", "does not exist")):
        assert agent.main([str(tmp_path), "--video", str(bad)]) == 2
        assert says in capsys.readouterr().err


def test_writing_an_mp4_in_a_jax_process_gives_no_fork_warning(tmp_path):
    """imageio-ffmpeg starts ffmpeg with preexec_fn=os.setpgrp, which runs JAX's at-fork hook ("os.fork() was
    called ... will likely lead to a deadlock"); sra's writer starts it without Python code in the child."""
    code = textwrap.dedent(f"""
        import warnings
        import jax, jax.numpy as jnp, numpy as np
        from sra import render
        jax.block_until_ready(jnp.ones(1000) * 2)  # JAX's threads are up
        warnings.simplefilter("error", RuntimeWarning)  # JAX's at-fork warning is a RuntimeWarning
        render.save_video(np.zeros((3, 16, 16, 3), np.uint8), {str(tmp_path / 'x.mp4')!r})
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]
    assert "os.fork()" not in out.stderr, out.stderr


def _fresh_python(*lines: str) -> str:
    """Runs `lines` in a fresh interpreter (what is imported is per process); returns its stdout."""
    r = subprocess.run([sys.executable, "-c", "\n".join(lines)], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_import_sra_is_light_and_mjx_imports_quietly():
    """`import sra` and the analysis load neither jax nor MJX; MJX's first import, whoever makes it (here a user's
    `from mujoco import mjx`, then brax through sra.ppo), prints nothing (no "Failed to import warp" line)."""
    out = _fresh_python("import sys, sra, sra.analysis",
                        "assert 'mujoco.mjx' not in sys.modules and 'jax' not in sys.modules, sorted(sys.modules)",
                        "from mujoco import mjx",
                        "import sra.ppo, sra.envs",
                        "assert callable(mjx.step)")
    assert out == "", out


def test_the_study_registry_imports_neither_scipy_stats_nor_pyplot_until_used():
    """Every train.py process imports the studies of sweeps/ (and through them the analysis); scipy.stats and
    matplotlib.pyplot (about a second on 2 cores) wait for the first test or figure."""
    _fresh_python("import sys, sweeps",
                  "from sra import study",
                  "assert 'critical_period' in study.names()",
                  "assert 'scipy.stats' not in sys.modules and 'matplotlib.pyplot' not in sys.modules",
                  "from sra.analysis import stats, figures",
                  "assert stats.welch([1.0, 2.0, 3.0], [2.0, 3.0, 4.5]).p > 0",
                  "assert 'scipy.stats' in sys.modules and 'matplotlib.pyplot' not in sys.modules",
                  "assert figures.plt.get_cmap('tab10') is not None and 'matplotlib.pyplot' in sys.modules")


def test_save_video_arguments_the_wrong_way_round(tmp_path):
    from sra import render
    video = np.zeros((2, 8, 8, 3), np.uint8)
    with pytest.raises(TypeError, match=r"first argument is the frames and the second the path"):
        render.save_video(str(tmp_path / "x.gif"), video)
    with pytest.raises(TypeError, match="video path must be a str"):
        render.save_video(video, video)
    assert render.save_video(iter(video), tmp_path / "x.gif").endswith("x.gif")  # an iterable of frames streams


def test_sra_play_streams_frames_to_the_file(gl, run, resumed, tmp_path, monkeypatch, capsys):
    """sra-play --video renders each frame into the encoder: the memory it holds while rendering stays at a few
    frames, however many the video has (the old path held all of them, 3,000 x 518 KB for 3 reacher episodes)."""
    from sra import agent, render
    original, peaks = render.iter_frames, []

    def measured(*args, **kwargs):
        """Python's allocations while frames 2.. are rendered and encoded, above those after the first frame (the
        renderer, the OpenGL bindings' first import: a few MB, once)."""
        tracemalloc.start()
        try:
            frames = original(*args, **kwargs)
            yield next(frames)
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            yield from frames
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
        finally:
            tracemalloc.stop()

    monkeypatch.setattr(render, "iter_frames", measured)
    width, height, episodes = 320, 240, 6
    frame = width * height * 3
    assert agent.main([run, "--episodes", str(episodes), "--every", "1", "--size", f"{width}x{height}",
                       "--video", str(tmp_path / "play.mp4"), "--no-progress"]) == 0
    frames = episodes * 8
    out = capsys.readouterr().out
    assert f"({frames} frames of {width}x{height}, every decision, at 12.5 fps" in out, out
    assert len(peaks) == 1, "sra-play did not render through render.iter_frames"
    assert peaks[0] < 4 * frame, f"{peaks[0] / 1e6:.1f} MB more for {frames} frames of {frame / 1e6:.2f} MB"
    assert os.path.getsize(tmp_path / "play.mp4") > 0


def test_sra_play_every_and_fps(gl, run, resumed, tmp_path, capsys):
    from sra import agent, render
    path = str(tmp_path / "p.mp4")
    assert agent.main([run, "--episodes", "2", "--every", "4", "--fps", "5", "--size", "64x48", "--video", path,
                       "--no-progress"]) == 0
    assert "(4 frames of 64x48, one per 4 decisions, at 5 fps = 1.6 x real time)" in capsys.readouterr().out
    probe = subprocess.run([render.ffmpeg_exe(), "-i", path, "-f", "null", "-"], capture_output=True, text=True)
    assert "64x48" in probe.stderr and " 5 fps" in probe.stderr and "frame=    4" in probe.stderr, probe.stderr


# ------------------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("args,says", [
    (("--steps", "-5"), "argument --steps: steps must be a non-negative integer, got '-5'"),
    (("--onset", "abc"), "argument --onset: not a number of steps: 'abc'"),
    (("--stepz", "5"), "unknown flag --stepz (did you mean --steps"),
    (("--envs-per-learner", "0"), "argument --envs-per-learner: must be >= 1, got 0"),
    (("--seeds", "0"), "--seeds must be a count >= 1"),
])
def test_type_errors_are_one_line_with_exit_2(args, says, capsys):
    assert train_main(*args) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert says in err and len(err.splitlines()) == 1 and "usage:" not in err, err
    assert captured.out == ""
    if "argument" in says or "flag" in says:  # argparse's errors point at --help instead of printing the usage
        assert err.endswith("--help lists the flags)"), err


@pytest.mark.parametrize("args,says", [
    (("--episodes", "0"), "argument --episodes: must be >= 1, got 0"),
    (("--size", "big"), "argument --size: must be WxH"),
    (("--fps", "-1"), "argument --fps: must be a number > 0"),
    (("--every", "x"), "argument --every: not an integer: 'x'"),
])
def test_sra_play_type_errors_are_one_line_with_exit_2(args, says, capsys, tmp_path):
    from sra import agent
    with pytest.raises(SystemExit) as e:
        agent.main([str(tmp_path), *args])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and says in err and len(err.splitlines()) == 1 and "sra-play --help" in err, err


def test_out_an_existing_file_fails_before_the_settings_print(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert train_main(*PM, "--out", str(f)) == 2
    captured = capsys.readouterr()
    assert captured.out == "", captured.out  # no settings, no "compiling"
    assert captured.err.strip().endswith(f"error: --out {f} is a file, not a directory: choose another run directory")
    assert f.read_text() == "x"


def test_out_of_a_started_run_fails_before_the_settings_print(run, resumed, capsys):
    assert train_main(*PM, "--steps", str(4 * 128), "--out", run) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "already holds a run; pass --resume" in captured.err


def test_resume_names_its_update_and_counts_only_its_own_steps(run, resumed):
    ckpt = os.path.join(run, "checkpoints", "2")
    assert f"resuming {run} from update 2 of 4 (checkpoint {ckpt})" in resumed, resumed
    done = next(line for line in resumed.splitlines() if line.startswith("done:"))
    assert "512 learner steps x 1 learner(s); this process trained updates 3-4: 256 learner steps" in done, done


def test_resume_layout_is_checked_before_anything_is_printed(run, resumed, capsys, tmp_path):
    import shutil
    other = tmp_path / "moved"
    shutil.copytree(run, other)
    spec = json.load(open(other / "config.json"))
    spec["padded_learners"] = 3  # written on 3 devices: 1 learner padded to 3 slots
    json.dump(spec, open(other / "config.json", "w"))
    assert train_main("--resume", str(other)) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "3 learner slots" in captured.err and len(captured.err.strip().splitlines()) == 1


# ------------------------------------------------------------------------------------------------ sweeps
def test_coinciding_conditions_under_a_budget():
    import dataclasses
    from sra import sweep
    from sra.config import preset
    config, base = preset("tiny")
    config = dataclasses.replace(config, total_steps=8000)  # 63 updates of 128: the last decision at step 8,060
    learners = sweep.grid(base, [0, 1], onset=[0, 400_000, 800_000, 2_000_000], entropy_coef=[0, 5e-3])
    assert sweep.coinciding_conditions(config, learners) == [
        ["onset 400K, β=0", "onset 800K, β=0", "onset 2M, β=0"],
        ["onset 400K, β=0.005", "onset 800K, β=0.005", "onset 2M, β=0.005"]]
    text = sweep.describe_coincidences(config, learners)
    assert text.startswith("warning: 6 of 8 conditions coincide") and "penalty never starts" in text, text
    assert "more than 2,000,000 learner steps (--steps)" in text
    # Onsets that start the penalty at the same decision (4 envs: steps 0, 4, 8, ...), penalty 0, a budget that
    # separates them all.
    same = sweep.grid(base, [0], onset=[1, 3, 4, 5])
    assert sweep.coinciding_conditions(config, same) == [["onset 1", "onset 3", "onset 4"]]
    off = sweep.grid(base.replace(penalty=np.float32(0)), [0], onset=[0, 1000])
    assert "penalty is 0" in sweep.describe_coincidences(config, off)
    long_ = dataclasses.replace(config, total_steps=2_100_000)
    assert sweep.coinciding_conditions(long_, learners) == [] and sweep.describe_coincidences(long_, learners) == ""


# ------------------------------------------------------------------------------------------------ output
def test_settings_are_a_short_labelled_block():
    from sra import cli, sweep
    from sra.config import preset
    config, base = preset("tiny")
    text = cli.describe_settings(config, sweep.grid(base, [0, 1], onset=[0, 4e5]), "tiny", "--steps")
    lines = text.splitlines()
    assert len(lines) <= 20 and max(map(len, lines)) <= cli.SETTINGS_WIDTH, text
    assert [ln.split()[0] for ln in lines if not ln.startswith("     ")][1:] == [
        "env:", "static", "traced", "learner:", "static", "traced", "budget:", "curricula:", "learners:"], text
    assert "isi=4167" in text and "entropy_coef=0.005" in text and "from learner step {0, 400K}" in text


def test_eta_is_measured_after_the_compile(monkeypatch, capsys):
    from sra import runlog
    clock = iter([0.0, 60.0, 61.0, 62.0])  # start; the compile's chunk (60 s); then 1 s per 2 updates
    monkeypatch.setattr(runlog.time, "time", lambda: next(clock))
    bar = runlog.Progress(total_updates=100, done_updates=0, decisions_per_update=128, mode="lines")
    bar.update(2, 2, "")
    bar.update(2, 4, "")
    bar.update(2, 6, "")
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "update 2/100: ETA after the next update (this one included the compile)"
    assert lines[1] == "update 4/100: 256 decisions/s, ETA 48 s"  # 96 updates left at 0.5 s, not 60 s each
    assert lines[2].startswith("compiled; training at 256 decisions/s: about 48 s left")
    assert lines[3] == "update 6/100: 256 decisions/s, ETA 47 s"
