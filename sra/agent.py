"""Use what you trained: load a learner from its run directory, act with its policy, roll it out, watch it.

    agent = sra.load("runs/sequential_reacher-...", learner=0)   # the newest checkpoint of learner 0
    action = agent.policy(obs)                                   # deterministic; policy(obs, key) samples
    out = sra.rollout(agent, episodes=2)                         # trajectory + the finished episodes' statistics
    video = sra.render.frames(agent.env, out.trajectory)         # any env, its own camera (all frames in memory)
    sra.render.write_video(agent.env, out.trajectory, "x.mp4")   # or straight into a video file

A rollout runs the env through the training stack (auto-reset with carry-over, the learner's traced env fields)
with the curricula's inputs as they stood at the end of the learner's training (the movement penalty on if its
onset was reached, McSAGG's joint ranges at its ψ), in one jitted `lax.scan`: no re-compilation per episode.
`python -m sra.agent RUN_DIR` / `sra-play RUN_DIR` prints the episodes' statistics and, with `--video`, renders
them into a video (by default one frame per 4 decisions, 480x360, 4 x real time; `--every`, `--size`, `--fps`).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import sys
from typing import Any, Dict, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from sra import checkpoint as ckpt
from sra import ppo
from sra.config import pinned_precision
from sra.envs.base import episode_stats_of

ACTIONS = ("deterministic", "sample", "random", "zero")


@dataclasses.dataclass
class Agent:
    """One learner of a run: its config, env, networks and trained state (unbatched)."""

    config: Any               # sra.config.Config
    trainer: Any              # sra.loop.Trainer (env, nets, curricula)
    learners: Any             # sra.sweep.Learners: the run's learner table
    index: int                # this learner's row
    state: Any                # its TrainState (learner params and normaliser, curricula states, counters)
    run_dir: Optional[str] = None
    updates_done: int = 0

    @property
    def env(self):
        return self.trainer.env

    @property
    def nets(self):
        return self.trainer.nets

    @property
    def learner(self) -> ppo.Learner:
        return self.state.learner

    @property
    def hyper(self):
        return _hyper_of(self.learners, self.index)

    @property
    def seed(self) -> int:
        return int(self.learners.seed[self.index])

    @property
    def condition(self) -> str:
        return str(self.learners.conditions[int(self.learners.condition[self.index])]["name"])

    def policy(self, obs, key: Optional[jax.Array] = None, deterministic: Optional[bool] = None) -> jax.Array:
        """The env action for `obs` [..., O]: the policy's mean, or a sample when `key` is given (or
        deterministic=False, with key PRNGKey(0))."""
        deterministic = key is None if deterministic is None else deterministic
        return _act(self.nets, "deterministic" if deterministic else "sample")(
            self.learner, jnp.asarray(obs, jnp.float32), jax.random.PRNGKey(0) if key is None else key)


def _act(nets, mode: str, action_size: Optional[int] = None):
    def act(learner, obs, key):
        if mode == "zero":
            return jnp.zeros(obs.shape[:-1] + (action_size,), jnp.float32)
        if mode == "random":
            return jax.random.uniform(key, obs.shape[:-1] + (action_size,), jnp.float32, -1.0, 1.0)
        norm = ppo.normalize(nets, learner, obs)
        if mode == "deterministic":
            return ppo.deterministic_action(nets, learner.params, norm)
        return ppo.sample_action(nets, learner.params, norm, key)[1]
    return act


def _hyper_of(learners, index: int):
    """Learner `index`'s row of the learner table's traced values (what its programs take as `hyper`)."""
    return jax.tree.map(lambda x: x[index], learners.hyper)


def load(run_dir: str, learner: int = 0, checkpoint: Optional[int] = None) -> Agent:
    """Learner `learner` (a row of the run's learner table; negative counts from the end) of the run in
    `run_dir`, from its newest checkpoint (or `checkpoint`, an update number)."""
    return _restore(_read_run(run_dir, learner, checkpoint))


class _RunSpec(NamedTuple):
    """What a run directory says before any array is read: enough to build (and compile) a learner's programs."""
    run_dir: str
    config: Any
    learners: Any
    index: int
    step: int
    abstract: Any             # the run's batched TrainState as ShapeDtypeStructs (what the checkpoint holds)

    @property
    def one(self):
        """One learner's TrainState as ShapeDtypeStructs: the shapes `_restore` gives the Agent."""
        return jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape[1:], a.dtype), self.abstract)


