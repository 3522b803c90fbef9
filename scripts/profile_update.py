"""A `jax.profiler` trace of one training update and of the bare physics, summarised (issue 25, item 1).

    python scripts/profile_update.py --out runs/profile [--learners 1,400] [--quick]

For each learner count: the training program of ML-Agents' config (`compile_programs(config, N).chunk`, one update
of 20 envs x 1024 decisions, 3 epochs x 40 minibatches), compiled and run once, then traced over one more update;
and `--bare` decisions of a bare `mjx.step` loop at the same number of envs (bench.env_throughput.bare_program).
Writes, under --out: the raw traces (`trace_<what>/`, TensorBoard / Perfetto format) and `summary.json` /
`summary.md`: per trace process (a GPU stream, the host threads) the events, their summed time, the busy time
(the union of the events' intervals), the span, and the 40 event names of most summed time with counts; for the
GPU also its events grouped by how often they ran (once per decision, per minibatch step, other). On a GPU,
"kernels per decision" is the device events of the update divided by its 1024 decisions plus 120 minibatch steps;
the host gap is the span minus the device's busy time. Each part's rows are written as soon as it finishes, so a
timeout keeps what was done.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import glob
import gzip
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from bench import common, env_throughput, train_throughput  # noqa: E402
from sra import config as sra_config  # noqa: E402
from sra import envs, sweep  # noqa: E402


def _trace(out_dir: str, name: str, fn):
    """Runs fn() under jax.profiler (a Perfetto trace where the installed jax can write one); returns seconds."""
    path = os.path.join(out_dir, f"trace_{name}")
    try:
        ctx = jax.profiler.trace(path, create_perfetto_trace=True)
    except TypeError:  # an older jax without the Perfetto option
        ctx = jax.profiler.trace(path)
    t0 = time.perf_counter()
    with ctx:
        jax.block_until_ready(fn())
    return time.perf_counter() - t0, path


def _busy_us(evs) -> float:
    """The union of the events' [ts, ts + dur) intervals in µs (streams overlap, so summed time overstates it)."""
    busy, end = 0.0, float("-inf")
    for s, e in sorted((float(e["ts"]), float(e["ts"]) + float(e["dur"])) for e in evs):
        if s > end:
            busy, end = busy + e - s, e
        elif e > end:
            busy, end = busy + e - end, e
    return busy


def _period(count: int, decisions: int, steps: int) -> str:
    """Which loop an event name belongs to, from how often it ran: once per decision, per minibatch step, other."""
    if decisions and count >= decisions and count % decisions == 0:
        return "per decision"
    if steps and count >= steps and count % steps == 0:
        return "per minibatch step"
    return "other"


def summarise(path: str, top: int = 40, decisions: int = 0, steps: int = 0):
    """Per process of the Perfetto trace under `path`: events, summed µs, busy µs (interval union), span µs, the
    top event names, and the summed µs and names by `_period` (given the update's decisions and minibatch steps)."""
    files = glob.glob(os.path.join(path, "**", "*.trace.json.gz"), recursive=True)
    if not files:
        return {"error": f"no Perfetto trace under {path} (the raw trace is there for TensorBoard / xprof)"}
    with gzip.open(files[0], "rt") as f:
        events = json.load(f)
    events = events.get("traceEvents", events) if isinstance(events, dict) else events
    names = {e["pid"]: e.get("args", {}).get("name", str(e["pid"])) for e in events
             if e.get("ph") == "M" and e.get("name") == "process_name"}
    out = {}
    by_pid = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and "dur" in e:
            by_pid[e["pid"]].append(e)
    for pid, evs in by_pid.items():
        total = collections.Counter()
        count = collections.Counter()
        for e in evs:
            total[e["name"]] += float(e["dur"])
            count[e["name"]] += 1
        start = min(float(e["ts"]) for e in evs)
        end = max(float(e["ts"]) + float(e["dur"]) for e in evs)
        periods = collections.defaultdict(lambda: {"us": 0.0, "names": 0, "events": 0})
        for n, t in total.items():
            g = periods[_period(count[n], decisions, steps)]
            g["us"] += round(t, 1)
            g["names"] += 1
            g["events"] += count[n]
        out[names.get(pid, str(pid))] = {
            "events": len(evs), "summed_us": sum(total.values()), "busy_us": _busy_us(evs), "span_us": end - start,
            "periods": dict(periods),
            "top": [{"name": n[:120], "us": round(t, 1), "count": count[n]} for n, t in total.most_common(top)]}
    return out


