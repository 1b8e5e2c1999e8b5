"""Campaigns on a real local Dask cluster (two worker processes on loopback): a worker killed mid-campaign,
an interrupted campaign resumed, a recorded run re-run bit for bit, and ``edt-sweep`` as a user runs it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from edt_sweep.campaign import local_cluster, prepare, run_campaign
from edt_sweep.cli import main
from edt_sweep.results import read_results
from edt_sweep.spec import spec_from_dict

distributed = pytest.importorskip("distributed")  # a declared test dependency: make setup installs it

ROOT = Path(__file__).resolve().parents[1]
#: 8 runs: 6 of ~1 s (N_e = 4, 6000 s), and 2 whose combination the model rejects (classical orbit at e = 0).
CAMPAIGN = {
    "name": "kill_test", "seed": 3,
    "set": {"discretization.num_elements": 4, "model.orbit_state": "cartesian"},
    "run": {"duration": 6000.0, "output_interval": 20.0},
    "grid": {"model.orbit_state": ["cartesian", "classical"], "orbit.eccentricity": [0.001, 0.0],
             "scenario.current": [0.5, 1.5]},
}


@pytest.fixture(scope="module")
def client():
    cluster = local_cluster(2)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def spec():
    return spec_from_dict(CAMPAIGN, ROOT / "config")


def raw_ids(out: Path) -> list[str]:
    """Every run id written, duplicates included (the parts as they are on disk)."""
    ids = []
    for part in sorted((out / "results").glob("part-*.parquet")):
        ids += pq.read_table(part, columns=["run_id"]).column("run_id").to_pylist()
    return ids


def test_a_worker_killed_mid_campaign_loses_no_run(client, tmp_path):
    killed = {}

    def kill_a_busy_worker(row):
        if killed or row["status"] != "ok":
            return
        busy = {addr: keys for addr, keys in client.processing().items() if keys}
        addr = next(iter(busy))
        pid = client.run(os.getpid, workers=[addr])[addr]
        killed.update(pid=pid, keys=list(busy[addr]))
        os.kill(pid, signal.SIGKILL)

    outcome = run_campaign(prepare(spec(), tmp_path), client, progress=False, on_row=kill_a_busy_worker)
    assert killed, "no worker was busy after the first run: nothing was killed"
    table = read_results(tmp_path)
    assert sorted(table["run_id"]) == [f"r{k:05d}" for k in range(8)]
    assert sorted(raw_ids(tmp_path)) == sorted(table["run_id"])  # each run written once
    assert (table["status"] == "ok").sum() == 6 and (table["status"] == "invalid").sum() == 2
    assert outcome.counts == {"ok": 6, "failed": 0, "invalid": 2} and outcome.done == 8
    interrupted = [key.rsplit("-", 1)[-1] for key in killed["keys"]]
    rows = table.set_index("run_id").loc[interrupted]
    assert not rows["worker"].str.endswith(f":{killed['pid']}").any()  # they finished on another worker
    client.wait_for_workers(2, timeout=60)  # the nanny restarted the killed one
    assert killed["pid"] not in client.run(os.getpid).values()
    invalid = table[table["status"] == "invalid"]
    assert set(invalid["model.orbit_state"]) == {"classical"} and set(invalid["orbit.eccentricity"]) == {0.0}
    assert invalid["error"].str.startswith("orbit.eccentricity = 0.0 is out of range").all()


def test_an_interrupted_campaign_resumes_with_only_what_is_missing(client, tmp_path):
    seen = []

    def interrupt_after_two(row):
        seen.append(row["run_id"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    first = run_campaign(prepare(spec(), tmp_path), client, progress=False, on_row=interrupt_after_two)
    assert first.interrupted and first.done == 2
    assert sorted(raw_ids(tmp_path)) == sorted(seen)  # what finished is on disk
    with pytest.raises(Exception, match="already holds this campaign"):
        prepare(spec(), tmp_path)
    plan = prepare(spec(), tmp_path, resume=True)
    assert sorted(set(f"r{k:05d}" for k in plan.todo) | set(seen)) == [f"r{k:05d}" for k in range(8)]
    assert not set(f"r{k:05d}" for k in plan.todo) & set(seen)
    second = run_campaign(plan, client, progress=False)
    assert second.done == 8 - 2 and second.skipped == 2
    assert sorted(read_results(tmp_path)["run_id"]) == [f"r{k:05d}" for k in range(8)]
    assert len(raw_ids(tmp_path)) == 8
    assert prepare(spec(), tmp_path, resume=True).todo == []  # a third time: nothing to do

    # a recorded run, again in this process: every figure bit for bit
    assert main(["rerun", "r00001", "--out", str(tmp_path), "--params", str(tmp_path / "r1.yaml")]) == 0
    assert "num_elements: 4" in (tmp_path / "r1.yaml").read_text()
    assert main(["rerun", "r00099", "--out", str(tmp_path)]) == 2


def test_another_campaign_in_the_same_directory_is_refused(client, tmp_path):
    run_campaign(prepare(spec_from_dict({**CAMPAIGN, "grid": {"scenario.current": [1.0]},
                                         "run": {"duration": 100.0}}, ROOT / "config"), tmp_path), client,
                 progress=False)
    with pytest.raises(Exception, match="holds a different campaign"):
        prepare(spec(), tmp_path, resume=True)


def test_edt_sweep_command_on_its_own_local_cluster_and_on_an_existing_one(client, tmp_path):
    campaign = tmp_path / "tiny.yaml"
    campaign.write_text(f"name: tiny\nbase: {ROOT / 'config' / 'default.yaml'}\nseed: 5\n"
                        "set: {discretization.num_elements: 2}\nrun: {duration: 100.0, output_interval: 10.0}\n"
                        "grid: {scenario.current: [0.5, 1.0]}\n"
                        "random: {samples: 2, axes: {tether.damping: {log_uniform: [0.02, 0.2]}}}\n")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "edt_sweep.cli", str(campaign), "--out", str(out), "--workers", "1"]
    start = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert "tiny: 4 runs in" in done.stdout and "4 ok, 0 failed, 0 invalid" in done.stdout
    assert "4/4" in done.stderr  # the progress bar
    names = sorted(p.name for p in (out / "plots").iterdir())
    assert names == ["histograms.png", "vs_scenario_current.png", "vs_tether_damping.png"]  # one grid axis: no map
    assert len(read_results(out)) == 4
    again = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300, env=env)
    assert again.returncode == 0 and "nothing to do" in again.stdout
    assert time.monotonic() - start < 290

    other = tmp_path / "other"
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    done = subprocess.run([sys.executable, "-m", "edt_sweep.cli", str(campaign), "--out", str(other),
                           "--scheduler", address, "--quiet", "--no-plots"], capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert f"the cluster at {address} of 2 workers" in done.stdout
    assert read_results(other)["alpha_max_abs_deg"].tolist() == read_results(out)["alpha_max_abs_deg"].tolist()
    assert not (other / "plots").exists()


@pytest.mark.parametrize("args, text", [
    (["no-such.yaml", "--out", "x"], "no-such.yaml: no such campaign file"),
    (["{spec}", "--out", "x", "--workers", "0"], "--workers = 0 must be >= 1"),
    (["{spec}", "--out", "x", "--retry-failed"], "--retry-failed needs --resume"),
])
def test_bad_command_lines_are_one_line(tmp_path, capsys, args, text):
    campaign = tmp_path / "c.yaml"
    campaign.write_text("grid: {tether.lenght: [1.0]}\n")
    args = [a.replace("{spec}", str(ROOT / "config" / "sweeps" / "length_current.yaml")) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert text in err and err.count("\n") == 1
    assert main([str(campaign), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "grid.tether.lenght is not a parameter of 'tether'" in err and err.count("\n") == 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_campaign_keeps_its_finished_runs(tmp_path, sig):
    """SIGTERM to the client, or Ctrl-C (SIGINT to the whole process group, workers included), mid-campaign:
    exit 130, every finished run in a readable table, and --resume runs exactly the rest."""
    campaign = tmp_path / "c.yaml"
    campaign.write_text(f"name: stop\nbase: {ROOT / 'config' / 'default.yaml'}\n"
                        "set: {discretization.num_elements: 4}\nrun: {duration: 12000.0, output_interval: 20.0}\n"
                        "grid: {scenario.current: {start: 0.2, stop: 2.0, num: 10}}\n")
    # 12000 s per run: about 1.4 s each here, so the signal (0.5 s after the first flush, which comes within 5 s)
    # lands mid-campaign; at 4000 s the whole campaign once ended first and the signal hit the cluster's close
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "edt_sweep.cli", str(campaign), "--out", str(out), "--workers", "1", "--no-plots"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((out / "results").glob("part-*.parquet")) and time.monotonic() < deadline:  # a flush
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    time.sleep(0.5)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted: the finished runs are in" in stderr and "Traceback" not in stderr
    done = read_results(out)
    assert 1 <= len(done) < 10 and (done["status"] == "ok").all()
    again = subprocess.run(cmd + ["--resume", "--quiet"], capture_output=True, text=True, timeout=300, env=env)
    assert again.returncode == 0, again.stderr
    assert f"{10 - len(done)} of 10 runs to do" in again.stdout
    table = read_results(out)
    assert sorted(table["run_id"]) == [f"r{k:05d}" for k in range(10)] and len(raw_ids(out)) == 10


def test_a_stop_signal_during_the_close_still_closes_everything():
    """A Ctrl-C or SIGTERM (KeyboardInterrupt) while the client or the local cluster closes: the close is done
    again, nothing is left open, and the campaign reports the stop (exit 130) instead of dying with a traceback."""
    from edt_sweep.cli import _close

    class Closing:
        def __init__(self, interrupts):
            self.interrupts, self.closed = interrupts, 0

        def close(self):
            if self.interrupts:
                self.interrupts -= 1
                raise KeyboardInterrupt
            self.closed += 1

    client, cluster = Closing(1), Closing(2)
    assert _close(client, cluster) is True and client.closed == cluster.closed == 1
    quiet = Closing(0)
    assert _close(quiet, None) is False and quiet.closed == 1


def test_a_run_whose_worker_dies_too_often_is_a_failed_row(tmp_path):
    """With distributed's allowed-failures at 0, the first death of a busy worker makes Dask give up on its
    run (KilledWorker): that run is a failed row naming Dask's reason, the others finish, each recorded once.
    (The default, 3, is what the worker-kill test above relies on.)"""
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = local_cluster(2)
    killed = {}
    try:
        with distributed.Client(cluster) as client:
            def kill_a_busy_worker(row):
                if killed or row["status"] != "ok":
                    return
                busy = {addr: keys for addr, keys in client.processing().items() if keys}
                addr = next(iter(busy))
                killed.update(keys=list(busy[addr]), pid=client.run(os.getpid, workers=[addr])[addr])
                os.kill(killed["pid"], signal.SIGKILL)

            run_campaign(prepare(spec(), tmp_path), client, progress=False, on_row=kill_a_busy_worker)
    finally:
        cluster.close()
    assert killed
    table = read_results(tmp_path).set_index("run_id")
    assert len(table) == 8 and len(raw_ids(tmp_path)) == 8
    lost = [key.rsplit("-", 1)[-1] for key in killed["keys"]]
    assert set(table.index[table["status"] == "failed"]) == set(lost)
    assert table.loc[lost, "error"].str.startswith("dask: KilledWorker").all()
    assert (table["status"] == "ok").sum() == 6 - len(lost) and (table["status"] == "invalid").sum() == 2


def test_the_local_cluster_listens_on_loopback_only(client):
    import psutil

    me = psutil.Process()
    listening = [conn.laddr for proc in [me, *me.children(recursive=True)]
                 for conn in proc.net_connections(kind="inet") if conn.status == psutil.CONN_LISTEN]
    assert len(listening) >= 5  # the scheduler (comm and HTTP), two nannies, two workers
    assert {addr.ip for addr in listening} == {"127.0.0.1"}, listening
