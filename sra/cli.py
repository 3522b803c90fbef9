"""What `train.py` does with its flags: build Config, Hyper and the learner table, then `sweep.run`."""

from __future__ import annotations

import datetime
import inspect
import os
from typing import Callable, List, Optional

import numpy as np

from sra import checkpoint as ckpt
from sra import sweep
from sra.config import Config, preset


class UsageError(Exception):
    pass


def parse_seeds(text: str) -> List[int]:
    text = str(text).strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        else:
            n = int(text)
            if n < 1:
                raise UsageError(f"--seeds must be >= 1 (a count) or a comma list of seeds, got {text!r}")
            seeds = list(range(n))
    except ValueError:
        raise UsageError(f"--seeds must be a count like 5 or a list like 0,3,7; got {text!r}") from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise UsageError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def parse_float_list(text: str, flag: str, integer: bool = False) -> List[float]:
    """'a,b,c' or 'START:STOP:STEP' (STOP excluded)."""
    text = str(text).strip()
    try:
        if ":" in text:
            parts = [float(t) for t in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if step <= 0 or stop <= start:
                raise UsageError(f"{flag} range {text!r} needs STEP > 0 and STOP > START")
            values = list(np.arange(start, stop, step))
        else:
            values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"{flag} must be a list like 0,4e5,8e5 or a range START:STOP:STEP; got {text!r}") from None
    if not values:
        raise UsageError(f"{flag} is empty: {text!r}")
    if any(v < 0 for v in values):
        raise UsageError(f"{flag} values must be >= 0, got {text!r}")
    if integer:
        values = [float(int(round(v))) for v in values]
    return values


