"""The command line of `train.py` / `sra-train`: flags -> Config, Hyper and the learner table -> `sweep.run`.

`main(argv)` parses and runs; `parser()` is the argparse parser (with every flag documented). Studies come from
the registry of `sra.study` (train.py imports `sweeps`, which registers them; an installed sra loads the
`sra.studies` entry points).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import sys
from typing import Callable, Dict, List, Optional

import numpy as np

from sra import checkpoint as ckpt
from sra import distributed, sweep
from sra.config import Config, preset
from sra.errors import OneLineParser, UsageError, parse_float_list, positive_int, step_count


def parse_seeds(text: str) -> List[int]:
    text = str(text).strip()
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()] if "," in text else int(text)
    except ValueError:
        raise UsageError(f"--seeds must be a count >= 1 like 5 (seeds 0..4) or a list like 0,3,7; got "
                         f"{text!r}") from None
    if isinstance(seeds, int):
        if seeds < 1:
            raise UsageError(f"--seeds must be a count >= 1 (seeds 0..N-1) or a comma list like 0,3,7; got {text!r}")
        seeds = list(range(seeds))
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise UsageError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def description() -> str:
    """`train.py --help`'s head: what it does and example command lines (the curricula add their own)."""
    from sra import curricula
    lines = ["train.py   # the default env and learner, a CPU-sized budget",
             "train.py --env NAME --seeds 5   # another env (see --env), 5 seeds in one program",
             "train.py --sweep NAME --seeds 20   # a study of sweeps/ (see --sweep), one program",
             "train.py --sweep NAME --grid FIELD=a,b,c   # one of its axes replaced",
             *curricula.examples(),
             "train.py --resume runs/<dir>   # continue from the newest checkpoint"]
    pairs = [[part.strip() for part in line.split("#", 1)] for line in lines]
    width = max(len(cmd) for cmd, _ in pairs)
    return ("Train PPO learners on sra's MJX envs: one run, many seeds, or a whole study as one batched program.\n\n"
            + "".join(f"    {cmd:<{width}}   # {note}\n" for cmd, note in pairs))


