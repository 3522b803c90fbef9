"""Run many learners as one program: the grid of traced `Hyper` leaves × seeds, sharded, chunked, saved.

`grid(...)` builds a `Learners` table (one row per learner: its condition, seed and hyperparameters);
`run(config, learners, run_dir)` is the host loop used by `train.py` for single runs (a table of one) and
for sweeps alike: `jit(vmap(init))` once, then `jit(vmap(run_chunk))` over chunks of updates, with the
learner axis sharded over every local device (no collective ever crosses it). Between chunks it shows
progress (per-condition mean return), appends the metrics, checks for NaNs and checkpoints the whole
sweep state; `run(..., resume=True)` continues from the newest checkpoint and gives the same result as
never stopping.

`from_conditions(base, seeds, [{name, **hyper fields}, ...])` builds a table of conditions that are not a
product grid (e.g. the SAGG study's samplers); `run(..., on_chunk=hook)` calls a study's hook after every chunk
(an evaluation between chunks, snapshots).

A learner's key is `PRNGKey(seed)` whatever its condition (common random numbers across conditions), so
seed s of any sweep equals a single run with `--seed s` and the same hyperparameters.

The learner table is `sra.learners`, the compiled programs `sra.programs`; this module is the host loop (set-up,
chunks, checkpoints, signals) and re-exports the table's builders, so `sweep.grid(...)` and `sweep.run(...)` read
as one API.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
import time
from typing import Any, Callable, Dict, List, Optional

import jax
import jax.numpy as jnp
import numpy as np

from sra import checkpoint as ckpt
from sra import distributed
from sra.config import Config
# The learner table and the compiled programs live in their own modules; their public names are sweep's API too.
from sra.learners import (Learners, coincidences, coinciding_conditions, condition_name,  # noqa: F401
                          describe_coincidences, env_defaults, from_conditions, grid)
from sra.loop import check_hyper
from sra.programs import Programs, compile_programs, pad  # noqa: F401
from sra.runlog import MetricsLog, Progress


class TrainingError(RuntimeError):
    pass


@dataclasses.dataclass
class Result:
    run_dir: Optional[str]
    metrics: Dict[str, np.ndarray]  # {name: [L, U]}
    state: Any                      # stacked TrainState (padded learners included)
    learners: Learners
    config: Config
    wall_seconds: float
    compile_seconds: float
    interrupted: Optional[str] = None  # the signal's name when SIGINT/SIGTERM stopped the run after a chunk
    updates_done: int = 0


def run(config: Config, learners: Learners, run_dir: Optional[str] = None, *, resume: bool = False,
        checkpoint_every: Optional[int] = None, stop_after_updates: Optional[int] = None,
        progress="bar", log_format: str = "csv", tensorboard: bool = False,
        sharded: bool = True, summary_freq: Optional[int] = None, extra: Optional[Dict[str, Any]] = None,
        extend: bool = False,
        on_chunk: Optional[Callable[[int, Any, Any], Optional[Dict[str, np.ndarray]]]] = None) -> Result:
    """Train every learner of `learners` for `config.total_steps`, as one sharded program.

    checkpoint_every: learner steps between checkpoints (rounded to whole chunks); None = end only.
    stop_after_updates: stop (with a checkpoint) once this many updates are done — for tests of resume.
    progress: 'bar', 'lines' or False.
    extend: with resume, `config` has a larger budget than the run's config.json, which is updated (the run goes on
    to the new total; lr, epsilon and beta follow their schedules over `schedule_steps` as before).
    on_chunk: called after every chunk as on_chunk(updates_done, state, hyper) (padded learner axis) before the
    state moves on; it may return {name: [L]} values (e.g. an evaluation), stored as that chunk's last update's
    metric (NaN at the chunk's other updates). It must return the same names every time.
    """
    config = config.validate()
    check_hyper(config, learners.hyper)
    coinciding = coincidences(config, learners) if len(learners.conditions) > 1 else []
    if coinciding and distributed.is_main():  # said at the start: which conditions are one program, and why
        print(describe_coincidences(config, learners), flush=True)
    if summary_freq is None:
        summary_freq = default_summary_freq(config)
    programs = compile_programs(config, learners.size, sharded)
    # Every process builds the same table and places its own devices' shards (sra.distributed).
    hyper, keys = programs.place(learners.hyper), programs.place(learners.keys())
    main = distributed.is_main()  # process 0 alone writes the run directory's files and shows progress

    saver = None
    if run_dir is not None:
        if os.path.exists(run_dir) and not os.path.isdir(run_dir):
            raise TrainingError(f"--out {run_dir} is a file, not a directory: choose another run directory")
        if main:
            os.makedirs(run_dir, exist_ok=True)
        spec = {"config": config.to_json(), "steps": config.total_steps, "summary_freq": summary_freq,
                "num_updates": config.num_updates, "buffer_size": config.buffer_size,
                "conditions": learners.conditions, "learners": learners.to_json(),
                "env_values": config.env_values(), "padded_learners": programs.padded,
                "coinciding_conditions": [names for names, _ in coinciding], **(extra or {})}
        spec_path = os.path.join(run_dir, "config.json")
        started = has_checkpoint(run_dir)
        if resume and not started:  # stopped before its first checkpoint: nothing to continue, start it again
            print(f"{run_dir} has no checkpoint yet: starting the run from the beginning")
            resume = False
        elif not resume and started:
            raise TrainingError(f"{run_dir} already holds a run; pass --resume {run_dir} to continue it "
                                "or choose another --out (nothing was overwritten)")
        if not resume and main:
            if os.path.exists(spec_path) and not _same_run(ckpt.read_json(spec_path), spec):
                raise TrainingError(f"{run_dir} holds another run's config.json (no checkpoint yet); choose another "
                                    f"--out or delete {spec_path} (nothing was overwritten)")
            ckpt.write_json(spec_path, spec)
        elif extend and main:
            ckpt.write_json(spec_path, dict(ckpt.read_json(spec_path), config=spec["config"], steps=spec["steps"],
                                            num_updates=spec["num_updates"],
                                            coinciding_conditions=spec["coinciding_conditions"]))
        if resume:
            _check_layout(ckpt.read_json(spec_path), programs.padded, learners.size)
        saver = ckpt.Checkpointer(run_dir)
    log = MetricsLog(run_dir, learners.table(), [c["name"] for c in learners.conditions], log_format,
                     tensorboard) if run_dir and main else None
    if not main:
        progress = False

    # SIGINT / SIGTERM (Ctrl-C, `timeout`, a cluster's pre-emption) finish the chunk in flight (or the compile),
    # checkpoint it and return: the run then continues with --resume exactly as if it had never stopped. A second
    # signal stops at once.
    received: List[int] = []
    handlers = {}

    def on_signal(signum, frame):
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, on_signal)
    try:
        return _run_loop(_Session(config, learners, run_dir, resume, checkpoint_every, stop_after_updates,
                                  progress, log, saver, programs, hyper, keys, on_chunk, received))
    finally:
        for sig, old in handlers.items():
            signal.signal(sig, old)
        if saver is not None:
            saver.close()


@dataclasses.dataclass
class _Session:
    """What the host loop works with, as `run` set it up."""

    config: Config
    learners: Learners
    run_dir: Optional[str]
    resume: bool
    checkpoint_every: Optional[int]   # learner steps between checkpoints (None: at the end only)
    stop_after_updates: Optional[int]
    progress: Any                     # Progress mode: 'bar', 'lines' or False
    log: Optional[MetricsLog]         # process 0 of a run with a directory
    saver: Optional[ckpt.Checkpointer]
    programs: Programs
    hyper: Any                        # the padded, sharded learner table's Hyper
    keys: Any                         # its keys
    on_chunk: Optional[Callable]
    received: List[int]               # signals received so far (the handler appends)


def _run_loop(session: _Session) -> "Result":
    config, learners, run_dir, resume = session.config, session.learners, session.run_dir, session.resume
    log, saver, programs, hyper, keys = session.log, session.saver, session.programs, session.hyper, session.keys
    on_chunk, received = session.on_chunk, session.received
    checkpoint_every, stop_after_updates = session.checkpoint_every, session.stop_after_updates
    progress = session.progress
    t0 = time.time()
    state = programs.init(hyper, keys)
    jax.block_until_ready(state)
    done = 0
    if resume:
        if saver is None:
            raise TrainingError("resume needs a run directory")
        latest = saver.latest()
        if latest is None:
            raise TrainingError(f"nothing to resume in {run_dir}: no checkpoint under {run_dir}/checkpoints")
        state = saver.restore(ckpt.abstract_like(state), latest)
        done = int(latest)
        if log is not None:
            log.load(done)
    compile_s = 0.0
    chunk_n = config.updates_per_chunk
    total = config.num_updates
    every = None if checkpoint_every is None else max(1, math.ceil(checkpoint_every / config.buffer_size))
    last_saved = done
    bar = Progress(total, done, config.buffer_size * learners.size, mode=progress)
    collected: List[Dict[str, np.ndarray]] = []
    last_return: Dict[str, float] = {}
    if done < total:
        bar.note(f"compiling the training program for {programs.padded} learner(s) (once per config; the first "
                 "chunk includes it) ...")
    try:
        while done < total:
            # Chunks start at multiples of updates_per_chunk, so a resumed run replays the same schedule.
            n = min(chunk_n - done % chunk_n, total - done)
            tc = time.time()
            state, metrics = programs.chunk(state, hyper, n, jnp.int32(done))
            metrics = {k: v[: learners.size] for k, v in distributed.to_host(metrics).items()}
            if compile_s == 0.0:
                compile_s = time.time() - tc
            _check_finite(metrics, learners, done)
            done += n
            if on_chunk is not None:
                for k, v in (on_chunk(done, state, hyper) or {}).items():
                    column = np.full((learners.size, n), np.nan, np.float32)
                    column[:, -1] = distributed.to_host(v)[: learners.size]
                    metrics[k] = column
            collected.append(metrics)
            summary = ""
            if log is not None:
                log.append(metrics)
                # The latest return of each condition with finished episodes (a chunk may finish none).
                last_return.update({k: v for k, v in log.condition_means(metrics, "return").items() if np.isfinite(v)})
                summary = _progress_summary(last_return)
            bar.update(n, done, summary)
            # Every process stops after the same chunk when any of them got a signal.
            stop = (stop_after_updates is not None and done >= stop_after_updates) or \
                distributed.any_process(bool(received))
            if saver is not None and (done == total or stop or (every and done - last_saved >= every)):
                saver.save(done, state)
                last_saved = done
            if stop:
                break
    finally:
        bar.close()
    jax.block_until_ready(state)
    wall = time.time() - t0
    arrays = log.arrays() if log is not None else {
        k: np.concatenate([c[k] for c in collected], axis=1) for k in (collected[0] if collected else {})}
    interrupted = signal.Signals(received[0]).name if received and done < total else None
    return Result(run_dir, arrays, state, learners, config, wall, compile_s, interrupted, done)


def _check_layout(spec: Dict[str, Any], padded: int, size: int) -> None:
    """A checkpoint holds the learner axis padded to a multiple of the device count it was written on; it restores
    on any process/device layout with the same padded size (orbax re-shards it), not on others."""
    saved = spec.get("padded_learners")
    if saved is not None and int(saved) != padded:
        fits = [d for d in range(1, int(saved) + 1) if int(saved) % d == 0 and math.ceil(size / d) * d == int(saved)]
        raise TrainingError(
            f"the checkpoint holds {saved} learner slots ({size} learners padded to a multiple of the device count "
            f"it was written on); the {len(jax.devices())} device(s) here need {padded}. Resume on a total device "
            f"count (all processes) of {', '.join(map(str, fits))}")


def default_summary_freq(config: Config) -> int:
    """Learner steps per summary bin: ML-Agents' 50K gives the paper's 20 summaries in its 5M-6M window; shorter
    runs keep ~20 summaries in their last sixth, and a bin always spans a whole episode of every env (fixed-length
    episodes), so no bin is empty and no figure blank."""
    from sra import envs
    length = envs.spec(config).fixed_episode_length or 1
    episode = math.ceil(length * config.num_envs / config.buffer_size) * config.buffer_size  # whole updates
    return int(min(50_000, max(config.buffer_size, config.total_steps // 120, episode)))


def has_checkpoint(run_dir: str) -> bool:
    path = os.path.join(run_dir, "checkpoints")
    return os.path.isdir(path) and any(name.isdigit() for name in os.listdir(path))


def _same_run(a: Dict[str, Any], b: Dict[str, Any]) -> bool:
    return all(a.get(k) == json_round_trip(b.get(k)) for k in ("config", "learners", "conditions"))


def json_round_trip(x):
    import json
    return json.loads(json.dumps(x, default=ckpt._json_default))


def _progress_summary(means: Dict[str, float]) -> str:
    """'R=0.12' for one condition, 'R over N conditions: min, mean, max' for several; '' before any episode ended."""
    vals = np.asarray([v for v in means.values() if np.isfinite(v)])
    if not vals.size:
        return ""
    if len(means) == 1:
        return f"R={vals[0]:.3g}"
    return f"R over {len(means)} conditions: min {vals.min():.3g} mean {vals.mean():.3g} max {vals.max():.3g}"


def _check_finite(metrics: Dict[str, np.ndarray], learners: Learners, done: int) -> None:
    checks = (("nonfinite_loss", "NaN/inf in the PPO loss", "Lower the learning rate or check the env config."),
              ("nonfinite_env", "NaN/inf in the physics", "Lower the learning rate or check the env config."),
              ("reset_misses", "an episode end off the fixed-length reset schedule",
               "Set Config.scheduled_resets=False for envs whose episodes vary in length."))
    for key, what, advice in checks:
        bad = np.argwhere(metrics[key] > 0)
        if bad.size:
            i, j = bad[0]
            cond = learners.conditions[int(learners.condition[i])]["name"]
            raise TrainingError(
                f"{what} of learner {int(i)} (condition '{cond}', seed {int(learners.seed[i])}) "
                f"at update {done + int(j) + 1}; stopped before checkpointing it, so the last checkpoint "
                f"is intact. {advice}")
