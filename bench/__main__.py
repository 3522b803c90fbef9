"""`python -m bench [--quick] [--only NAME,...] [--out DIR]`: run the benchmarks, write DIR/results.json and
DIR/results.md (Markdown tables for BENCHMARKS.md; every row names its device).

Benchmarks: env (env_throughput), walker (env_throughput.run_walker: the quadruped's env vs bare MJX), train (train_throughput), fixes (train_throughput.run_fixes: the
profiled fixes' before/after), scaling (+ scaling.png), brax (brax_baseline),
goals (goal_sampler: SAGG-RIAC's share of an iteration), play (sra-play's rollout vs the env), distributed
(one sweep as 2 processes vs 1: sra.launch), babbling (sra.babbling's actions/s per strategy and the memory
search's cost), stages (where one update's time goes: env, policy passes, GAE, SGD; stages.py), switches
(train_throughput.run_switches: issue 25's speed switches against the default) and
parity (brax_baseline.parity; long) only when named. On GPU set XLA_PYTHON_CLIENT_PREALLOCATE=false
before python starts, or the peak-memory columns mean nothing.

Rows not rerun (other benchmarks, variants, sizes, labels or devices) are kept from an existing results.json,
so `--only parity` adds to an earlier full run instead of replacing it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Dict, List

import jax

from bench import (babbling, brax_baseline, common, distributed, env_throughput, goal_sampler, play, scaling, stages,
                   train_throughput)

DEFAULT = ("train", "fixes", "scaling", "brax", "env", "walker")
ALL = DEFAULT + ("goals", "parity", "play", "distributed", "babbling", "stages", "switches")
DEVICE_KEYS = ("device", "platform", "num_devices", "jax")


def run_bench(name: str, quick: bool, out: str, names, args) -> List[Dict]:
    n = args.learners
    if name == "env":
        return env_throughput.run(quick)
    if name == "walker":
        return env_throughput.run_walker(quick)
    if name == "train":
        return train_throughput.run(quick, n)
    if name == "goals":
        return goal_sampler.run(quick, n)
    if name == "play":
        return play.run(quick)
    if name == "distributed":
        return distributed.run(quick)
    if name == "babbling":
        return babbling.run(quick)
    if name == "stages":
        return stages.run(quick, n, variants=args.switches)
    if name == "fixes":
        return train_throughput.run_fixes(quick, n)
    if name == "switches":
        return train_throughput.run_switches(quick, n, variants=args.switches)
    if name == "scaling":
        return scaling.run(quick, n, with_brax="brax" in names or not quick, out_dir=out)
    if name == "brax":
        return brax_baseline.run(quick)
    if name == "parity":
        return brax_baseline.parity(quick, seeds=range(args.seeds or (2 if quick else 5)), steps=args.parity_steps,
                                    variants=args.parity_variants, with_brax=not args.parity_no_brax)
    raise ValueError(name)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool) or isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e3 else f"{v:,.0f}"
    if isinstance(v, list):
        return " ".join(_fmt(x) for x in v)
    return str(v)


def markdown(rows: List[Dict]) -> str:
    """One table per benchmark; the first column names the device."""
    out = []
    for bench, label in dict.fromkeys((r["bench"], r.get("label")) for r in rows):
        group = [r for r in rows if r["bench"] == bench and r.get("label") == label]
        cols = [k for k in group[0] if k not in DEVICE_KEYS + ("bench", "label")]
        out.append(f"### {bench}" + (f" ({label})" if label else "") + "\n")
        out.append("| device | " + " | ".join(cols) + " |")
        out.append("|" + " --- |" * (len(cols) + 1))
        for r in group:
            dev = f"{r['device']} ({r['platform']} x{r['num_devices']}, jax {r['jax']})"
            out.append(f"| {dev} | " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
        out.append("")
    return "\n".join(out)


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except Exception:  # noqa: BLE001
        return "unknown"


def write_results(rows: List[Dict], out: str, meta: Dict) -> int:
    """Writes out/results.json ({"meta", "rows"}) and out/results.md. Rows of an existing results.json
    from other benchmarks or devices are kept; returns how many."""
    path = os.path.join(out, "results.json")
    # A row is replaced only by a new row of the same benchmark, label, variant, size and device: a rerun at
    # other sizes or of other variants adds to the table.
    ident = lambda r: tuple(r.get(k) for k in ("bench", "label", "variant", "stage", "learners", "batch") + DEVICE_KEYS)  # noqa: E731
    kept, old_meta = [], {}
    if os.path.exists(path):
        with open(path) as f:
            old_json = json.load(f)
        old, old_meta = old_json.get("rows", []), old_json.get("meta", {})
        mine = {ident(r) for r in rows}
        kept = [r for r in old if ident(r) not in mine]
    all_rows = kept + rows
    call = {"time": time.strftime("%Y-%m-%d %H:%M:%S"), "commit": _git_commit(), **common.device_info(),
            "preallocate": os.environ.get("XLA_PYTHON_CLIENT_PREALLOCATE"), **meta}
    # The kept rows' provenance stays: every call that wrote the file is listed, with the notes written beside them.
    if old_meta and "calls" not in old_meta:
        old_meta = {"calls": [old_meta]}
    meta = {**old_meta, "calls": old_meta.get("calls", []) + [call]}
    with open(path, "w") as f:
        json.dump({"meta": meta, "rows": all_rows}, f, indent=1, default=float)
    with open(os.path.join(out, "results.md"), "w") as f:
        f.write(markdown(all_rows))
    return len(kept)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="tiny sizes (a CPU smoke run, minutes)")
    p.add_argument("--only", default=",".join(DEFAULT),
                   help=f"comma-separated subset of {','.join(ALL)} (default: {','.join(DEFAULT)})")
    p.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)), help="output folder")
    p.add_argument("--parity-steps", type=int, default=None,
                   help=f"parity: learner steps per run (default {brax_baseline.PARITY_STEPS:,})")
    p.add_argument("--parity-variants", type=lambda v: tuple(x.strip() for x in v.split(",") if x.strip()),
                   default=("mlagents",), help="parity: comma list of sra variants, each a row, of "
                   f"{','.join(brax_baseline.PARITY_VARIANTS)} (default mlagents)")
    p.add_argument("--parity-no-brax", action="store_true", help="parity: sra's variants only (brax columns empty)")
    p.add_argument("--learners", type=lambda v: tuple(int(x) for x in v.split(",")), default=None,
                   help="train/fixes/scaling/goals: comma list of learner counts instead of each one's default")
    p.add_argument("--label", default=None, help="a label for this run's rows (e.g. the XLA_FLAGS it ran "
                   "under): labelled rows are kept beside unlabelled ones of the same benchmark and device")
    p.add_argument("--switches", type=lambda v: tuple(x.strip() for x in v.split(",") if x.strip()), default=None,
                   help="switches, stages: only these variants (comma list of their names, e.g. 'default,sparse mass "
                        "matrix'); the first is the baseline")
    p.add_argument("--seeds", type=int, default=None, help="parity: seeds per trainer (default 5; quick 2)")
    args = p.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = sorted(set(names) - set(ALL))
    if unknown:
        p.error(f"unknown benchmark(s) {', '.join(unknown)}; valid: {', '.join(ALL)}")
    bad = sorted(set(args.switches or ()) - {v for v, _ in train_throughput.SWITCHES})
    if bad:
        p.error(f"unknown switch variant(s) {', '.join(bad)}; valid: {', '.join(v for v, _ in train_throughput.SWITCHES)}")
    bad = sorted(set(args.parity_variants) - set(brax_baseline.PARITY_VARIANTS))
    if bad:
        p.error(f"unknown parity variant(s) {', '.join(bad)}; valid: {', '.join(brax_baseline.PARITY_VARIANTS)}")
    os.makedirs(args.out, exist_ok=True)
    common.warn_about_environment()
    if args.quick and jax.devices()[0].platform == "cpu":
        common.COMPILER_OPTIONS["xla_llvm_disable_expensive_passes"] = True
    print(f"bench on {common.device_info()}: {', '.join(names)}{' (quick)' if args.quick else ''}", flush=True)

    rows, t0 = [], time.perf_counter()
    for name in names:  # results are written after each benchmark, so a later failure keeps them
        t = time.perf_counter()
        new = run_bench(name, args.quick, args.out, names, args)
        if args.label:  # e.g. the same benchmark under other XLA flags: kept beside the plain rows
            new = [{"bench": r["bench"], "label": args.label, **{k: v for k, v in r.items() if k != "bench"}}
                   for r in new]
        rows += new
        print(f"[{name}] done in {time.perf_counter() - t:.0f}s", flush=True)
        kept = write_results(rows, args.out, {"argv": sys.argv[1:], "quick": args.quick,
                                              "seconds": time.perf_counter() - t0})
    print(f"wrote {args.out}/results.json and results.md ({len(rows)} new rows, {kept} kept) in "
          f"{time.perf_counter() - t0:.0f}s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