def parser(studies: Optional[Dict] = None) -> argparse.ArgumentParser:
    from sra import curricula, envs
    from sra import study as study_registry
    from sra.config import PRESETS

    names = sorted(studies) if studies is not None else list(study_registry.names())
    p = OneLineParser(prog=os.path.basename(sys.argv[0]) or "train.py", description=description(),
                      formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_argument_group("what to train")
    g.add_argument("--env", default="sequential_reacher", help=f"env name; one of: {', '.join(envs.names())}")
    g.add_argument("--env-preset", default="paper", help=f"env preset (default 'paper'); {envs.describe_presets()}")
    g.add_argument("--env-set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a field of the env's config, e.g. --env-set episode_length=500, a tuple as "
                        "--env-set FIELD=0,1,2,3 (repeatable)")
    learner = ", ".join(f"{e}: {envs.learner_defaults(e).get('preset', 'cpu')}" for e in envs.names())
    g.add_argument("--preset", default=None, help=f"learner preset; one of: {', '.join(PRESETS)}. Default: the "
                   f"env's own ({learner}); 'cpu' is the paper's learner on a budget a 2-core CPU trains in "
                   "minutes, 'mlagents' the paper's full setup (6M steps); a sweep brings its own")
    g.add_argument("--sweep", default=None, help=f"run a study from sweeps/: {', '.join(names)}")
    g.add_argument("--grid", action="append", default=[], metavar="FIELD=VALUES",
                   help="sweeps: an axis over a traced field (a Hyper field, or env.<field>), values as a list "
                        "'a,b,c' or a range 'START:STOP:STEP'; replaces the study's axis of that name (repeatable)")
    g.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="sweeps: a study's own option (e.g. --option groups=paper,unity for fidelity)")
    g.add_argument("--groups", default=None, help=argparse.SUPPRESS)  # = --option groups=...
    g = p.add_argument_group("budget and sizes")
    g.add_argument("--steps", type=step_count, default=None, help="learner steps (decisions summed over a "
                   "learner's envs, as ML-Agents counts them); default: the preset's")
    g.add_argument("--envs-per-learner", type=positive_int, default=None, help="parallel envs per learner "
                   "(paper: 20)")
    g.add_argument("--rollout-length", type=positive_int, default=None, help="decisions per env per update")
    g.add_argument("--minibatch-size", type=positive_int, default=None, help="PPO minibatch size")
    g.add_argument("--updates-per-chunk", type=positive_int, default=None, help="updates per jitted chunk "
                   "(progress and checkpoints happen between chunks)")
    g = p.add_argument_group("learners (each a traced hyperparameter; several values = one batched program)")
    g.add_argument("--seeds", default=None, help="number of seeds N (seeds 0..N-1) or a comma list, e.g. 3,7 "
                   "(default 1; a sweep's own default for --sweep)")
    g.add_argument("--seed", type=int, default=None, help="train the single seed S (same as --seeds S,); a "
                   "learner's key is PRNGKey(seed) in every condition")
    g.add_argument("--entropy-coef", "--entropy", dest="entropy_coef", type=float, default=None,
                   help="entropy coefficient β (paper: 0 or 5e-3; default: the study's, else 5e-3)")
    g.add_argument("--entropy-coefs", "--entropies", dest="entropy_coefs", default=None,
                   help="sweeps: comma list of entropy coefficients β (= --grid entropy_coef=...)")
    g.add_argument("--lr", type=float, default=None, help="initial learning rate (default 3e-4)")
    g.add_argument("--matmul-precision", choices=("highest", "tensorfloat32", "default"), default=None,
                   help="float32 matmul precision (default highest: float32 on every device; 'default' lets XLA "
                   "use TF32 on Ampere/Hopper GPUs, faster and ~1e-3 less precise per product)")
    curricula.add_flags(p)
    g = p.add_argument_group("output")
    g.add_argument("--out", default=None, help="run directory (default runs/<name>-<timestamp>)")
    g.add_argument("--checkpoint-every", type=step_count, default=None, help="learner steps between checkpoints "
                   "(default: about 10 per run); a checkpoint is always written at the end")
    g.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR from its newest "
                   "checkpoint (its config.json wins over other flags)")
    g.add_argument("--log-format", default="csv", choices=("csv", "jsonl", "both"), help="per-update files")
    g.add_argument("--tensorboard", action="store_true", help="also write TensorBoard scalars")
    g.add_argument("--no-progress", action="store_true", help="plain lines instead of a progress bar")
    g.add_argument("--no-analysis", action="store_true", help="skip the REPORT.md/figures after a sweep")
    g.add_argument("--debug", action="store_true", help="show the traceback of an error")
    g.add_argument("--stop-after", type=positive_int, default=None, help=argparse.SUPPRESS)
    g.add_argument("--cpu-devices", type=positive_int, default=None, help="on a CPU: split it into N XLA devices, "
                   "each running its share of the learners (one per core: 1.9x the decisions/s at 12 learners on "
                   "2 cores); results then differ from one device's at float rounding, as for any other batching "
                   "of the learners. No effect on a GPU")
    g.add_argument("--compile-cache", default=os.environ.get("SRA_COMPILE_CACHE") or None, metavar="DIR",
                   help="keep the compiled programs in DIR (JAX's persistent compilation cache, at most 1 GiB): a rerun "
                   "or --resume of the same config and learner count loads them instead of compiling (default "
                   "$SRA_COMPILE_CACHE if set, else off)")
    d = p.add_argument_group("several processes / hosts (jax.distributed; see sra/distributed.py, README)")
    d.add_argument("--distributed", action="store_true", help="join a multi-process run: every process runs this "
                   "same command; the learners are sharded over all processes' devices. Without the flags below "
                   "the SRA_* variables of `python -m sra.launch`, else the cluster (SLURM, MPI, ...) say where")
    d.add_argument("--coordinator", default=None, metavar="HOST:PORT", help="process 0's address (implies "
                   "--distributed)")
    d.add_argument("--num-processes", type=positive_int, default=None, help="how many processes take part")
    d.add_argument("--process-id", type=int, default=None, help="this process's index, 0..N-1")
    return p


