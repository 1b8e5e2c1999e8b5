"""Fault injection: SIGINT, SIGTERM and SIGHUP at every moment of a node's life end it with exit 0 and a complete log.

Two kinds of runs, each a real ``edt-sim`` process:

- At a chosen moment (:data:`INJECT`): the node sends the signal to itself
  from inside one start-up or run step (``rclpy.init``, reading the parameters,
  opening the log, the Simulation build, registering the channels, a step, a
  publish, while paused, between two paced ticks, while finishing the log).
- At random moments: 20 SIGINT runs (half as fast as possible, half paced at
  a real-time factor of 50), the moment drawn from the instant the entry point
  has installed its handlers (``SigCgt`` in ``/proc/<pid>/status``) to a second
  and a half after a measured start-up. Before that instant Python itself is
  starting (twice: the ROS wheels' bootstrap re-executes it) and the signal's
  default action applies; no log exists yet (README, "What happens when").
  Six of them have a subscriber in another process recording what went on the
  wire, which must be a subset of the log; their moment is drawn within a
  second after the fifth sample arrived.

Every log must be complete: readable by rosbags' ``AnyReader`` (which refuses a
file without its summary and footer), every sample topic with the same samples
at t = 0, step, 2 step, ..., and the ``health`` record that finishing the log
writes once the model exists.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
BASE_PARAMS = ("discretization.num_elements:=4", "sim.progress_every:=0.0")

INJECT = textwrap.dedent('''
    """edt-sim with a stop signal sent to itself at one moment: python inject.py PHASE SIGNAL [--ros-args ...]."""
    import os, signal, sys, threading, time

    phase, sig = sys.argv[1], getattr(signal, sys.argv[2])
    sys.argv = ["edt-sim", *sys.argv[3:]]

    def hit():
        os.kill(os.getpid(), sig)
        time.sleep(0.2)  # the handler runs here: Interrupted where start-up may be cut short, else only recorded

    def before(owner, name, call=1):
        orig, calls = getattr(owner, name), [0]
        def wrapper(*args, **kwargs):
            calls[0] += 1
            if calls[0] == call:
                hit()
            return orig(*args, **kwargs)
        setattr(owner, name, wrapper)

    def later(seconds):
        threading.Timer(seconds, os.kill, (os.getpid(), sig)).start()

    import edt_ros.node as nd
    from edt_ros import entry, runner

    if phase == "init":
        before(nd.rclpy, "init")
    elif phase == "parameters":
        before(nd, "read_parameters")
    elif phase == "log_open":
        before(nd, "open_node_log")
    elif phase == "build":
        before(runner, "Simulation")
    elif phase == "make_io":
        before(nd.EDTSimNode, "_make_io")
    elif phase == "step":
        before(nd.Runner, "step", call=5)
    elif phase == "publish":
        before(nd.EDTSimNode, "_publish", call=5)
    elif phase == "close":
        before(nd.EDTSimNode, "close")
    elif phase == "paused":
        orig_tick = nd.EDTSimNode._tick
        def tick(self):
            if self.runner.ticks >= 3 and not self.runner.paused:
                self.runner.paused = True
                later(0.5)
            return orig_tick(self)
        nd.EDTSimNode._tick = tick
    elif phase == "idle":  # paced: the signal lands while the node waits for its next tick
        orig_spin = nd._spin
        def spin(node):
            later(1.5)
            return orig_spin(node)
        nd._spin = spin
    else:
        raise SystemExit(f"unknown phase {phase}")
    sys.exit(entry.sim())
''')

SUBSCRIBER = textwrap.dedent('''
    """Record the header stamps of every PoseStamped received on TOPIC into OUT (one line each, flushed)."""
    import sys
    import rclpy
    from geometry_msgs.msg import PoseStamped

    topic, out = sys.argv[1], open(sys.argv[2], "w", buffering=1)
    rclpy.init()
    node = rclpy.create_node("wire_recorder")
    node.create_subscription(PoseStamped, topic, lambda m: out.write(f"{m.header.stamp.sec} {m.header.stamp.nanosec}\\n"),
                             100)
    out.write("ready\\n")
    try:
        rclpy.spin(node)
    except BaseException:
        pass
''')


def node_env(tmp_path: Path, localhost: bool = False) -> dict:
    env = dict(os.environ)
    env["ROS_LOG_DIR"] = str(tmp_path / "roslog")
    if localhost:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    return env


def ros_args(log: Path, *params: str, namespace: str = "") -> list[str]:
    args = ["--ros-args", "-p", f"sim.log_path:={log}"]
    for p in (*BASE_PARAMS, *params):
        args += ["-p", p]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    return args


def handlers_installed(pid: int) -> bool:
    """True once the process catches SIGHUP: edt-sim's entry point has installed its handlers (Linux)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(mask >> (signal.SIGHUP - 1) & 1)


