"""Tests of sra.render: rollouts (bookkeeping, policies), offscreen frames (target colours, ISI), videos.

Rendering needs an OpenGL backend (see sra/render.py: MUJOCO_GL=egl with Mesa's EGL on a CPU machine). Without
one the rendering tests skip with the reason; set SRA_REQUIRE_GL=1 (as CI does) to make that a failure instead.
"""

import ast
import ctypes.util
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from cli_helpers import green
from sra import agent, envs, ppo, render
from sra.config import preset
from sra.loop import cached_trainer

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

W, H = 160, 120
ISI_DECISIONS = 2
EPISODE = 10
STEPS = 16


@pytest.fixture(scope="module")
def touchy():
    """An env where every decision outside the ISI touches (touch radius 100), so the ISI comes and goes: the
    pattern of a rollout with the arm at rest is touch, ISI, ISI, touch, ... and restarts at each episode."""
    env = envs.make("sequential_reacher", "realtime", touch_radius=100.0, isi=4 * ISI_DECISIONS,
                    episode_length=EPISODE)  # realtime: no ISI carry-over, so each episode starts with a target
    return env, agent.play(env, key=jax.random.PRNGKey(0), num_steps=STEPS, actions="zero").trajectory


# ------------------------------------------------------------------------------------------------ rollout
def test_rollout_bookkeeping(touchy):
    _, traj = touchy
    assert traj.num_steps == STEPS
    assert traj.qpos.shape == (STEPS, 4) and traj.hand.shape == (STEPS, 3)
    assert traj.active.shape == traj.isi.shape == traj.reward.shape == traj.touched.shape == (STEPS,)
    assert traj.isi.dtype == bool and traj.touched.dtype == bool and np.issubdtype(traj.active.dtype, np.integer)
    # Zero torque: the arm hangs at rest, the hand straight below the shoulder.
    np.testing.assert_allclose(traj.qpos, 0.0, atol=1e-5)
    np.testing.assert_allclose(traj.hand, np.tile([0.0, 0.0, -13.02], (STEPS, 1)), atol=1e-4)
    # touch, ISI, ISI, touch, ...; the episode restarts (not in the ISI) after EPISODE decisions.
    period = [False] + [True] * ISI_DECISIONS
    expected = [period[t % len(period)] for t in range(EPISODE)]
    expected += [period[t % len(period)] for t in range(STEPS - EPISODE)]
    np.testing.assert_array_equal(traj.isi, expected)
    np.testing.assert_array_equal(traj.touched, ~traj.isi)
    assert np.all(traj.reward[traj.touched] > 0.69) and np.all(traj.reward[~traj.touched] <= 0)
    # A new target appears when the ISI ends, and never the same one twice in a row.
    changes = np.flatnonzero(np.diff(traj.active)) + 1
    assert set(changes) <= {t for t in range(1, STEPS) if not traj.isi[t]}
    assert ((traj.active >= 0) & (traj.active < 4)).all()


def test_rollout_with_policy_is_deterministic_per_key():
    config, _ = preset("tiny")
    trainer = cached_trainer(config)
    learner = ppo.init_learner(trainer.nets, jax.random.PRNGKey(1), trainer.env.observation_size)
    a = agent.play(trainer.env, trainer.nets, learner, key=jax.random.PRNGKey(2), num_steps=12).trajectory
    b = agent.play(trainer.env, trainer.nets, learner, key=jax.random.PRNGKey(2), num_steps=12).trajectory
    for x, y in zip(jax.tree.leaves(tuple(a)), jax.tree.leaves(tuple(b))):
        np.testing.assert_array_equal(x, y)
    assert a.qpos.shape == (12, 4) and np.isfinite(a.qpos).all()
    assert np.abs(a.qpos[1:]).max() > 0  # the policy's (small) initial actions move the arm


def test_rollout_argument_errors():
    env = envs.make("sequential_reacher")
    with pytest.raises(ValueError, match="needs a learner"):
        agent.play(env, actions="deterministic")
    with pytest.raises(ValueError, match="needs an Agent"):
        import sra
        sra.rollout(env, steps=3, actions="sample")
    with pytest.raises(ValueError, match="needs a learner and its networks"):
        agent.play(env, learner=object())
    with pytest.raises(ValueError, match="actions must be one of"):
        agent.play(env, actions="wild")
    with pytest.raises(ValueError, match="num_steps"):
        agent.play(env, num_steps=0)


def test_render_only_draws():
    """sra.render imports nothing of training or of sra.agent: rollouts live in sra.agent, which imports render for
    sra-play's video, so the two never import each other."""
    tree = ast.parse(open(render.__file__).read())
    names = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert {m for m in names if m.split(".")[0] == "sra"} <= {"sra.envs.base"}