RESUME_FLAGS = ("resume", "steps", "checkpoint_every", "no_progress", "log_format", "tensorboard", "no_analysis",
                "debug", "stop_after", "compile_cache", "distributed", "coordinator", "num_processes", "process_id")
"""What may be given with --resume: the budget (--steps extends a run) and how the run is watched."""


def parse_value(text: str):
    """An --env-set value: int, float, a comma tuple, true/false, else the string."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    if "," in text:
        return tuple(parse_value(t) for t in text.split(",") if t)
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    return text


def main(argv=None) -> int:
    """Parse `argv` (default sys.argv[1:]) and run; returns the exit status: 2 for an expected error (one line
    naming the value and what is valid; --debug shows the traceback), 130 when a signal stopped the run."""
    p = parser()
    args = p.parse_args(argv)
    try:
        _check_numbers(args)
        if args.resume:
            _check_resume_flags(p, args)
        return run(args)
    except EXPECTED as e:
        if args.debug:
            raise
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2


def _expected_errors():
    from sra.analysis.io import AnalysisError
    from sra.checkpoint import CheckpointError
    from sra.distributed import DistributedError
    return (ValueError, UsageError, sweep.TrainingError, CheckpointError, AnalysisError, DistributedError,
            FileNotFoundError,
            NotADirectoryError, FileExistsError, PermissionError)


def _check_numbers(args) -> None:
    """Every numeric flag in range, named when it is not."""
    checks = (("lr", lambda v: v > 0, "> 0"), ("entropy_coef", lambda v: v >= 0, ">= 0"),
              ("seed", lambda v: v >= 0, ">= 0"))
    for name, ok, rule in checks:
        value = getattr(args, name, None)
        if value is not None and not (np.isfinite(value) and ok(value)):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number {rule}, got {value!r}")


def _check_resume_flags(p: argparse.ArgumentParser, args) -> None:
    defaults = vars(p.parse_args([]))
    changed = sorted(k for k, v in vars(args).items() if k not in RESUME_FLAGS and v != defaults.get(k))
    if changed:
        flags = ", ".join("--" + k.replace("_", "-") for k in changed)
        allowed = ", ".join("--" + k.replace("_", "-") for k in RESUME_FLAGS if k not in ("resume", "stop_after"))
        raise UsageError(f"--resume continues the run as its config.json says; {flags} would change it (allowed "
                         f"with --resume: {allowed}; --steps N extends a finished run to N steps)")


def _config_from_args(args, default_preset: str, study_config, curricula_config: Dict) -> Config:
    from sra import envs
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
    env_name = study_config.get("env", args.env)
    learner = envs.learner_defaults(env_name) if not getattr(args, "sweep", None) else {}
    env_preset = learner.pop("preset", None)
    if args.preset is None:  # the env's learner defaults, unless a flag says otherwise
        overrides.update(learner)
    for flag, field in (("steps", "total_steps"), ("envs_per_learner", "num_envs"),
                        ("rollout_length", "rollout_length"), ("minibatch_size", "minibatch_size"),
                        ("updates_per_chunk", "updates_per_chunk"), ("matmul_precision", "matmul_precision")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[field] = value
    overrides.update(curricula_config)  # the curricula's static fields from their flags (e.g. a goal sampler)
    overrides.update(study_config)  # what a study compares (its env, its samplers) is not a flag's to change
    return preset(args.preset or env_preset or default_preset, **overrides)


def _key_values(items, flag: str) -> Dict[str, str]:
    out = {}
    for item in items:
        if "=" not in item:
            raise UsageError(f"{flag} expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def run(args) -> int:
    from sra import curricula
    from sra import study as study_registry
    _cpu_devices(args.cpu_devices)
    _join(args)
    if args.compile_cache:
        _compile_cache(args.compile_cache)
    if getattr(args, "seed", None) is not None:
        if args.seed < 0:
            raise UsageError(f"--seed must be >= 0, got {args.seed}")
        args.seeds = f"{args.seed},"
    if args.resume:
        return _resume(args)
    study = study_registry.get(args.sweep) if args.sweep is not None else None
    if study is not None and args.steps is None and args.preset is None:
        args.steps = study.steps
    flags = curricula.from_flags(args)
    config, base = _config_from_args(args, study.preset if study else "cpu", study.config if study else None,
                                     flags["config"])
    config, budget_note = _budget(config, args, study)
    # The base learner: the curricula's command-line defaults, the study's values, then the flags given.
    hyper = {**flags["defaults"], **(study.hyper if study else {}), **flags["hyper"]}
    for flag, field in (("entropy_coef", "entropy_coef"), ("lr", "learning_rate")):
        if getattr(args, flag) is not None:
            hyper[field] = getattr(args, flag)
    base = base.replace(**{k: np.float32(v) for k, v in hyper.items()})
    grid = {k: parse_float_list(v, f"--grid {k}", integer=k in curricula.integer_fields())
            for k, v in _key_values(args.grid, "--grid").items()}
    grid.update(flags["grid"])
    if args.entropy_coefs:
        grid["entropy_coef"] = parse_float_list(args.entropy_coefs, "--entropy-coefs")
    options = _key_values(args.option, "--option")
    if args.groups:
        options["groups"] = args.groups

    on_chunk = None
    if study is not None:
        seeds = parse_seeds(args.seeds if args.seeds is not None else study.seeds)
        learners = study.learners(base, seeds, config, grid=grid, options=options)
        name = study.name
    else:
        if options:
            raise UsageError(f"--option {sorted(options)} needs --sweep (a study's own options)")
        learners = sweep.grid(base, parse_seeds(args.seeds or "1"), **grid)
        if not grid:  # name the one condition by what applies to this env
            from sra.curricula import active
            values = {k: float(getattr(base, k)) for c in active(config) for k in c.names}
            learners.conditions[0]["name"] = sweep.condition_name({**values, "entropy_coef": float(base.entropy_coef)})
        name = config.env
    run_dir = args.out or distributed.broadcast_text(os.path.join(  # process 0's clock names the run everywhere
        "runs", f"{name}-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}"))
    # Everything that can be refused is refused before the settings are printed or anything is compiled.
    from sra.loop import check_hyper
    config.validate()
    check_hyper(config, learners.hyper)
    if args.out:
        _check_out(run_dir, config, learners)
    every = args.checkpoint_every or max(config.buffer_size, config.total_steps // 10)
    settings = describe_settings(config, learners, args.preset or _learner_preset(args, study), budget_note)
    _describe(config, learners, run_dir)
    print(settings)
    if study is not None and study.on_chunk is not None:
        on_chunk = study.on_chunk(config, learners, run_dir)
    result = sweep.run(config, learners, run_dir, checkpoint_every=every, stop_after_updates=args.stop_after,
                       progress="lines" if args.no_progress else "bar", log_format=args.log_format,
                       tensorboard=args.tensorboard, on_chunk=on_chunk,
                       extra={"sweep": study.name if study else None, "settings": settings,
                              "learner_preset": args.preset or _learner_preset(args, study)})
    return _finish(result, analyse=_analyser(study) if study is not None and not args.no_analysis
                   and distributed.is_main() else None)


def _check_out(run_dir: str, config: Config, learners: sweep.Learners) -> None:
    """--out is a directory a new run may use: not a file, not a started run, not another run's config.json."""
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise UsageError(f"--out {run_dir} is a file, not a directory: choose another run directory")
    if sweep.has_checkpoint(run_dir):
        raise UsageError(f"--out {run_dir} already holds a run; pass --resume {run_dir} to continue it or choose "
                         "another --out (nothing was overwritten)")
    spec_path = os.path.join(run_dir, "config.json")
    if os.path.exists(spec_path) and not sweep._same_run(ckpt.read_json(spec_path), {
            "config": config.to_json(), "learners": learners.to_json(), "conditions": learners.conditions}):
        raise UsageError(f"--out {run_dir} holds another run's config.json (no checkpoint yet); choose another "
                         f"--out or delete {spec_path} (nothing was overwritten)")


