"""Videos of the sequential reacher: roll a policy out in MJX, render the states offscreen with MuJoCo.

    trainer, learner = render.policy_of(result)               # learner 0 of a `sra.sweep.run` Result
    traj = render.rollout(trainer, learner, key=jax.random.PRNGKey(0), num_steps=200)
    video = render.frames(trainer.env, traj)                   # uint8 [T, H, W, 3]
    render.save_video(video, "reacher.gif")                    # or .mp4 (needs imageio + imageio-ffmpeg)

`rollout` steps one (unwrapped) env in a jitted `lax.scan` and keeps only what a picture needs (joint angles,
active target, ISI flag, hand position); `frames` replays them on the CPU `mujoco.MjModel` (`env.mj_model`)
with `mujoco.Renderer`: the active target is drawn opaque green, the others translucent grey, and during the
inter-stimulus interval (no active target) all are grey.

Headless OpenGL
---------------
`mujoco.Renderer` needs an OpenGL context; MuJoCo picks its backend from the `MUJOCO_GL` environment variable
*when mujoco is imported* (`import mujoco` reads it but creates no context):

- ``MUJOCO_GL=egl`` works headless both on the GPU machines (NVIDIA's EGL) and on a plain CPU machine, where
  Mesa's EGL renders in software (llvmpipe, ~0.1 s per 480x360 frame on one core). On Debian/Ubuntu the CPU
  path needs ``apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0``.
- ``MUJOCO_GL=osmesa``: Mesa's off-screen software renderer, as fast here, needs only
  ``apt-get install -y libosmesa6``.
- ``MUJOCO_GL=glfw`` (MuJoCo's default) needs a display.

If `MUJOCO_GL` is unset and there is no display (no `DISPLAY` / `WAYLAND_DISPLAY` on Linux), importing this
module sets ``MUJOCO_GL=egl`` as a default, and before the first context is made (`frames`, `make_renderer`)
it checks in a short subprocess that EGL can start, else switches the default to OSMesa (`gl_backend()` says
which one is used). Because `import sra` already imports mujoco (for MJX), the default may arrive after mujoco
chose its backend; the renderer is then built with the chosen backend's context class directly, so the default
holds either way. A `MUJOCO_GL` you set yourself (before starting Python) is used as it is.
"""

from __future__ import annotations

import contextlib
import copy
import os
import subprocess
import sys
from typing import Any, Dict, NamedTuple, Optional, Sequence, Union

_HEADLESS_GL = ("egl", "osmesa")


def _has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True  # macOS (cgl) and Windows (wgl) render without a display server
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# True while MUJOCO_GL is this module's default (not the user's) and no backend has been checked yet.
_AUTO_GL = not os.environ.get("MUJOCO_GL") and not _has_display()
if _AUTO_GL:
    os.environ["MUJOCO_GL"] = "egl"

import jax  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from sra import ppo  # noqa: E402

from sra.envs.base import ACTIVE_RGBA, GOAL_RGBA, INACTIVE_RGBA, add_sphere  # noqa: E402,F401  (re-exported)
GL_HELP = (
    "Headless Linux: install EGL (apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri "
    "libopengl0; MUJOCO_GL=egl) or OSMesa (apt-get install -y libosmesa6; MUJOCO_GL=osmesa); with MUJOCO_GL "
    "unset sra.render tries both. With a display, MUJOCO_GL=glfw."
)
_GL_PROBE = "from mujoco.{0} import GLContext\nc = GLContext(8, 8)\nc.make_current()\nc.free()\n"
_probe_errors: dict = {}


class RenderError(RuntimeError):
    """No OpenGL context could be made for offscreen rendering."""


class Trajectory(NamedTuple):
    """What one env did over T decisions: the state *before* each decision (t = 0 is the reset state), what the env
    draws of it (`scene`, the env's `render_scene`), and the decision's reward, done and per-decision metrics.
    Scene and metric entries read as attributes too: the reacher's `traj.active`, `traj.isi`, `traj.touched`."""

    qpos: Any                 # [T, nq] joint positions
    reward: Any               # [T] reward of the decision taken in this state
    done: Any                 # [T] the decision ended the episode
    scene: Dict[str, Any]     # [T, ...] each: e.g. the reacher's active target and ISI flag, a goal task's goal
    metrics: Dict[str, Any]   # [T, ...] the decision's per-decision metrics (the env's `step_metrics`)

    def __getattr__(self, name):
        for part in ("scene", "metrics"):
            values = tuple.__getitem__(self, self._fields.index(part))
            if name in values:
                value = values[name]
                return value > 0 if name == "touched" else value
        raise AttributeError(f"Trajectory has no field, scene entry or metric {name!r}")

    @property
    def num_steps(self) -> int:
        return int(np.shape(self.qpos)[0])


# ------------------------------------------------------------------------------------------------ rollout
def policy_of(result, index: int = 0):
    """(trainer, learner) of learner `index` of a `sra.sweep.Result`, ready for `rollout`."""
    from sra.loop import cached_trainer

    n = result.learners.size
    if not -n <= index < n:
        raise IndexError(f"learner index {index} out of range: the result has {n} learner(s)")
    learner = jax.tree.map(lambda x: x[index % n], result.state.learner)
    return cached_trainer(result.config), learner


