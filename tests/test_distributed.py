"""Several processes, one sweep (sra/distributed.py, sra/launch.py), tested with local CPU processes on loopback:
two processes with 2 fake CPU devices each against one process with 4, on a 2 x 2 grid sweep of the point-mass env
(4 learners, 16 tiny updates). The learner axis is sharded the same way in both, so the metrics agree bit for bit."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARGS = ["--env", "point_mass", "--preset", "tiny", "--seeds", "2", "--grid", "entropy_coef=0,5e-3",
        "--steps", "2048", "--updates-per-chunk", "4", "--checkpoint-every", "512", "--no-progress"]


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("SRA_COORDINATOR", "SRA_NUM_PROCESSES", "SRA_PROCESS_ID")}
    if "XLA_FLAGS" in extra:  # on top of the suite's own (conftest.py)
        extra["XLA_FLAGS"] = " ".join(filter(None, [env.get("XLA_FLAGS"), extra["XLA_FLAGS"]]))
    return dict(env, JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1", **extra)


def _launch(*args, timeout=420):
    cmd = [sys.executable, "-m", "sra.launch", "--processes", "2", "--cpu-devices", "2", "--grace", "5", "--",
           "train.py", *args]
    return subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=timeout)


def _metrics(run_dir):
    with np.load(os.path.join(run_dir, "metrics.npz")) as d:
        return {k: d[k] for k in d.files}


def _one_process_runs(*argvs):
    """`train.py`'s main called once per argv, in turn, in one process with 4 CPU devices: the later runs reuse the
    programs the first compiled (those of the same config and learner count)."""
    code = ("import sys; sys.path.insert(0, 'tests'); from cli_helpers import train_main\n"
            f"for argv in {[list(a) for a in argvs]!r}:\n"
            "    rc = train_main(*argv)\n"
            "    if rc:\n"
            "        sys.exit(rc)\n")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=420,
                          env=_env(XLA_FLAGS="--xla_force_host_platform_device_count=4"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two processes stopped after 8 of 16 updates (checkpointed on both), resumed by two processes to update 12;
    a resume on 3 devices is refused; then one process with 4 devices trains the reference run from scratch and
    resumes the two processes' run to the end."""
    base = tmp_path_factory.mktemp("dist")
    single, out = str(base / "single"), str(base / "two")
    first = _launch(*ARGS, "--out", out, "--stop-after", "8")
    assert first.returncode == 0, first.stdout[-3000:]
    partial = _metrics(out)
    second = _launch("--resume", out, "--no-progress", "--stop-after", "12")
    assert second.returncode == 0, second.stdout[-3000:]
    three = subprocess.run([sys.executable, "train.py", "--resume", out], cwd=ROOT, capture_output=True, text=True,
                           env=_env(XLA_FLAGS="--xla_force_host_platform_device_count=3"), timeout=300)
    last = _one_process_runs([*ARGS, "--out", single], ["--resume", out, "--no-progress"])
    assert last.returncode == 0, last.stdout[-2000:] + last.stderr[-2000:]
    return _metrics(single), (out, partial, _metrics(out), first.stdout + second.stdout, three)


def test_two_processes_equal_one_process_and_resume_to_the_same_result(runs):
    """Also across process counts: 2 processes -> 2 -> 1 process, with the same 4 devices in all."""
    ref, (out, partial, final, log, _) = runs
    assert "on 4 CPU device(s)" in log  # the global mesh spans both processes' devices
    assert partial["return"].shape == (4, 8) and ref["return"].shape == (4, 16)
    assert set(final) == set(ref)
    for k in ref:
        head = ref[k][:, :8] if ref[k].ndim == 2 else ref[k][:8] if k == "learner_steps" else ref[k]
        np.testing.assert_array_equal(partial[k], head, err_msg=k)
        np.testing.assert_array_equal(final[k], ref[k], err_msg=k)
    assert np.isfinite(ref["value_loss"]).all() and np.ptp(ref["return"][:, -1]) > 0  # learners really differ
    # Written once, by process 0: one set of per-update files, one config.json; orbax wrote both checkpoints.
    assert sorted(os.listdir(os.path.join(out, "checkpoints")))[-1] == "16"
    assert sorted(f for f in os.listdir(out) if f.endswith(".csv")) == ["progress.csv"]
    assert "[p1] done:" not in log  # process 1 prints nothing but errors