def latest_checkpoint(run_dir: str) -> Optional[int]:
    """The newest finished checkpoint's update under run_dir/checkpoints (orbax names a finished one by its
    number alone), or None."""
    path = os.path.join(run_dir, "checkpoints")
    steps = [int(n) for n in os.listdir(path) if n.isdigit()] if os.path.isdir(path) else []
    return max(steps) if steps else None


def _compile_cache(path: str) -> None:
    """--compile-cache: JAX's persistent compilation cache in `path` (sra-play's, `sra.agent.enable_compile_cache`,
    which names a bad path). Off by default for training: in one long test process, writing a training program to the
    cache once aborted the process (jax 0.10.2 on the CPU, never reproduced in a single run); the GPU scripts use it
    throughout."""
    from sra.agent import enable_compile_cache
    enable_compile_cache(path)


def _cpu_devices(n: Optional[int]) -> None:
    """--cpu-devices: XLA's CPU client with n devices (must come before anything touches a device)."""
    if n is None:
        return
    import jax
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError as e:  # the backend already started (only possible when called as a library)
        raise UsageError(f"--cpu-devices {n}: {e}") from None


def _join(args) -> None:
    """Join a multi-process run when asked (flags or sra.launch's environment); only process 0 prints."""
    if not (distributed.requested(args.distributed) or args.coordinator or args.num_processes is not None
            or args.process_id is not None):
        return
    distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    if not distributed.is_main():
        sys.stdout = open(os.devnull, "w")