def _config_from_args(args, parse_value: Callable, default_preset: str, study_config=None) -> Config:
    overrides = {"env": args.env, "env_preset": args.env_preset}
    study_config = dict(study_config or {})
    env_overrides = list(study_config.pop("env_overrides", ()))
    for item in args.env_set:
        if "=" not in item:
            raise UsageError(f"--env-set expects FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        env_overrides.append((k.strip(), parse_value(v.strip())))
    if env_overrides:
        overrides["env_overrides"] = tuple(env_overrides)
    for flag, field in (("steps", "total_steps"), ("envs_per_learner", "num_envs"),
                        ("rollout_length", "rollout_length"), ("minibatch_size", "minibatch_size"),
                        ("updates_per_chunk", "updates_per_chunk"), ("goals", "goals")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[field] = value
    if getattr(args, "maturation", False):
        overrides["maturation"] = True
    overrides.update(study_config)  # what a study compares (its env, its samplers) is not a flag's to change
    return preset(args.preset or default_preset, **overrides)


def _study(name):
    from sweeps import SWEEPS
    if name not in SWEEPS:
        raise UsageError(f"unknown sweep {name!r}; valid sweeps: {', '.join(SWEEPS)}")
    return SWEEPS[name]


def _analyser(study) -> Callable:
    """The study's own analysis (`analyse(run_dir) -> report path`), else the critical-period one."""
    if getattr(study, "analyse", None) is not None:
        return study.analyse
    from sra import analysis
    return analysis.analyse


def main(args, parse_value: Callable) -> int:
    if getattr(args, "seed", None) is not None:
        if args.seed < 0:
            raise UsageError(f"--seed must be >= 0, got {args.seed}")
        args.seeds = f"{args.seed},"
    if args.resume:
        return _resume(args)
    study = None
    if args.sweep is not None:
        study = _study(args.sweep)
        if args.steps is None:
            args.steps = study.DEFAULTS["steps"]
    config, base = _config_from_args(args, parse_value, study.DEFAULTS["preset"] if study else "cpu",
                                     study.DEFAULTS.get("config") if study else None)
    base = base.replace(entropy=np.float32(args.entropy), penalty=np.float32(args.penalty),
                        onset=np.float32(args.onset),
                        onset_gating=np.float32(1.0 if getattr(args, "onset_gating", False) else 0.0))
    if args.lr is not None:
        base = base.replace(learning_rate=np.float32(args.lr))

    on_chunk = None
    if study is not None:
        seeds = parse_seeds(args.seeds if args.seeds is not None else study.DEFAULTS["seeds"])
        if hasattr(study, "learners"):  # a study with its own conditions
            kwargs = {}
            params = inspect.signature(study.learners).parameters
            if "config" in params:
                kwargs["config"] = config
            if "groups" in params and getattr(args, "groups", None):
                kwargs["groups"] = [g.strip() for g in args.groups.split(",") if g.strip()]
            learners = study.learners(base, seeds, **kwargs)
        else:
            onsets = (parse_float_list(args.onsets, "--onsets", integer=True) if args.onsets
                      else list(study.DEFAULTS["onsets"]))
            entropies = (parse_float_list(args.entropies, "--entropies") if args.entropies
                         else list(study.DEFAULTS["entropies"]))
            learners = sweep.grid(base, seeds, **study.axes(onsets, entropies))
        name = study.NAME
    else:
        if args.onsets or args.entropies:
            axes = {}
            if args.onsets:
                axes["onset"] = parse_float_list(args.onsets, "--onsets", integer=True)
            if args.entropies:
                axes["entropy"] = parse_float_list(args.entropies, "--entropies")
            learners = sweep.grid(base, parse_seeds(args.seeds or "1"), **axes)
        else:
            learners = sweep.grid(base, parse_seeds(args.seeds or "1"))
            learners.conditions[0]["name"] = sweep.condition_name(
                {"onset": args.onset, "entropy": args.entropy})
        name = config.env
    run_dir = args.out or os.path.join(
        "runs", f"{name}-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}")
    every = args.checkpoint_every or max(config.buffer_size, config.total_steps // 10)
    _describe(config, learners, run_dir)
    if study is not None and hasattr(study, "on_chunk"):
        on_chunk = study.on_chunk(config, learners, run_dir)
    result = sweep.run(config, learners, run_dir, checkpoint_every=every, stop_after_updates=args.stop_after,
                       progress="lines" if args.no_progress else "bar", log_format=args.log_format, tensorboard=args.tensorboard,
                       extra={"sweep": study.NAME if study else None}, on_chunk=on_chunk)
    return _finish(result, analyse=_analyser(study) if study is not None and not args.no_analysis else None)


def _resume(args) -> int:
    run_dir = args.resume
    spec = ckpt.read_json(os.path.join(run_dir, "config.json"))
    config = Config.from_json(spec["config"])
    learners = sweep.Learners.from_json(spec["learners"])
    every = args.checkpoint_every or max(config.buffer_size, config.total_steps // 10)
    print(f"resuming {run_dir}: {learners.size} learner(s), {config.total_steps:,} steps each")
    study = _study(spec["sweep"]) if spec.get("sweep") else None
    on_chunk = study.on_chunk(config, learners, run_dir) if study is not None and hasattr(study, "on_chunk") else None
    result = sweep.run(config, learners, run_dir, resume=True, checkpoint_every=every,
                       stop_after_updates=args.stop_after, progress="lines" if args.no_progress else "bar",
                       log_format=args.log_format, tensorboard=args.tensorboard, on_chunk=on_chunk)
    return _finish(result, analyse=_analyser(study) if study is not None and not args.no_analysis else None)


def _describe(config: Config, learners: sweep.Learners, run_dir: str) -> None:
    import jax
    devs = jax.devices()
    print(f"sra: {learners.size} learner(s) in {len(learners.conditions)} condition(s) x "
          f"{config.num_envs} envs, {config.total_steps:,} learner steps each ({config.num_updates} updates "
          f"of {config.buffer_size}), on {len(devs)} {devs[0].platform.upper()} device(s) -> {run_dir}")


def _finish(result: sweep.Result, analyse: Optional[Callable] = None) -> int:
    if result.interrupted:
        saved = (f"checkpoint and metrics of update {result.updates_done} saved in {result.run_dir}; continue "
                 f"with: python train.py --resume {result.run_dir}") if result.run_dir else "nothing was saved"
        print(f"stopped by {result.interrupted} after update {result.updates_done} of "
              f"{result.config.num_updates}: {saved}")
        return 130
    m = result.metrics
    steps = int(m["learner_steps"][0, -1]) if m else 0
    decisions = steps * result.learners.size
    print(f"done: {steps:,} learner steps x {result.learners.size} learner(s) in {result.wall_seconds:.0f} s "
          f"({decisions / max(result.wall_seconds, 1e-9):,.0f} decisions/s incl. compile "
          f"{result.compile_seconds:.0f} s)")
    if m:
        touches = m["touches"]
        tenth = max(1, touches.shape[1] // 10)

        def mean(x):
            return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")

        ret = m["return"]
        print(f"return per episode: first tenth of training {mean(ret[:, :tenth]):.4g} -> "
              f"last tenth {mean(ret[:, -tenth:]):.4g}")
        if np.nansum(touches) > 0:  # envs with targets (the walker has none)
            print(f"touches per episode: first tenth of training {mean(touches[:, :tenth]):.2f} -> "
                  f"last tenth {mean(touches[:, -tenth:]):.2f}")
        if "goal_reachable_frac" in m:
            frac, comp = m["goal_reachable_frac"], m["competence"]
            print(f"goals within reach: first tenth {mean(frac[:, :tenth]):.2f} -> last tenth "
                  f"{mean(frac[:, -tenth:]):.2f}; competence {mean(comp[:, :tenth]):.2f} -> {mean(comp[:, -tenth:]):.2f}")
    if result.run_dir:
        print(f"results in {result.run_dir}: config.json, metrics.npz (per learner), progress.csv, checkpoints/")
        if analyse is not None:
            try:
                report = analyse(result.run_dir)
                print(f"report: {report}")
            except Exception as e:  # the run is saved; the analysis can be rerun by hand
                where = getattr(analyse, "__module__", "sra.analysis")
                print(f"analysis failed ({type(e).__name__}: {e}); rerun: python -m {where} {result.run_dir}")
    return 0