def _read_run(run_dir: str, learner: int = 0, checkpoint: Optional[int] = None) -> _RunSpec:
    from sra.config import Config
    from sra.learners import Learners
    from sra.loop import cached_trainer
    from sra.programs import compile_programs, pad

    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"run directory {run_dir!r} does not exist")
    spec = ckpt.read_json(os.path.join(run_dir, "config.json"))
    config = Config.from_json(spec["config"])
    learners = Learners.from_json(spec["learners"])
    n = learners.size
    if not -n <= int(learner) < n:
        raise ValueError(f"learner {learner} is out of range: {run_dir} holds {n} learner(s) (0..{n - 1})")
    saver = ckpt.Checkpointer(run_dir)
    try:
        step = saver.latest() if checkpoint is None else int(checkpoint)
    finally:
        saver.close()
    if step is None:
        raise ckpt.CheckpointError(f"{run_dir} has no checkpoint yet (checkpoints/ is empty): nothing to load; "
                                   f"resume the run with --resume {run_dir}")
    padded = compile_programs(config, n).padded
    abstract = jax.eval_shape(jax.vmap(cached_trainer(config).init), pad(learners.hyper, padded),
                              pad(learners.keys(), padded))
    return _RunSpec(run_dir, config, learners, int(learner) % n, int(step), abstract)


def _restore(spec: _RunSpec) -> Agent:
    from sra.loop import cached_trainer
    saver = ckpt.Checkpointer(spec.run_dir)
    try:
        state = saver.restore(spec.abstract, spec.step)
    finally:
        saver.close()
    # One learner's row, sliced on the host and put back with device_put: indexing each device array would compile
    # a gather per leaf shape (about 1.3 s of a 3-episode sra-play on a 2-core CPU), and jnp.asarray a conversion
    # per leaf shape (0.4-0.7 s).
    one = jax.tree.map(lambda x: jax.device_put(np.asarray(x)[spec.index]), state)
    return Agent(spec.config, cached_trainer(spec.config), spec.learners, spec.index, one, spec.run_dir, spec.step)


def from_result(result, learner: int = 0) -> Agent:
    """An `Agent` of an in-memory `sra.sweep.Result` (no run directory needed)."""
    from sra.loop import cached_trainer
    n = result.learners.size
    if not -n <= int(learner) < n:
        raise ValueError(f"learner {learner} is out of range: the result has {n} learner(s)")
    index = int(learner) % n
    one = jax.tree.map(lambda x: jnp.asarray(x[index]), result.state)
    return Agent(result.config, cached_trainer(result.config), result.learners, index, one, result.run_dir,
                 int(np.asarray(one.update)))


class Trajectory(NamedTuple):
    """What one env did over T decisions: the state *before* each decision (t = 0 is the reset state), what the env
    draws of it (`scene`, the env's `render_scene`), and the decision's reward, done and per-decision metrics.
    Scene and metric entries read as attributes too: the reacher's `traj.active`, `traj.isi`, `traj.touched` (the
    env's `flag_metrics` are booleans here). `sra.render` draws it."""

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
                return value
        raise AttributeError(f"Trajectory has no field, scene entry or metric {name!r}")

    @property
    def num_steps(self) -> int:
        return int(np.shape(self.qpos)[0])