def wait_handlers(proc: subprocess.Popen, timeout: float = 60.0) -> float:
    """Wait until ``proc`` has its stop-signal handlers; return that monotonic instant."""
    deadline = time.monotonic() + timeout
    while not handlers_installed(proc.pid):
        assert proc.poll() is None, "edt-sim ended before installing its signal handlers"
        assert time.monotonic() < deadline, "edt-sim did not install its signal handlers"
        time.sleep(0.002)
    return time.monotonic()


def check_log(log: Path, node: str = "/edt_sim", step: float = 1.0) -> int:
    """Assert that ``log`` is complete and its samples consistent; return the number of output samples.

    Complete: rosbags' AnyReader reads it (it needs the summary and footer) and
    it has its metadata; once it has samples, the ``health`` record of the end.
    Consistent: each sample topic holds the same samples, at t = 0, step, 2 step, ...
    """
    from mcap.reader import make_reader

    from edt_ros.mcap_log import read_log
    from edt_ros.topics import SAMPLE_KEYS, topic_names

    data = read_log(log)
    with open(log, "rb") as f:
        meta = {m.name for m in make_reader(f).iter_metadata()}
    assert {"edt_sim", "config", "node_settings"} <= meta, meta
    names = topic_names(node)
    times = {key: [t for t, _ in data.get(names[key], [])] for key in SAMPLE_KEYS}
    n = len(times["pose_a"])
    for key, ts in times.items():
        assert ts == times["pose_a"], f"{key}: {len(ts)} samples against {n} on pose_a"
    assert times["pose_a"] == [round(k * step * 1e9) for k in range(n)]
    if n:
        assert "health" in meta, "a log with samples ends with the health record"
    return n


def pose_stamps(log: Path, node: str) -> set[tuple[int, int]]:
    from edt_ros.mcap_log import read_log
    from edt_ros.topics import topic_names

    return {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in read_log(log)[topic_names(node)["pose_a"]]}


def finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


# ---------------------------------------------------------------- at chosen moments

MOMENTS = [
    ("init", "SIGINT"), ("parameters", "SIGHUP"), ("log_open", "SIGTERM"), ("build", "SIGINT"), ("build", "SIGHUP"),
    ("make_io", "SIGTERM"), ("step", "SIGHUP"), ("publish", "SIGINT"), ("paused", "SIGTERM"), ("idle", "SIGHUP"),
    ("close", "SIGINT"),
]


