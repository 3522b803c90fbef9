"""Start a multi-process run on this machine: N processes of one command, joined through jax.distributed.

    python -m sra.launch --processes 2 --cpu-devices 2 -- train.py --sweep critical_period --seeds 4 ...
    python -m sra.launch --processes 4 --gpus-per-process 1 -- train.py --sweep fidelity --seeds 20

Each process gets `SRA_COORDINATOR=127.0.0.1:<port>`, `SRA_NUM_PROCESSES` and `SRA_PROCESS_ID` (read by
`train.py`, see sra/distributed.py), and with `--cpu-devices K` K fake CPU devices (`JAX_PLATFORMS=cpu`,
`--xla_force_host_platform_device_count=K`) or with `--gpus-per-process G` its own G GPUs (`CUDA_VISIBLE_DEVICES`).
Process 0's output is shown as is, the others' with a `[pI]` prefix. SIGINT/SIGTERM are passed on to every process
(the run checkpoints after the chunk in flight, on all processes at once); when one process fails the others are
stopped and the launcher exits with its status. On a cluster use the scheduler instead (README: several hosts).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import List, Optional


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sra.launch", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--processes", "-n", type=int, required=True, help="number of processes (>= 1)")
    p.add_argument("--port", type=int, default=None, help="coordinator port on 127.0.0.1 (default: a free one)")
    p.add_argument("--cpu-devices", type=int, default=None, metavar="K",
                   help="K fake CPU devices per process (JAX_PLATFORMS=cpu): to try multi-process runs on a laptop")
    p.add_argument("--gpus-per-process", type=int, default=None, metavar="G",
                   help="give process i the GPUs i*G..i*G+G-1 (CUDA_VISIBLE_DEVICES)")
    p.add_argument("--grace", type=float, default=30.0, help="seconds a stopped process gets before it is killed")
    p.add_argument("command", nargs=argparse.REMAINDER, help="-- then the command (a .py file runs with this Python)")
    return p


def _command(cmd: List[str]) -> List[str]:
    if cmd and cmd[0] == "--":
        cmd = cmd[1:]
    if not cmd:
        raise SystemExit("python -m sra.launch: error: no command given after --")
    return [sys.executable] + cmd if cmd[0].endswith(".py") else cmd


def _env(i: int, n: int, port: int, args) -> dict:
    env = dict(os.environ, SRA_COORDINATOR=f"127.0.0.1:{port}", SRA_NUM_PROCESSES=str(n), SRA_PROCESS_ID=str(i),
               PYTHONUNBUFFERED="1")
    if args.cpu_devices:
        flags = [f for f in env.get("XLA_FLAGS", "").split() if "xla_force_host_platform_device_count" not in f]
        env["XLA_FLAGS"] = " ".join(flags + [f"--xla_force_host_platform_device_count={args.cpu_devices}"])
        env["JAX_PLATFORMS"] = "cpu"
    if args.gpus_per_process:
        g = args.gpus_per_process
        env["CUDA_VISIBLE_DEVICES"] = ",".join(str(d) for d in range(i * g, (i + 1) * g))
    return env


def _pump(stream, prefix: str, out) -> None:
    for line in iter(stream.readline, b""):
        out.write(prefix + line.decode(errors="replace"))
        out.flush()
    stream.close()


def main(argv: Optional[List[str]] = None) -> int:
    args = parser().parse_args(argv)
    if args.processes < 1:
        raise SystemExit(f"python -m sra.launch: error: --processes must be >= 1, got {args.processes}")
    for flag in ("cpu_devices", "gpus_per_process"):
        v = getattr(args, flag)
        if v is not None and v < 1:
            raise SystemExit(f"python -m sra.launch: error: --{flag.replace('_', '-')} must be >= 1, got {v}")
    cmd = _command(args.command)
    port = args.port or free_port()
    n = args.processes
    procs: List[subprocess.Popen] = []
    pumps = []
    for i in range(n):
        p = subprocess.Popen(cmd, env=_env(i, n, port, args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        procs.append(p)
        t = threading.Thread(target=_pump, args=(p.stdout, "" if i == 0 else f"[p{i}] ", sys.stdout), daemon=True)
        t.start()
        pumps.append(t)

    def forward(signum, frame):
        for p in procs:
            if p.poll() is None:
                p.send_signal(signum)

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    status = 0
    try:
        while True:
            codes = [p.poll() for p in procs]
            failed = [(i, c) for i, c in enumerate(codes) if c not in (None, 0)]
            if failed:
                i, status = failed[0]
                running = [j for j, c in enumerate(codes) if c is None]
                if running:
                    print(f"sra.launch: process {i} exited with status {status}; stopping the other "
                          f"{len(running)} process(es)", file=sys.stderr, flush=True)
                _stop(procs, args.grace)
                break
            if all(c == 0 for c in codes):
                break
            time.sleep(0.2)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    for t in pumps:
        t.join(timeout=5)
    return status if status >= 0 else 128 - status


def _stop(procs: List[subprocess.Popen], grace: float) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    deadline = time.time() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.time()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


if __name__ == "__main__":
    sys.exit(main())