class Rollout(NamedTuple):
    trajectory: Trajectory
    episodes: Dict[str, np.ndarray]   # per finished episode: return, length and the env's declared statistics


_PLAYS: dict = {}

QUICK_COMPILE = {"xla_cpu_use_fusion_emitters": False}
"""XLA options for the rollout, a program compiled for one short run (3,000 decisions take ~0.1 s; its compile ~5 s
on a 2-core CPU): XLA:CPU's classic elemental emitters instead of its MLIR fusion emitters compile it about 40 %
faster (6.6 -> 3.9 s, BENCHMARKS.md). Only float rounding differs from XLA's defaults; the training programs
keep those. The XLA of jax 0.11 has only the fusion emitters and rejects the option: there the rollout compiles
with the defaults (`quick_compile_options`)."""


@functools.lru_cache(maxsize=None)
def quick_compile_options() -> Dict[str, Any]:
    """QUICK_COMPILE where the backend is a CPU whose XLA knows those options, else none (XLA's defaults)."""
    if jax.default_backend() != "cpu":
        return {}
    try:
        jax.jit(lambda x: x + 1, compiler_options=QUICK_COMPILE)(np.float32(0)).block_until_ready()
    except jax.errors.JaxRuntimeError:  # "No such compile option": an XLA without the classic emitters
        return {}
    return dict(QUICK_COMPILE)


def play(env, nets=None, learner=None, *, key=None, num_steps: int = 1000, actions: Optional[str] = None,
         hyper=None, state=None, curricula=()) -> Rollout:
    """Roll one env out for `num_steps` decisions through the training stack; see `rollout`. With `hyper` and the
    learner's `state` (its TrainState), each of `curricula` (the trainer's) writes its inputs as they stood at the
    end of training (`inputs_at`)."""
    actions = ("deterministic" if learner is not None else "random") if actions is None else actions
    if actions not in ACTIONS:
        raise ValueError(f"actions must be one of {', '.join(ACTIONS)}, got {actions!r}")
    if actions in ("deterministic", "sample") and (learner is None or nets is None):
        raise ValueError(f"actions={actions!r} needs a learner and its networks (sra.load or sra.from_result)")
    num_steps = int(num_steps)
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps!r}")
    key = jax.random.PRNGKey(0) if key is None else key
    curricula = tuple(curricula) if hyper is not None and state is not None else ()
    out = jax.device_get(_play_program(env, nets, actions, num_steps, curricula)(learner, hyper, state, key))
    done = np.asarray(out["done"]) > 0
    flags = set(getattr(env, "flag_metrics", ()))
    traj = Trajectory(np.asarray(out["qpos"]), np.asarray(out["reward"]), done,
                      {k: np.asarray(v) for k, v in out["scene"].items()},
                      {k: np.asarray(v) > 0 if k in flags else np.asarray(v) for k, v in out["metrics"].items()})
    names = [st.name for st in episode_stats_of(env)]  # the env's declared order (device_get sorts dict keys)
    return Rollout(traj, {k: np.asarray(out["episode"][k])[done] for k in names})


class _Program:
    """A rollout program of `play` (kept, with the env and networks its cache key names by id, in `_PLAYS`), and
    the executable `_compile_ahead` made of it, if any."""

    def __init__(self, env, nets, jitted):
        self.env, self.nets, self.jitted = env, nets, jitted
        self.ahead = None     # a Future of a Compiled, from _compile_ahead

    def __call__(self, *args):
        if self.ahead is not None:
            try:
                return self.ahead.result()(*args)
            except TypeError:  # arguments of other shapes or types than it was compiled for: the jitted program
                pass
        return self.jitted(*args)


