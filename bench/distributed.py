"""The cost of running one sweep as several processes (issue 17): the same learners as one process with D devices
against P processes with D/P devices each (`python -m sra.launch`, loopback, jax.distributed), both with fake CPU
devices unless a GPU is there. Each run is a `train.py` subprocess; its `done:` line gives the wall-clock and the
compile, and the comparison is of the time after the compile (per update), where the per-chunk gather of the
summaries and the stop vote are the only additions.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from typing import Dict, List

from bench import common

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DONE = re.compile(r"^done: ([\d,]+) learner steps x (\d+) learner\(s\) in (\d+) s .*incl\. compile (\d+) s", re.M)


def _train(args: List[str], processes: int, devices: int) -> Dict[str, float]:
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["train.py", *args, "--out", os.path.join(tmp, "run"), "--no-progress"]
        if processes == 1:
            env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
            cmd = [sys.executable] + cmd
        else:
            cmd = [sys.executable, "-m", "sra.launch", "--processes", str(processes), "--cpu-devices",
                   str(devices // processes), "--"] + cmd
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3000)
    m = DONE.search(out.stdout)
    if out.returncode != 0 or m is None:
        raise RuntimeError(f"{' '.join(cmd)} failed (status {out.returncode}):\n{out.stdout[-2000:]}")
    wall, compile_s = float(m.group(3)), float(m.group(4))
    return {"wall_s": wall, "compile_s": compile_s, "after_compile_s": wall - compile_s}


def run(quick: bool = False, devices: int = 4, processes: int = 2) -> List[Dict]:
    steps = 20_480 if quick else 102_400  # 4 / 20 updates of the cpu preset's 5,120
    args = ["--env", "sequential_reacher", "--preset", "cpu", "--seeds", str(devices), "--steps", str(steps),
            "--updates-per-chunk", "2"]
    one = _train(args, 1, devices)
    many = _train(args, processes, devices)
    ratio = many["after_compile_s"] / max(one["after_compile_s"], 1e-9)
    row = common.row("distributed", learners=devices, devices=devices, processes=processes, steps=steps,
                     one_process_s=one["after_compile_s"], processes_s=many["after_compile_s"],
                     ratio=ratio, one_process_compile_s=one["compile_s"], processes_compile_s=many["compile_s"])
    print(f"distributed: {devices} learners on {devices} CPU devices, after the compile: 1 process "
          f"{one['after_compile_s']:.0f} s, {processes} processes {many['after_compile_s']:.0f} s ({ratio:.2f} x)")
    return [row]