# ------------------------------------------------------------------------------------------------ frames
def test_frames_show_the_active_target_and_hide_it_in_the_isi(gl, touchy):
    env, traj = touchy
    rgba_before = env.mj_model.geom_rgba.copy()
    video = render.frames(env, traj, width=W, height=H)
    assert video.shape == (STEPS, H, W, 3) and video.dtype == np.uint8
    assert video.std() > 5 and all(f.std() > 5 for f in video)  # a scene, not a blank frame
    counts = np.array([green(f).sum() for f in video])
    assert (counts[~traj.isi] > 50).all(), counts  # a target of radius 2.5 is ~300 pixels at 160x120
    assert (counts[traj.isi] == 0).all(), counts
    np.testing.assert_array_equal(env.mj_model.geom_rgba, rgba_before)  # the env's model is untouched


def test_frames_colour_the_right_target(gl, touchy):
    env, traj = touchy
    crafted = agent.Trajectory(qpos=np.zeros((4, 4)), reward=np.zeros(4), done=np.zeros(4, bool),
                                scene={"active": np.arange(4), "isi": np.zeros(4, bool)}, metrics={})
    video = render.frames(env, crafted, width=W, height=H, camera="oblique")
    centres = []
    for f in video:
        ys, xs = np.nonzero(green(f))
        assert xs.size > 50
        centres.append((xs.mean(), ys.mean()))
    centres = np.array(centres)
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1)[np.triu_indices(4, 1)]
    assert gaps.min() > 10, centres  # four different places on the picture
    # The arm's pose shows: a raised arm is a different picture.
    raised = crafted._replace(qpos=np.tile([1.2, 0.0, 0.0, 0.0], (4, 1)))
    assert np.abs(render.frames(env, raised, W, H, steps=[0])[0].astype(int) - video[0]).sum() > 1000
    # The 'close' view shows the active target bigger than the model's oblique camera does.
    close = render.frames(env, crafted, W, H, camera="close", steps=[1])[0]
    assert green(close).sum() > 1.1 * green(video[1]).sum()


def test_frames_argument_errors(gl, touchy):
    env, traj = touchy
    with pytest.raises(ValueError, match="unknown camera"):
        render.frames(env, traj, W, H, camera="nope")
    with pytest.raises(ValueError, match="qpos"):
        render.frames(env, traj._replace(qpos=traj.qpos[:, :2]), W, H)


@pytest.mark.skipif(not sys.platform.startswith("linux") or ctypes.util.find_library("OSMesa") is None,
                    reason="needs Linux with OSMesa (apt-get install -y libosmesa6)")
def test_default_backend_falls_back_to_osmesa_when_egl_cannot_start():
    """With MUJOCO_GL unset and no display, sra.render defaults to EGL and switches to OSMesa if EGL fails (here
    made to fail by pointing glvnd at no EGL vendor)."""
    code = textwrap.dedent("""
        import numpy as np
        from sra import agent, envs, render
        env = envs.make("sequential_reacher")
        t = agent.Trajectory(np.zeros((1, 4)), np.zeros(1), np.zeros(1, bool),
                              {"active": np.zeros(1, int), "isi": np.zeros(1, bool)}, {})
        frame = render.frames(env, t, 64, 48)[0]
        print(render.gl_backend(), float(frame.std()))
    """)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY",
                                                            "WAYLAND_DISPLAY")}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = "/nonexistent/egl_vendor.json"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    backend, std = out.stdout.split()[-2:]
    assert backend == "osmesa" and float(std) > 5, out.stdout


# ------------------------------------------------------------------------------------------------ videos
def test_save_gif_readable(gl, touchy, tmp_path):
    from PIL import Image

    env, traj = touchy
    swing = traj._replace(qpos=np.linspace([0, 0, 0, 0], [1, 0.5, 1, 0], STEPS))  # every frame differs
    video = render.frames(env, swing, width=W, height=H, steps=range(6))
    path = render.save_video(video, tmp_path / "reacher.gif", fps=12.5)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (W, H) and im.n_frames == 6
        assert im.info["duration"] == 80
        im.seek(3)
        back = np.asarray(im.convert("RGB"))
    assert back.shape == (H, W, 3) and np.abs(back.astype(int) - video[3]).mean() < 10  # palette quantisation


def test_save_video_formats(tmp_path):
    video = np.random.default_rng(0).integers(0, 255, (3, 24, 32, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match=".gif or .mp4"):
        render.save_video(video, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="uint8"):
        render.save_video(video.astype(np.float32), tmp_path / "x.gif")
    with pytest.raises(ValueError, match="same size"):
        render.save_video([video[0], video[0, :20]], tmp_path / "x.mp4")
    path = render.save_video(video, tmp_path / "x.mp4")  # imageio-ffmpeg (its ffmpeg) is a dependency
    assert os.path.getsize(path) > 0


def test_frames_skip_shadows_where_nothing_receives_them(gl, touchy):
    """The reacher has no floor: its frames are the same without shadows (which cost ~3/4 of a CPU frame)."""
    env, traj = touchy
    assert not render._has_floor(env.mj_model) and render._has_floor(envs.make("walker").mj_model)
    a = render.frames(env, traj, W, H, steps=[0, 1], shadows=True)
    b = render.frames(env, traj, W, H, steps=[0, 1])
    assert np.abs(a.astype(int) - b).mean() < 1.0