@pytest.mark.parametrize(("phase", "signame"), MOMENTS, ids=[f"{p}-{s}" for p, s in MOMENTS])
def test_stop_signal_at_each_moment_exits_0_with_a_complete_log(tmp_path, rclpy_module, phase, signame):
    script = tmp_path / "inject.py"
    script.write_text(INJECT)
    log = tmp_path / "run.mcap"
    params = {"idle": ("scenario.duration:=0.0", "sim.real_time_factor:=1.0"),
              "close": ("scenario.duration:=3.0",)}.get(phase, ("scenario.duration:=0.0",))
    proc = subprocess.run([sys.executable, str(script), phase, signame, *ros_args(log, *params)],
                          env=node_env(tmp_path), capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    if phase in ("init", "parameters"):  # before the log is created: no file at all
        assert last == f"edt_sim: stopped by {signame} during start-up"
        assert not log.exists()
        return
    n = check_log(log)
    if phase in ("log_open", "build"):  # created, finished without samples
        assert last == f"edt_sim: stopped by {signame} during start-up" and n == 0
    elif phase == "close":  # the run had ended; the signal while finishing the log changes nothing
        assert last.startswith("edt_sim: done at t = 3 s") and n == 4
    else:
        assert last.startswith(f"edt_sim: stopped by {signame} at t = ") and n >= 1


# ---------------------------------------------------------------- at random moments

def _start_up_seconds(tmp_path: Path) -> float:
    """Wall time from the handlers to the end of a 1 s run, two runs at once (as the random runs go)."""
    def one(k: int) -> float:
        log = tmp_path / f"calibrate_{k}.mcap"
        proc = subprocess.Popen([str(BIN / "edt-sim"), *ros_args(log, "scenario.duration:=1.0")],
                                env=node_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready = wait_handlers(proc)
        rc, _, err = finish(proc)
        assert rc == 0, err
        return time.monotonic() - ready
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        return max(pool.map(one, range(2)))


def _random_run(tmp_path: Path, k: int, delay: float, paced: bool, wire: bool) -> dict:
    namespace = f"/faults_{uuid.uuid4().hex[:8]}" if wire else ""
    node = f"{namespace}/edt_sim"
    log = tmp_path / f"random_{k}.mcap"
    params = ["scenario.duration:=0.0"] + (["sim.real_time_factor:=50.0"] if paced else [])
    env = node_env(tmp_path, localhost=wire)
    recorder = recorded = None
    if wire:
        script, recorded = tmp_path / "recorder.py", tmp_path / f"wire_{k}.txt"
        script.write_text(SUBSCRIBER)
        recorder = subprocess.Popen([sys.executable, str(script), f"{node}/body_a/pose", str(recorded)], env=env)
    try:
        proc = subprocess.Popen([str(BIN / "edt-sim"), *ros_args(log, *params, namespace=namespace)],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        start = wait_handlers(proc)
        if wire:  # the moment is drawn once the run steps and publishes: 5 samples on the wire
            deadline = time.monotonic() + 90
            while (not recorded.exists() or recorded.read_text().count("\n") < 6) and proc.poll() is None:
                assert time.monotonic() < deadline, "the recorder received nothing"
                time.sleep(0.01)
            start = time.monotonic()
        time.sleep(max(0.0, start + delay - time.monotonic()))
        proc.send_signal(signal.SIGINT)
        rc, out, err = finish(proc)
    finally:
        if recorder is not None:  # SIGINT, not SIGKILL: Fast DDS then removes its shared-memory files
            time.sleep(0.5)
            recorder.send_signal(signal.SIGINT)
            try:
                recorder.wait(timeout=30)
            except subprocess.TimeoutExpired:
                recorder.kill()
                recorder.wait(timeout=30)
    result = {"run": k, "paced": paced, "wire": wire, "delay_s": round(delay, 3), "rc": rc,
              "last": out.strip().splitlines()[-1] if out.strip() else "", "traceback": "Traceback" in err,
              "err": err[-3000:] if "Traceback" in err else "",
              "log": log.exists(), "samples": None, "on_wire": None}
    if log.exists():
        result["samples"] = check_log(log, node)
    if wire:
        seen = {tuple(map(int, line.split())) for line in recorded.read_text().splitlines()[1:]}
        result["on_wire"] = len(seen)
        result["wire_not_in_log"] = len(seen - pose_stamps(log, node))
    return result


def test_a_signal_inside_a_finaliser_interrupts_after_it(capfd):
    """Start-up work is interruptible; a signal that comes while a ``__del__`` runs must not raise inside it
    (Python would print "Exception ignored in ..." with a traceback and drop the exception): it is sent again
    and interrupts once the finaliser has returned."""
    from edt_ros.shutdown import STOP_SIGNALS, Interrupted, Signals

    class Finalised:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, inside __del__

    saved = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    state = Signals()
    try:
        state.install()
        with pytest.raises(Interrupted), state.interruptible():
            Finalised()  # no reference kept: finalised at once
            time.sleep(2.0)  # the signal sent again lands here
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    assert state.received == signal.SIGINT
    assert "Exception ignored" not in capfd.readouterr().err


def test_twenty_sigint_runs_at_random_moments(tmp_path, rclpy_module):
    rng = random.Random(int(os.environ.get("EDT_FAULT_SEED", "13")))
    start_up = _start_up_seconds(tmp_path)
    plans = []
    for k in range(20):
        paced, wire = k % 2 == 1, k in (2, 5, 8, 11, 14, 17)
        if wire:
            delay = rng.uniform(0.0, 1.0)  # after the fifth sample on the wire
        elif k % 4 in (0, 1):
            delay = rng.uniform(0.0, start_up)  # spread over the start-up
        else:
            delay = start_up + rng.uniform(0.0, 1.5)  # while running
        plans.append((k, delay, paced, wire))
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda plan: _random_run(tmp_path, *plan), plans))
    report = os.environ.get("EDT_FAULT_REPORT")
    if report:
        Path(report).write_text(json.dumps({"start_up_s": start_up, "runs": results}, indent=1))
    assert [r["rc"] for r in results] == [0] * 20, results
    assert not any(r["traceback"] for r in results), "\n".join(
        f"run {r['run']} (delay {r['delay_s']} s):\n{r['err']}" for r in results if r["traceback"])
    for r in results:
        assert r["last"].startswith("edt_sim: stopped by SIGINT"), r
        assert r["log"] or r["last"].endswith("during start-up"), r  # no log only when stopped before creating it
        if r["wire"]:
            assert r["on_wire"] > 0 and r["wire_not_in_log"] == 0, r
    assert sum(1 for r in results if r["samples"]) >= 8, "too few runs were signalled while running"