def test_resume_on_another_padded_size_is_refused_with_the_counts_that_fit(runs):
    three = runs[1][-1]
    assert three.returncode == 2 and "Traceback" not in three.stderr, three.stderr[-2000:]
    assert "holds 4 learner slots" in three.stderr and "need 6" in three.stderr and "1, 2, 4" in three.stderr


def test_a_process_that_dies_stops_the_other(tmp_path):
    out = str(tmp_path / "dead")
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=2", SRA_COORDINATOR="127.0.0.1:%d" % _port(),
               SRA_NUM_PROCESSES="2", SRA_HEARTBEAT_S="10")
    cmd = [sys.executable, "train.py", "--env", "point_mass", "--preset", "tiny", "--seeds", "4", "--steps",
           "200000", "--no-progress", "--out", out]
    logs = [open(tmp_path / f"p{i}.log", "w+") for i in range(2)]
    procs = [subprocess.Popen(cmd, cwd=ROOT, env=dict(env, SRA_PROCESS_ID=str(i)), stdout=logs[i],
                              stderr=subprocess.STDOUT) for i in range(2)]
    try:
        deadline = time.time() + 300
        while "compiling the training program" not in (tmp_path / "p0.log").read_text() and time.time() < deadline:
            assert procs[0].poll() is None, (tmp_path / "p0.log").read_text()[-2000:]
            time.sleep(0.5)
        procs[1].kill()  # mid-compile or mid-chunk: process 0 next needs it at the chunk's gather
        t = time.time()
        rc = procs[0].wait(timeout=120)  # bounded: the coordinator's heartbeat check, not a hang
        waited = time.time() - t
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for f in logs:
            f.close()
    text = (tmp_path / "p0.log").read_text()
    assert rc != 0 and waited < 120
    assert "another task died" in text or "unhealthy" in text, text[-2000:]


def test_launcher_stops_the_rest_when_one_fails_and_names_it(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sra.launch", "--processes", "2", "--grace", "5", "--", sys.executable,
                        "-c", "import os, sys, time; i = int(os.environ['SRA_PROCESS_ID']); "
                        "time.sleep(0.5) if i else time.sleep(60); sys.exit(3 if i else 0)"],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert "process 1 exited with status 3; stopping the other 1 process(es)" in r.stderr


@pytest.mark.parametrize("address, words", [("nohost", "not HOST:PORT"), ("localhost:99999", "1..65535"),
                                            ("no-such-host.invalid:1234", "does not resolve")])
def test_bad_coordinator_address_is_a_clear_error(address, words, capsys):
    """In this process: the address is checked before `jax.distributed.initialize` (nothing is joined or computed)."""
    from cli_helpers import train_main
    rc = train_main("--coordinator", address, "--num-processes", "2", "--process-id", "0", "--env", "point_mass",
                    "--preset", "tiny")
    err = capsys.readouterr().err
    assert rc == 2 and words in err and address.split(":")[0] in err, err[-1500:]
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_importing_the_stack_leaves_the_backend_uninitialised():
    """jax.distributed.initialize must come before any computation: no module of sra may compute at import."""
    code = ("import jax._src.xla_bridge as xb\n"
            "def boom(*a, **k): raise SystemExit('the XLA backend was initialised at import')\n"
            "xb.backends = boom\n"
            "import sweeps, sra, sra.cli, sra.envs, sra.goals, sra.sweep, sra.loop, sra.ppo, sra.curricula\n"
            "sra.cli.parser().parse_args(['--env', 'walker'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-1500:]


def _port() -> int:
    from sra.launch import free_port
    return free_port()