def _write(out_dir: str, rows):
    with open(os.path.join(out_dir, "summary.json"), "w") as f:
        json.dump({"meta": common.device_info(), "rows": rows}, f, indent=1)
    lines = [f"# One update, traced ({common.device_info()})", ""]
    for r in rows:
        lines += [f"## {r['what']} (N = {r.get('learners', '-')}, {r['seconds']:.3f} s traced)", "",
                  "| process | events | summed ms | busy ms | span ms |", "| --- | --- | --- | --- | --- |"]
        procs = r["summary"] if "error" not in r["summary"] else {}
        for name, p in procs.items():
            lines.append(f"| {name[:60]} | {p['events']} | {p['summed_us'] / 1e3:.1f} | "
                         f"{p.get('busy_us', 0) / 1e3:.1f} | {p['span_us'] / 1e3:.1f} |")
        if "error" in r["summary"]:
            lines.append(f"| {r['summary']['error']} | | | |")
        for name, p in procs.items():
            if "GPU" in name and p.get("periods"):
                lines += ["", f"| {name[:40]}: events by loop | names | events | summed ms |",
                          "| --- | --- | --- | --- |"]
                lines += [f"| {k} | {g['names']} | {g['events']} | {g['us'] / 1e3:.1f} |"
                          for k, g in p["periods"].items()]
                lines += ["", "| GPU event | count | ms |", "| --- | --- | --- |"]
                lines += [f"| `{t['name'][:80]}` | {t['count']} | {t['us'] / 1e3:.2f} |" for t in p["top"]]
        busiest = max(procs.values(), key=lambda p: p["summed_us"], default=None)
        if busiest:
            lines += ["", "| event (busiest process) | count | ms |", "| --- | --- | --- |"]
            lines += [f"| `{t['name'][:80]}` | {t['count']} | {t['us'] / 1e3:.2f} |" for t in busiest["top"]]
        lines.append("")
    with open(os.path.join(out_dir, "summary.md"), "w") as f:
        f.write("\n".join(lines))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--learners", default="1", help="comma list of learner counts, e.g. 1,400")
    p.add_argument("--quick", action="store_true", help="32-decision rollouts (a smoke run)")
    p.add_argument("--bare", type=int, default=1024, help="decisions of the bare mjx.step loop (0: none)")
    p.add_argument("--env-set", action="append", default=[], metavar="FIELD=VALUE",
                   help="an env config field for the traced update, e.g. dynamics=analytic (repeatable; the bare "
                        "loop stays MJX's); the traces are named after it")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    config = train_throughput.bench_config(args.quick)
    overrides = tuple(tuple(kv.split("=", 1)) for kv in args.env_set)
    bad = [kv for kv in args.env_set if "=" not in kv]
    if bad:
        p.error(f"--env-set takes FIELD=VALUE, got {bad[0]!r}")
    if overrides:
        config = dataclasses.replace(config, env_overrides=tuple(config.env_overrides) + overrides)
    suffix = "".join(f"_{v}" for _, v in overrides)
    rows = []
    for n in (int(x) for x in args.learners.split(",")):
        programs = sweep.compile_programs(config, n)
        learners = sweep.grid(sra_config.Hyper.create(), range(programs.padded))
        hyper = jax.device_put(learners.hyper, programs.sharding)
        carry = {"state": programs.init(hyper, jax.device_put(learners.keys(), programs.sharding)), "update": 0}

        def one():
            carry["state"], metrics = programs.chunk(carry["state"], hyper, 1, jnp.int32(carry["update"]))
            carry["update"] += 1
            return metrics
        jax.block_until_ready(one())  # compile + warm up
        seconds, path = _trace(args.out, f"update_{n}{suffix}", one)
        what = "one update" + "".join(f", {k}={v}" for k, v in overrides)
        rows.append({"what": what, "learners": programs.padded, "seconds": seconds,
                     "decisions": config.rollout_length, "minibatch_steps": config.num_epochs * config.num_minibatches,
                     "summary": summarise(path, decisions=config.rollout_length,
                                          steps=config.num_epochs * config.num_minibatches)})
        print(f"update N={programs.padded}: {seconds:.3f}s traced", flush=True)
        _write(args.out, rows)
        if args.bare:
            batch = programs.padded * config.num_envs
            env = envs.make("sequential_reacher")
            init, run = env_throughput.bare_program(env, batch, args.bare)
            state = jax.jit(init)(jax.random.PRNGKey(0))
            run = jax.jit(run)
            jax.block_until_ready(run(state, jax.random.PRNGKey(1)))
            seconds, path = _trace(args.out, f"bare_{batch}", lambda: run(state, jax.random.PRNGKey(2)))
            rows.append({"what": f"bare mjx.step, {batch} envs", "learners": programs.padded, "seconds": seconds,
                         "decisions": args.bare, "summary": summarise(path, decisions=args.bare)})
            print(f"bare B={batch}: {seconds:.3f}s traced", flush=True)
            _write(args.out, rows)


if __name__ == "__main__":
    main()