def _analyser(study) -> Optional[Callable]:
    """The study's own analysis (`analyse(run_dir) -> report path`), else the critical-period one."""
    if study.analyse is not None:
        return study.analyse
    from sra import analysis
    return analysis.analyse


def _resume(args) -> int:
    from sra import study as study_registry
    run_dir = args.resume
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise UsageError(f"--resume {run_dir} is a file, not a run directory")
    spec = ckpt.read_json(os.path.join(run_dir, "config.json"))
    config = Config.from_json(spec["config"])
    learners = sweep.Learners.from_json(spec["learners"])
    extend = args.steps is not None and args.steps != config.total_steps
    planned = int(spec.get("num_updates", config.num_updates))
    if extend:
        if args.steps < config.total_steps:
            raise UsageError(f"--steps {args.steps:,} with --resume is below the run's budget of "
                             f"{config.total_steps:,}: a run can be extended, not shortened")
        config = dataclasses.replace(config, total_steps=int(args.steps))
    config.validate()
    import jax
    n_dev = len(jax.devices())
    sweep._check_layout(spec, -(-learners.size // n_dev) * n_dev, learners.size)  # before anything is compiled
    latest = latest_checkpoint(run_dir)
    if extend:
        print(f"extending {run_dir} from {planned} to {config.num_updates} updates ({config.total_steps:,} steps)")
    every = args.checkpoint_every or max(config.buffer_size, config.total_steps // 10)
    if latest is not None:
        print(f"resuming {run_dir} from update {latest} of {config.num_updates} (checkpoint "
              f"{os.path.join(run_dir, 'checkpoints', str(latest))}): {learners.size} learner(s), "
              f"{config.total_steps:,} steps each")
    study = study_registry.get(spec["sweep"]) if spec.get("sweep") else None
    on_chunk = study.on_chunk(config, learners, run_dir) if study is not None and study.on_chunk else None
    result = sweep.run(config, learners, run_dir, resume=True, checkpoint_every=every, extend=extend,
                       stop_after_updates=args.stop_after, progress="lines" if args.no_progress else "bar",
                       log_format=args.log_format, tensorboard=args.tensorboard, on_chunk=on_chunk)
    return _finish(result, analyse=_analyser(study) if study is not None and not args.no_analysis
                   and distributed.is_main() else None, start_update=latest or 0)


def _describe(config: Config, learners: sweep.Learners, run_dir: str) -> None:
    import jax
    devs = jax.devices()
    print(f"sra: {learners.size} learner(s) in {len(learners.conditions)} condition(s) x "
          f"{config.num_envs} envs, {config.total_steps:,} learner steps each ({config.num_updates} updates "
          f"of {config.buffer_size}), on {len(devs)} {devs[0].platform.upper()} device(s) -> {run_dir}")


def _finish(result: sweep.Result, analyse: Optional[Callable] = None, start_update: int = 0) -> int:
    """The closing lines. start_update: the update this process started from (a resumed run's checkpoint), so
    its decisions/s counts only the updates this process trained."""
    if result.interrupted:
        saved = (f"checkpoint and metrics of update {result.updates_done} saved in {result.run_dir}; continue "
                 f"with: python train.py --resume {result.run_dir}") if result.run_dir else "nothing was saved"
        print(f"stopped by {result.interrupted} after update {result.updates_done} of "
              f"{result.config.num_updates}: {saved}")
        return 130
    m = result.metrics
    steps = int(m["learner_steps"][0, -1]) if m else 0
    trained = max(result.updates_done - start_update, 0) * result.config.buffer_size  # by this process
    rate = trained * result.learners.size / max(result.wall_seconds, 1e-9)
    here = (f"; this process trained updates {start_update + 1}-{result.updates_done}: {trained:,} learner steps"
            if start_update and trained else "; nothing was left to train (--steps N extends the run)"
            if start_update else "")
    speed = f" ({rate:,.0f} decisions/s incl. compile {result.compile_seconds:.0f} s)" if trained else ""
    print(f"done: {steps:,} learner steps x {result.learners.size} learner(s){here} in {result.wall_seconds:.0f} s"
          f"{speed}")
    if m:
        def first_last(x):
            """Means over the first and the last tenth of the updates that finished episodes."""
            cols = np.flatnonzero(np.isfinite(x).any(axis=0))
            if not cols.size:
                return float("nan"), float("nan")
            tenth = max(1, cols.size // 10)
            return float(np.nanmean(x[:, cols[:tenth]])), float(np.nanmean(x[:, cols[-tenth:]]))

        from sra import envs
        from sra.curricula import active
        for stat in envs.spec(result.config).episode_stats:  # the env's own headline statistics
            if stat.headline and stat.name in m:
                a, b = first_last(m[stat.name])
                print(f"{stat.label or stat.name}: first tenth of training {a:.4g} -> last tenth {b:.4g}")
        for c in active(result.config):
            for line in c.summary(m, first_last):
                print(line)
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


def _learner_preset(args, study) -> str:
    from sra import envs
    if study is not None:
        return study.preset
    return envs.learner_defaults(args.env).get("preset", "cpu")


def _budget(config: Config, args, study):
    """The budget and why: --steps, else a study's, else the learner preset's, raised (and said so) to finish two
    episodes of every env when the preset's would finish none."""
    from sra import envs
    if args.steps is not None:
        return config, "--steps"
    if study is not None and args.preset is None:
        return config, f"study {study.name!r}"
    length = envs.spec(config).fixed_episode_length
    need = 2 * length * config.num_envs if length else 0
    if config.total_steps < need:
        note = (f"raised from the preset's {config.total_steps:,} to finish 2 episodes of {length:,} decisions x "
                f"{config.num_envs} envs (--steps sets it)")
        return dataclasses.replace(config, total_steps=int(need)), note
    return config, "learner preset"


SETTINGS_WIDTH = 110
"""Characters per line of the printed settings block."""


def describe_settings(config: Config, learners, learner_preset: str, budget_note: str = "") -> str:
    """The run's resolved settings, printed at its start and saved in config.json (`settings`; every field is also
    there as data: `config`, `env_values`, `learners`): one group per block (env, learner, budget, curricula,
    learners), each field `name=value`. `static` values are compiled into the program (one per run); `traced`
    values are inputs of the program that may differ per learner (a sweep's axes are among them)."""
    from sra import envs
    from sra.curricula import active
    h = jax_get(learners.hyper)
    spec = envs.spec(config)
    env_values = config.env_values()
    traced_env = spec.traced_params
    env_traced = {k: env_values[k] for k in traced_env}
    decode = getattr(spec.env, "decode_params", None)
    for k, v in dict(h.env).items():  # the learners' own values of the traced fields, where they set them
        values = [decode({k: float(x)})[k] if decode is not None else f"{float(x):g}" for x in np.unique(np.asarray(v))]
        env_traced[k] = values[0] if len(values) == 1 else "{" + ", ".join(map(str, values)) + "}"
    env_static = [f"{k}={v}" for k, v in env_values.items() if k not in traced_env]
    env_traced = [f"{k}={v}" for k, v in env_traced.items()]
    ppo_static = [f"{k}={getattr(config, k)}" for k in (
        "num_envs", "rollout_length", "minibatch_size", "num_epochs", "hidden_sizes", "activation",
        "action_transform", "action_clip", "advantage_norm", "entropy_reduce", "schedule", "schedule_steps",
        "normalize_observations", "obs_clip", "max_grad_norm")]
    ppo_traced = [f"{k}={_vals(np.unique(np.asarray(getattr(h, k))))}" for k in (
        "learning_rate", "clip_eps", "clip_eps_end", "entropy_coef", "entropy_coef_end", "gamma", "gae_lambda",
        "value_coef")]
    curricula = ", ".join(f"{c.name} {c.describe(h)}".strip() for c in active(config, spec.env)) or "none"
    varied = sorted({k for c in learners.conditions for k in c if k not in ("name", "seeds")})
    overrides = f" + {dict(config.env_overrides)}" if config.env_overrides else ""
    blocks = [
        ("env", f"{config.env}, preset {config.env_preset!r}{overrides}",
         [("static", env_static), ("traced", env_traced)]),
        ("learner", f"preset {learner_preset!r}", [("static", ppo_static), ("traced", ppo_traced)]),
        ("budget", f"{config.total_steps:,} learner steps per learner ({config.num_updates} updates of "
                   f"{config.buffer_size:,}) [{budget_note or 'learner preset'}]", []),
        ("curricula", curricula, []),
        ("learners", f"{learners.size} = {len(learners.conditions)} condition(s)" +
         (f" varying {', '.join(varied)}" if varied else "") + f" x seeds {_seed_list(learners.seed)}", []),
    ]
    lines = ["settings (static: compiled into the program; traced: may differ per learner; all of it is in "
             "config.json):"]
    for name, head, parts in blocks:
        lines.append(f"  {name + ':':<11}{head}")
        for label, fields in parts:
            if fields:
                lines.extend(_pack(fields, f"    {label:<9}", SETTINGS_WIDTH))
    return "\n".join(lines)


def _pack(fields: List[str], first: str, width: int) -> List[str]:
    """Fields two spaces apart, as many per line as fit in `width` (a field is never split)."""
    lines, line = [], first + fields[0]
    for f in fields[1:]:
        if len(line) + 2 + len(f) > width:
            lines.append(line)
            line = " " * len(first) + f
        else:
            line += "  " + f
    return lines + [line]


def _seed_list(seeds) -> str:
    """'[0, 1, 2]', or '0..99' for a long consecutive run."""
    seeds = sorted(set(int(s) for s in np.asarray(seeds).tolist()))
    if len(seeds) > 6 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}..{seeds[-1]}"
    return str(seeds)


def jax_get(tree):
    import jax
    return jax.device_get(tree)


def _vals(values) -> str:
    values = [float(v) for v in np.atleast_1d(values)]
    return f"{values[0]:g}" if len(values) == 1 else "{" + ", ".join(f"{v:g}" for v in values) + "}"


EXPECTED = _expected_errors()
