"""Videos of any env: render the states of a rollout offscreen with MuJoCo. This module only draws; rollouts come
from `sra.agent` (`sra.rollout` of a loaded or in-memory learner, `sra.agent.play` of a bare env):

    agent = sra.load("runs/...")                                 # or sra.from_result(result) of a sweep.run
    traj = sra.rollout(agent, episodes=1).trajectory             # a sra.agent.Trajectory of NumPy arrays
    video = render.frames(agent.env, traj)                       # uint8 [T, H, W, 3], all in memory
    render.save_video(video, "reacher.gif")                      # or .mp4 (ffmpeg from imageio-ffmpeg)
    render.write_video(agent.env, traj, "reacher.mp4")           # long rollouts: rendered straight into the file

A trajectory keeps only what a picture needs (joint angles and the env's `render_scene`: the reacher's active
target, ISI flag and hand); `frames` replays it on the CPU `mujoco.MjModel` (`env.mj_model`) with
`mujoco.Renderer`: the reacher's active target is drawn opaque green, the others translucent grey, and during the
inter-stimulus interval (no active target) all are grey.

Headless OpenGL
---------------
`mujoco.Renderer` needs an OpenGL context; MuJoCo picks its backend from the `MUJOCO_GL` environment variable
*when mujoco is imported* (`import mujoco` reads it but creates no context):

- ``MUJOCO_GL=egl`` works headless both on the GPU machines (NVIDIA's EGL) and on a plain CPU machine, where
  Mesa's EGL renders in software (llvmpipe: on a 2-core CPU a 480x360 frame of the reacher takes ~0.1 s with
  shadows, ~30 ms without (`frames(shadows=...)`), ~10 ms without multisampling too (`antialias=False`)).
  On Debian/Ubuntu the CPU path needs
  ``apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0``.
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
from typing import Any, Iterable, Iterator, Optional, Sequence, Union

_HEADLESS_GL = ("egl", "osmesa")


def _has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True  # macOS (cgl) and Windows (wgl) render without a display server
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# True while MUJOCO_GL is this module's default (not the user's) and no backend has been checked yet.
_AUTO_GL = not os.environ.get("MUJOCO_GL") and not _has_display()
if _AUTO_GL:
    os.environ["MUJOCO_GL"] = "egl"

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

GL_HELP = (
    "Headless Linux: install EGL (apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri "
    "libopengl0; MUJOCO_GL=egl) or OSMesa (apt-get install -y libosmesa6; MUJOCO_GL=osmesa); with MUJOCO_GL "
    "unset sra.render tries both. With a display, MUJOCO_GL=glfw."
)
_GL_PROBE = "from mujoco.{0} import GLContext\nc = GLContext(8, 8)\nc.make_current()\nc.free()\n"
_probe_errors: dict = {}


class RenderError(RuntimeError):
    """No OpenGL context could be made for offscreen rendering."""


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


def warm_up(env, width: int = 480, height: int = 360) -> None:
    """Start the OpenGL context once and draw one frame of `env`'s model, then let it go: the first renderer of a
    process pays the backend's start-up (on a 2-core CPU with EGL/llvmpipe about 0.8 s, later ones about 0.1 s),
    which `sra-play` does here while its rollout compiles in the background."""
    model = _scene_model(env, width, height)
    renderer = make_renderer(model, width, height)
    try:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer.update_scene(data)
        renderer.render()
    finally:
        renderer.close()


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


def iter_frames(env, trajectory: Any, width: int = 480, height: int = 360,
                camera: Union[str, int, dict, mujoco.MjvCamera, None] = None, steps: Optional[Sequence[int]] = None,
                shadows: Optional[bool] = None, antialias: Optional[bool] = None) -> Iterator[np.ndarray]:
    """The pictures of `frames`, one at a time (each a new uint8 [height, width, 3] array): what a video writer
    consumes without the whole video in memory (`write_video`). The arguments are checked, and the renderer made,
    on the first `next()`."""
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
    if antialias is not None:
        model.vis.quality.offsamples = 4 if antialias else 0
    cam = _camera(env, model, camera)
    draw = getattr(env, "render_frame", None)
    data = mujoco.MjData(model)
    if shadows is None:
        shadows = _has_floor(model)
    renderer = make_renderer(model, width, height)
    try:
        for t in index:
            step_scene = {k: v[t] for k, v in scene.items()}
            if draw is not None:
                draw(model, step_scene, None)
            data.qpos[:] = qpos[t]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            if not shadows:
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            if draw is not None:
                draw(model, step_scene, renderer.scene)
            yield renderer.render()
    finally:
        renderer.close()


def _has_floor(model: mujoco.MjModel) -> bool:
    """Whether the model has a plane (a floor) that shadows fall on. Without one (the reacher's arm in space)
    shadows show nowhere, and on a CPU (llvmpipe) they cost about 3/4 of a frame's time."""
    return bool(np.any(np.asarray(model.geom_type) == int(mujoco.mjtGeom.mjGEOM_PLANE)))


def frames(env, trajectory: Any, width: int = 480, height: int = 360,
           camera: Union[str, int, dict, mujoco.MjvCamera, None] = None, steps: Optional[Sequence[int]] = None,
           shadows: Optional[bool] = None, antialias: Optional[bool] = None) -> np.ndarray:
    """uint8 [T, height, width, 3]: one picture per step of `trajectory` (or per index in `steps`), for any env.
    Every picture stays in memory (T x height x width x 3 bytes: 3,000 frames of 480x360 are 1.5 GB): for a video
    of a long rollout use `write_video`, which streams them to the file.

    trajectory: a `sra.agent.Trajectory` (`sra.rollout(...).trajectory`, or one built from recorded arrays).
    env: the env the trajectory came from: its CPU `mj_model`, and how it draws a step (`render_frame(model, scene,
      mjv_scene)`: the reacher colours its active target, a goal task draws its goal).
    camera: None (the env's own view, `render_camera`), a camera name of the model (the reacher's 'oblique',
      'front'; the walker's 'track'), one of the env's named views (the reacher's 'close'), a dict of `free_camera`
      arguments, a camera id (-1: MuJoCo's default free camera) or a `mujoco.MjvCamera`.
    shadows: None draws them where the model has a floor (the walker; not the reacher, whose arm casts them on
      nothing), True/False always/never.
    antialias: None keeps the model's multisampling (MuJoCo's default 4 samples per pixel), True sets 4, False
      none: on a CPU (llvmpipe) a frame then takes about a third of the time, with slightly jagged edges.
    """
    index = range(np.shape(trajectory.qpos)[0]) if steps is None else list(steps)
    out = None
    for j, frame in enumerate(iter_frames(env, trajectory, width, height, camera, index, shadows, antialias)):
        if out is None:
            out = np.empty((len(index),) + frame.shape, np.uint8)
        out[j] = frame
    return out if out is not None else np.empty((0, int(height), int(width), 3), np.uint8)


def write_video(env, trajectory: Any, path: Union[str, os.PathLike], width: int = 480, height: int = 360,
                camera: Union[str, int, dict, mujoco.MjvCamera, None] = None, steps: Optional[Sequence[int]] = None,
                fps: float = 12.5, shadows: Optional[bool] = None, antialias: Optional[bool] = None,
                progress: bool = False) -> str:
    """Render `trajectory` (or its `steps`) straight into a video file, one frame at a time: memory stays at a few
    frames whatever the length (a .gif keeps each frame as 1 byte per pixel until it is written; use .mp4 for long
    videos). The path is checked (`check_video_path`) before anything is rendered. progress: a tqdm bar on
    stderr. Returns the path."""
    path = check_video_path(path)
    index = range(np.shape(trajectory.qpos)[0]) if steps is None else list(steps)
    pictures = iter_frames(env, trajectory, width, height, camera, index, shadows, antialias)
    return save_video(pictures, path, fps=fps, progress=progress, total=len(index))


# ------------------------------------------------------------------------------------------------ saving
VIDEO_FORMATS = (".mp4", ".gif")
MP4_HELP = ("pip install imageio-ffmpeg (a dependency of sra: `pip install -e .` installs it; it brings its own "
            "ffmpeg), or write a .gif instead")


def ffmpeg_exe() -> str:
    """The ffmpeg binary that writes .mp4 (imageio-ffmpeg's own, or the one IMAGEIO_FFMPEG_EXE names); a
    RenderError with the fix when there is none."""
    try:
        import imageio_ffmpeg
    except ImportError as e:
        raise RenderError(f"writing .mp4 needs imageio-ffmpeg, which is not installed ({e}); {MP4_HELP}") from None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as e:
        raise RenderError(f"writing .mp4 needs ffmpeg, and imageio-ffmpeg found none ({e}); {MP4_HELP}") from None


def check_video_path(path: Union[str, os.PathLike]) -> str:
    """`path` as a str if a video can be written there: a .gif or .mp4 name (for .mp4 an ffmpeg is found) in an
    existing, writable directory; else a one-line error with the fix. Cheap: call it before rendering."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"a video path must be a str or os.PathLike, got {type(path).__name__}")
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in VIDEO_FORMATS:
        raise ValueError(f"unsupported video format {ext or '(none)'!r} for {path!r}: use .gif or .mp4")
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise ValueError(f"video path {path!r} is a directory: give a file name ending in {ext}")
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"cannot write the video {path!r}: directory {folder!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise PermissionError(f"cannot write the video {path!r}: directory {folder!r} is not writable")
    if ext == ".mp4":
        ffmpeg_exe()
    return path


class VideoWriter:
    """Writes frames (uint8 [H, W, 3], all the same size) to a .mp4 or .gif as they come.

    .mp4: the frames go raw through a pipe to ffmpeg (imageio-ffmpeg's binary), H.264 in yuv420p (odd sides are
    padded by one pixel) at x264's `ultrafast` preset: on a 2-core CPU 750 frames of 480x360 encode in 0.75 s
    instead of `veryfast`'s 1.2 s, into 135 instead of 44 KiB (the rendering beside it takes both cores). ffmpeg is
    started with `start_new_session=True` rather than imageio's `preexec_fn=os.setpgrp`: both keep a Ctrl-C in the
    terminal from killing the encoder mid-file, but a `preexec_fn` runs Python in the forked child, which runs JAX's
    at-fork hook ("os.fork() was called ... will likely lead to a deadlock") and can deadlock a multithreaded
    process; `start_new_session` is done by the C fork-exec without Python code, so nothing is warned or risked.
    .gif: Pillow; each frame is kept as a palette image (1 byte per pixel) until `close` writes the file.
    Use as a context manager: leaving it, even by an exception (Ctrl-C), finishes the file with the frames so far.
    """

    def __init__(self, path: Union[str, os.PathLike], fps: float = 12.5):
        self.path = check_video_path(path)
        if not (isinstance(fps, (int, float, np.number)) and np.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a number > 0, got {fps!r}")
        self.fps = float(fps)
        self.ext = os.path.splitext(self.path)[1].lower()
        self.count = 0
        self.size = None  # (height, width)
        self._proc = None
        self._log = None
        self._images = []

    def append(self, frame) -> None:
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[-1] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"a frame must be uint8 [H, W, 3] (as render.frames gives), got {frame.dtype} "
                             f"{frame.shape}")
        if self.size is None:
            self.size = frame.shape[:2]
            if self.ext == ".mp4":
                self._start(*self.size)
        elif frame.shape[:2] != self.size:
            raise ValueError(f"frame {self.count} is {frame.shape[1]}x{frame.shape[0]}, the video "
                             f"{self.size[1]}x{self.size[0]}: every frame must have the same size")
        if self.ext == ".gif":
            from PIL import Image
            # The palette Pillow's GIF writer would pick for the RGB frame, made now (1 byte per pixel kept).
            self._images.append(Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE))
        else:
            try:
                self._proc.stdin.write(np.ascontiguousarray(frame).tobytes())
            except (BrokenPipeError, OSError):
                raise RenderError(f"ffmpeg stopped while writing {self.path!r}: {self._ffmpeg_log()}") from None
        self.count += 1

    def _start(self, height: int, width: int) -> None:
        import tempfile
        self._log = tempfile.TemporaryFile()
        cmd = [ffmpeg_exe(), "-y", "-loglevel", "error", "-nostdin", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{width}x{height}", "-r", f"{self.fps:g}", "-i", "pipe:0", "-an", "-c:v", "libx264",
               "-preset", "ultrafast", "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
               "-movflags", "+faststart", self.path]
        # start_new_session: see the class docstring (no preexec_fn, so no fork-time Python in the child).
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log,
                                      start_new_session=True)

    def _ffmpeg_log(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = [ln for ln in self._log.read().decode(errors="replace").splitlines() if ln.strip()]
        return lines[-1] if lines else "no message"

    def close(self) -> str:
        """Finish the file; returns its path. A video of no frames is an error (nothing is written)."""
        if self.count == 0:
            self._abort()
            raise ValueError(f"no frames to write to {self.path!r}")
        if self.ext == ".gif":
            images, self._images = self._images, []
            if images:
                images[0].save(self.path, save_all=True, append_images=images[1:],
                               duration=int(round(1000 / self.fps)), loop=0, optimize=False)
            return self.path
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.stdin.close()
            code = proc.wait()
            if code != 0:
                raise RenderError(f"ffmpeg could not write {self.path!r} (exit status {code}): {self._ffmpeg_log()}")
        return self.path

    def _abort(self) -> None:
        self._images = []
        if self._proc is not None:
            self._proc.stdin.close()
            self._proc.wait()
            self._proc = None

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if not self.count:
            self._abort()
        elif kind is None:
            self.close()
        else:  # finish the file with the frames so far, without hiding the exception that stopped it
            try:
                self.close()
            except Exception:  # noqa: BLE001
                pass


def save_video(frames, path: Union[str, os.PathLike], fps: float = 12.5, *, progress: bool = False,
               total: Optional[int] = None) -> str:
    """Write frames to `path` (.gif or .mp4, both with sra's dependencies) and return the path.

    frames: uint8 [T, H, W, 3] (what `frames` returns) or any iterable of uint8 [H, W, 3] frames (e.g.
    `iter_frames(...)`: then the video is written as they come, never held). The default 12.5 fps is the
    reacher's real time: one decision is 4 physics steps of 0.02 s. A GIF stores a run of identical frames (the
    arm at rest) as one frame shown for their summed duration. progress: a tqdm bar on stderr (total: the
    number of frames, when `frames` is an iterator)."""
    if isinstance(frames, (str, os.PathLike)):
        raise TypeError(f"save_video(frames, path): the first argument is the frames and the second the path, got a "
                        f"path ({os.fspath(frames)!r}) first; call save_video(video, {os.fspath(frames)!r})")
    path = check_video_path(path)
    if isinstance(frames, np.ndarray) or (hasattr(frames, "shape") and hasattr(frames, "dtype")):
        video = np.asarray(frames)
        if video.ndim != 4 or video.shape[-1] != 3 or video.shape[0] < 1:
            raise ValueError(f"frames must be uint8 [T >= 1, H, W, 3] or an iterable of [H, W, 3] frames, got "
                             f"shape {video.shape}")
        if video.dtype != np.uint8:
            raise ValueError(f"frames must be uint8 (as render.frames returns), got {video.dtype}")
        total = video.shape[0]
        frames = iter(video)
    elif not isinstance(frames, Iterable):
        raise TypeError(f"frames must be a uint8 array [T, H, W, 3] or an iterable of frames, got "
                        f"{type(frames).__name__}")
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=total, unit="frame", desc=f"video {os.path.basename(path)}", file=sys.stderr,
                   dynamic_ncols=True, leave=False)
    try:
        with VideoWriter(path, fps) as writer:
            for frame in frames:
                writer.append(frame)
                if bar is not None:
                    bar.update(1)
        return path
    finally:
        if bar is not None:
            bar.close()