def rollout(source, learner: Optional[ppo.Learner] = None, *, key: Optional[jax.Array] = None,
            num_steps: int = 200, actions: Optional[str] = None) -> Trajectory:
    """Roll one env out for `num_steps` decisions with the training stack's resets; returns a `Trajectory` of NumPy
    arrays. (`sra.agent.rollout` does the same for a loaded agent, with its learner's env fields and curriculum
    inputs, and adds the finished episodes' statistics.)

    source: a `sra.loop.Trainer` (its `env` and `nets`) or a bare env (then no learner can be used).
    learner: a `ppo.Learner` (e.g. from `policy_of(result)`); its policy acts on normalised observations.
    actions: 'deterministic' (the policy's mean; the default with a learner), 'sample' (the stochastic policy),
      'random' (uniform in [-1, 1]; the default without a learner) or 'zero' (no action).
    """
    from sra import agent
    trainer = source if hasattr(source, "env") and hasattr(source, "nets") else None
    env = source.env if trainer is not None else source
    if learner is not None and trainer is None:
        raise ValueError("a learner's policy needs its networks: pass the Trainer (sra.loop.make_train or "
                         "render.policy_of), not the bare env")
    return agent.play(env, trainer.nets if trainer is not None else None, learner, key=key, num_steps=num_steps,
                      actions=actions).trajectory


# ------------------------------------------------------------------------------------------------ rendering
def _probe(backend: str) -> Optional[str]:
    """None if a `backend` context starts in a fresh interpreter (this one's environment), else why not."""
    env = dict(os.environ, MUJOCO_GL=backend)
    try:
        r = subprocess.run([sys.executable, "-c", _GL_PROBE.format(backend)], env=env, capture_output=True,
                           text=True, timeout=120)
    except (OSError, subprocess.SubprocessError) as e:
        return f"{type(e).__name__}: {e}"
    if r.returncode == 0:
        return None
    lines = [line for line in r.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {r.returncode}"


def _resolve_backend() -> None:
    """Replaces this module's default MUJOCO_GL=egl by osmesa if EGL cannot start and OSMesa can (once, and only
    while no OpenGL binding is loaded in this process: PyOpenGL fixes its platform on first import)."""
    global _AUTO_GL
    if not _AUTO_GL or "OpenGL" in sys.modules:
        _AUTO_GL = False
        return
    _AUTO_GL = False
    for backend in _HEADLESS_GL:
        error = _probe(backend)
        if error is None:
            os.environ["MUJOCO_GL"] = backend
            return
        _probe_errors[backend] = error
    os.environ["MUJOCO_GL"] = _HEADLESS_GL[0]  # neither starts: make_renderer reports why


def gl_backend() -> str:
    """The OpenGL backend `frames` uses ('egl', 'osmesa', 'glfw', ...; '' = MuJoCo's platform default). With
    MUJOCO_GL unset on a headless machine this checks (once) which of EGL and OSMesa starts."""
    _resolve_backend()
    return os.environ.get("MUJOCO_GL", "").lower().strip()


@contextlib.contextmanager
def _context_class(backend: str):
    """Makes `mujoco.Renderer` use `backend`'s GLContext even if mujoco was imported before MUJOCO_GL was set."""
    renderer_module = sys.modules.get(getattr(mujoco.Renderer, "__module__", ""), None)
    gl_module = getattr(renderer_module, "gl_context", None)
    chosen = getattr(gl_module, "_MUJOCO_GL", None)
    if gl_module is None or backend not in _HEADLESS_GL or chosen == backend:
        yield
        return
    if backend == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    saved = getattr(gl_module, "GLContext", None)
    gl_module.GLContext = GLContext
    try:
        yield
    finally:
        gl_module.GLContext = saved


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A `mujoco.Renderer` for `model`, or a `RenderError` that says how to get a headless GL backend."""
    backend = gl_backend()
    try:
        with _context_class(backend):
            return mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # ImportError, mujoco.FatalError, OSError, AttributeError from PyOpenGL, ...
        tried = "".join(f" Tried MUJOCO_GL={b}: {err.rstrip('.')}." for b, err in _probe_errors.items())
        raise RenderError(
            f"could not create an OpenGL context for offscreen rendering (MUJOCO_GL={backend or '<unset>'}): "
            f"{type(e).__name__}: {str(e).rstrip('.')}.{tried} {GL_HELP}") from e


def _scene_model(env, width: int, height: int) -> mujoco.MjModel:
    """A copy of the env's CPU model, big enough offscreen, prepared by the env (`render_model`: e.g. the reacher
    puts its target geoms where its config has them)."""
    model = copy.copy(env.mj_model)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    prepare = getattr(env, "render_model", None)
    return prepare(model) if prepare is not None else model


def free_camera(azimuth: float = 135.0, elevation: float = -20.0, distance: float = 40.0,
                lookat: Sequence[float] = (0.0, 0.0, -3.0)) -> mujoco.MjvCamera:
    """A free camera aimed at `lookat` (angles in degrees, lengths in model units). The defaults (the reacher's
    `camera="close"` in `frames`) centre the targets and keep the arm's whole reach in frame."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = np.asarray(lookat, np.float64)
    cam.azimuth, cam.elevation, cam.distance = float(azimuth), float(elevation), float(distance)
    return cam