def _play_program(env, nets, actions: str, num_steps: int, curricula) -> _Program:
    """`play`'s jitted rollout of `num_steps` decisions (built once per env, networks, actions and curricula)."""
    from sra.envs.wrappers import wrap_for_training
    from sra.loop import write_loop_inputs

    cache = (id(env), id(nets), actions, num_steps, tuple(map(id, curricula)))
    if cache not in _PLAYS:
        stack = wrap_for_training(env, 1, action_ranges=any(c.action_ranges for c in curricula),
                                  unbatched_one=True)
        act = _act(nets, actions, env.action_size)
        stats = [s for s in episode_stats_of(env)]
        metric_names = tuple(getattr(env, "step_metrics", ()))
        scene_of = getattr(env, "render_scene", lambda s: {})

        def inputs(s, hyper, state):
            """The curricula's inputs as they stood at the end of the learner's training."""
            return write_loop_inputs(s, [c.inputs_at(state.curricula[c.name], s, state, hyper) for c in curricula])

        def run(learner, hyper, state, key):
            k_reset, k_run = jax.random.split(key)
            s = stack.reset(jax.random.split(k_reset, 1))
            if hyper is not None and hyper.env:
                s = jax.vmap(env.with_params, in_axes=(0, None))(s, hyper.env)
            s = inputs(s, hyper, state)

            def step(s, k):
                nxt = stack.step(s, act(learner, s.obs, k))
                squeeze = lambda tree: jax.tree.map(lambda x: x[0], tree)  # noqa: E731
                out = {"qpos": s.pipeline_state.qpos[0], "reward": nxt.reward[0], "done": nxt.done[0],
                       "scene": squeeze(jax.vmap(scene_of)(s)),
                       "metrics": {k: nxt.metrics[k][0] for k in metric_names if k in nxt.metrics},
                       "episode": {st.name: nxt.metrics[f"ep_{st.name}"][0] for st in stats}}
                return inputs(nxt, hyper, state), out

            _, out = jax.lax.scan(step, s, jax.random.split(k_run, num_steps))
            return out

        _PLAYS[cache] = _Program(env, nets, jax.jit(run if nets is None else pinned_precision(nets.config, run),
                                                    compiler_options=quick_compile_options()))
    return _PLAYS[cache]


def _compile_ahead(agent_spec: "_RunSpec", *, key, num_steps: int, actions: str):
    """Trace `play`'s rollout for the learner `agent_spec` names from its shapes alone (this thread) and compile it
    in a background thread (XLA releases the GIL), so that restoring the checkpoint and starting the renderer run
    meanwhile; the `play` call with the restored learner then uses the compiled program."""
    import concurrent.futures
    from sra.loop import cached_trainer
    trainer = cached_trainer(agent_spec.config)
    one = agent_spec.one
    program = _play_program(trainer.env, trainer.nets, actions, num_steps, tuple(trainer.curricula))
    lowered = program.jitted.lower(one.learner, _hyper_of(agent_spec.learners, agent_spec.index), one, key)
    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="sra-play-compile")
    program.ahead = pool.submit(lowered.compile)
    pool.shutdown(wait=False)
    return program.ahead


def rollout(agent, steps: Optional[int] = None, key: Optional[jax.Array] = None, *, episodes: Optional[int] = None,
            actions: str = "deterministic") -> Rollout:
    """Roll `agent` (an `Agent`, or a bare env for random or zero actions) out for `steps` decisions, or for
    `episodes` whole episodes of a fixed-length env (default one episode, or 1000 decisions).

    actions: 'deterministic' (the policy's mean), 'sample' (the stochastic policy), 'random' (uniform in [-1, 1]) or
    'zero'. Returns the `Trajectory` (what `sra.render.frames` draws) and the statistics of every episode that
    finished, per statistic the env declares (`return`, `length`, the reacher's `touches`, ...)."""
    env = agent.env if isinstance(agent, Agent) else agent
    steps = _num_steps(env, steps, episodes)
    if not isinstance(agent, Agent):
        if actions in ("deterministic", "sample"):
            raise ValueError(f"actions={actions!r} needs an Agent (sra.load); a bare env plays 'random' or 'zero'")
        return play(env, key=key, num_steps=steps, actions=actions)
    return play(env, agent.nets, agent.learner, key=key, num_steps=steps, actions=actions, hyper=agent.hyper,
                state=agent.state, curricula=agent.trainer.curricula)


def _num_steps(env, steps: Optional[int], episodes: Optional[int]) -> int:
    """`rollout`'s decisions: `steps`, or `episodes` (default 1) whole episodes of the env's length (or 1000)."""
    if steps is not None:
        if episodes is not None:
            raise ValueError("give steps or episodes, not both")
        return steps
    length = getattr(env, "fixed_episode_length", None) or getattr(getattr(env, "config", None),
                                                                     "episode_length", 1000)
    return length * (1 if episodes is None else int(episodes))


# ------------------------------------------------------------------------------------------------- sra-play
VIDEO_EVERY = 4
"""sra-play's default --every: one frame per 4 decisions (a 3-episode video of the reacher is 750 frames)."""
VIDEO_SIZE = "480x360"
"""sra-play's default --size."""
COMPILE_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "sra", "xla")
"""sra-play's default --compile-cache (overridden by the environment variable SRA_COMPILE_CACHE; empty = off)."""
COMPILE_CACHE_BYTES = 2 ** 30
"""The compile cache's size cap: least recently used programs are evicted beyond it."""


def enable_compile_cache(path: str) -> None:
    """Keep compiled XLA programs in `path` (JAX's persistent compilation cache), so a later process that compiles
    the same program (sra-play of any run with the same env and network shapes) loads it instead: on a 2-core CPU
    the rollout's compile is about 5 s of a 3-episode sra-play. Only programs that took >= 1 s to compile are kept.
    Reads and writes hold a file lock (the size cap turns JAX's locking on), so concurrent processes are safe.
    A path that is a file, or a directory that cannot be made, is a ValueError naming it (sra-play's and train.py's
    `--compile-cache`)."""
    import filelock  # noqa: F401  (a dependency: JAX only locks the cache when it is importable)
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"--compile-cache {path} is a file, not a directory")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--compile-cache {path}: {e.strerror or e}") from None
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_compilation_cache_max_size", COMPILE_CACHE_BYTES)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def _size(text: str):
    try:
        width, height = (int(x) for x in str(text).lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be WxH, e.g. 480x360; got {text!r}") from None
    if width < 1 or height < 1:
        raise argparse.ArgumentTypeError(f"width and height must be >= 1, got {text!r}")
    return width, height


def parser() -> argparse.ArgumentParser:
    from sra.errors import OneLineParser, positive_int
    p = OneLineParser(prog="sra-play", description="Play a trained learner of a run directory: print each "
                      "episode's statistics, optionally write a video.")
    p.add_argument("run_dir")
    p.add_argument("--learner", type=int, default=0, help="row of the run's learner table (default 0)")
    p.add_argument("--episodes", type=positive_int, default=1, help="whole episodes to play (default 1)")
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes' randomness")
    p.add_argument("--video", default=None, help="write a video (.mp4 or .gif) of the episodes; the path is "
                   "checked before anything is rendered, and frames go straight into the file")
    p.add_argument("--every", type=positive_int, default=VIDEO_EVERY, help="render every K-th decision "
                   f"(default {VIDEO_EVERY}; 1 = every decision)")
    p.add_argument("--fps", type=_positive_float, default=None, help="video frames per second (default: the "
                   "env's decisions per second, so the video plays at --every x real time)")
    p.add_argument("--size", type=_size, default=VIDEO_SIZE, help=f"video frame size WxH (default {VIDEO_SIZE})")
    p.add_argument("--camera", default=None, help="the env's camera or view (default: the env's own)")
    p.add_argument("--antialias", action="store_true", help="multisample the frames (smoother edges; on a CPU "
                   "about 3 x the rendering time)")
    p.add_argument("--compile-cache", default=os.environ.get("SRA_COMPILE_CACHE", COMPILE_CACHE), metavar="DIR",
                   help="keep the compiled rollout here so the next sra-play of a run of the same shapes skips the "
                   f"compile (default $SRA_COMPILE_CACHE or {COMPILE_CACHE}; '' = off)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar while rendering")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def main(argv=None) -> int:
    """`sra-play RUN_DIR [--learner N] [--episodes K] [--video out.mp4 [--every K] [--fps F] [--size WxH]]`: a
    trained learner's episodes. Every expected error is one line and exit status 2; Ctrl-C while the video is
    written keeps the frames so far (a playable file) and exits 130."""
    args = parser().parse_args(argv)
    try:
        return _play_main(args)
    except Exception as e:  # noqa: BLE001  (every expected failure: one line, exit 2; --debug for the traceback)
        if args.debug or not _expected(e):
            raise
        print(f"sra-play: error: {e}", file=sys.stderr)
        return 2


def _expected(e: Exception) -> bool:
    from sra.render import RenderError
    return isinstance(e, (ValueError, TypeError, OSError, ckpt.CheckpointError, RenderError, RuntimeError))


def _play_main(args) -> int:
    import threading
    from sra import render
    from sra.loop import cached_trainer
    width, height = args.size if isinstance(args.size, tuple) else _size(args.size)
    if args.compile_cache:
        enable_compile_cache(args.compile_cache)
    probe = None
    if args.video:
        render.check_video_path(args.video)  # before the load, the rollout and the rendering
        # Which headless GL backend starts is checked in a subprocess; let it run while JAX compiles the rollout.
        probe = threading.Thread(target=render.gl_backend, daemon=True)
        probe.start()
    spec = _read_run(args.run_dir, args.learner)
    key, actions = jax.random.PRNGKey(args.seed), "sample" if args.stochastic else "deterministic"
    env = cached_trainer(spec.config).env
    steps = _num_steps(env, None, args.episodes)
    # The rollout compiles in the background while the checkpoint is restored and the renderer starts.
    _compile_ahead(spec, key=key, num_steps=steps, actions=actions)
    agent = _restore(spec)
    if args.video:
        probe.join()
        render.warm_up(env, width, height)
    out = rollout(agent, steps, key=key, actions=actions)
    print(f"{args.run_dir}: learner {agent.index} (condition '{agent.condition}', seed {agent.seed}), "
          f"update {agent.updates_done}, {'stochastic' if args.stochastic else 'deterministic'} policy")
    names = list(out.episodes)
    print("| episode | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for i in range(len(next(iter(out.episodes.values()), []))):
        print(f"| {i + 1} | " + " | ".join(f"{float(out.episodes[k][i]):.4g}" for k in names) + " |")
    if not args.video:
        return 0
    drawn = range(0, out.trajectory.num_steps, args.every)  # the decisions that get a frame
    real_fps = 1.0 / float(agent.env.dt)
    fps = args.fps or real_fps
    speed = fps * args.every / real_fps
    bar = None
    if not args.no_progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(drawn), unit="frame", desc="rendering", file=sys.stderr, dynamic_ncols=True,
                   leave=False)
    writer = render.VideoWriter(args.video, fps)
    try:
        with writer:
            for frame in render.iter_frames(agent.env, out.trajectory, width, height, camera=args.camera,
                                            steps=drawn, antialias=args.antialias):
                writer.append(frame)
                if bar is not None:
                    bar.update(1)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        kept = f"the first {writer.count} frames are in {writer.path}" if writer.count else "no video was written"
        print(f"stopped by Ctrl-C while rendering: {kept}")
        return 130
    if bar is not None:
        bar.close()
    per = "every decision" if args.every == 1 else f"one per {args.every} decisions"
    print(f"video: {writer.path} ({writer.count} frames of {width}x{height}, {per}, at {fps:g} fps = {speed:g} x "
          "real time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