def _camera(env, model: mujoco.MjModel, camera):
    """The camera to render with: `camera` if given, else the env's `render_camera` (a model camera's name, a
    dict of `free_camera` arguments, or a named preset of the env's `render_cameras`), else a free camera."""
    if camera is None:
        camera = getattr(env, "render_camera", None)
    presets = dict(getattr(env, "render_cameras", {}) or {})
    if isinstance(camera, str) and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        if camera in presets:
            return free_camera(**presets[camera])
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(f"unknown camera {camera!r}; the model's cameras: {names}" +
                         (f", the env's views: {sorted(presets)}" if presets else "") +
                         ", a camera id (-1 = free) or a mujoco.MjvCamera")
    if isinstance(camera, dict):
        return free_camera(**camera)
    if camera is None:
        return free_camera()
    return camera


def frames(env, trajectory: Trajectory, width: int = 480, height: int = 360,
           camera: Union[str, int, dict, mujoco.MjvCamera, None] = None, steps: Optional[Sequence[int]] = None
           ) -> np.ndarray:
    """uint8 [T, height, width, 3]: one picture per step of `trajectory` (or per index in `steps`), for any env.

    env: the env the trajectory came from: its CPU `mj_model`, and how it draws a step (`render_frame(model, scene,
      mjv_scene)`: the reacher colours its active target, a goal task draws its goal).
    camera: None (the env's own view, `render_camera`), a camera name of the model (the reacher's 'oblique',
      'front'; the walker's 'track'), one of the env's named views (the reacher's 'close'), a dict of `free_camera`
      arguments, a camera id (-1: MuJoCo's default free camera) or a `mujoco.MjvCamera`.
    """
    width, height = int(width), int(height)
    if width < 1 or height < 1:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    qpos = np.asarray(trajectory.qpos, np.float64)
    scene = {k: np.asarray(v) for k, v in trajectory.scene.items()}
    if qpos.ndim != 2 or any(v.shape[:1] != qpos.shape[:1] for v in scene.values()):
        raise ValueError(f"trajectory needs qpos [T, nq] and scene entries [T, ...]; got {qpos.shape}, "
                         f"{ {k: v.shape for k, v in scene.items()} }")
    index = range(qpos.shape[0]) if steps is None else [int(s) for s in steps]
    model = _scene_model(env, width, height)
    if qpos.shape[1] != model.nq:
        raise ValueError(f"qpos has {qpos.shape[1]} entries per step, the model {model.nq}")
    cam = _camera(env, model, camera)
    draw = getattr(env, "render_frame", None)
    data = mujoco.MjData(model)
    out = np.empty((len(index), height, width, 3), np.uint8)
    renderer = make_renderer(model, width, height)
    try:
        for j, t in enumerate(index):
            step_scene = {k: v[t] for k, v in scene.items()}
            if draw is not None:
                draw(model, step_scene, None)
            data.qpos[:] = qpos[t]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            if draw is not None:
                draw(model, step_scene, renderer.scene)
            out[j] = renderer.render()
    finally:
        renderer.close()
    return out


# ------------------------------------------------------------------------------------------------ saving
def save_video(frames: np.ndarray, path: Union[str, os.PathLike], fps: float = 12.5) -> str:
    """Write uint8 frames [T, H, W, 3] to `path`: .gif (Pillow, always available) or .mp4 (imageio + ffmpeg).

    The default 12.5 fps is real time: one decision is 4 physics steps of 0.02 s. A GIF stores a run of
    identical frames (the arm at rest) as one frame shown for their summed duration."""
    video = np.asarray(frames)
    if video.ndim != 4 or video.shape[-1] != 3 or video.shape[0] < 1:
        raise ValueError(f"frames must be [T >= 1, H, W, 3], got shape {video.shape}")
    if video.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 (as render.frames returns), got {video.dtype}")
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in video]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                       optimize=False)
        return path
    if ext == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401  (imageio's ffmpeg plugin)
        except ImportError as e:
            raise RuntimeError(
                f"saving {path!r} as .mp4 needs imageio and imageio-ffmpeg ({e}); pip install imageio "
                "imageio-ffmpeg (or pip install 'sra[notebooks]'), or save a .gif instead") from e
        # yuv420p needs even sides: macro_block_size=2 resizes odd sides by one pixel (not to multiples of 16).
        with imageio.get_writer(path, fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=2) as w:
            for f in video:
                w.append_data(f)
        return path
    raise ValueError(f"unsupported video format {ext or '(none)'!r} for {path!r}: use .gif or .mp4")
