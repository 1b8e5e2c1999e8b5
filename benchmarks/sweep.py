"""What the campaign machinery (edt_sweep) costs per run, and campaign throughput against worker count.

    python benchmarks/sweep.py                 # overhead, then runs/hour at 1 and 2 workers (~3 minutes)
    python benchmarks/bench.py --sweep         # the same, as rows of the benchmark table

1. The bare core run: ``Simulation(cfg).run(one orbit, 10 s)`` at N_e = 10 (the default scenario, the
   point L = 20 km, i = 1 A of config/sweeps/length_current.yaml), in this process, after compilation.
2. The same run through :func:`edt_sweep.run.execute` in this process (the program loop, the figures of
   merit, the row), alternated with 1.
3. The same run ``repeats`` times as a campaign on a local cluster of one worker (Dask scheduling,
   transfer of the run and its row, the Parquet table): wall time per run from the first submission to
   the last row, the cluster already up and its worker warm.
4. config/sweeps/length_current.yaml (20 runs) on 1 and 2 workers: runs per hour, with and without the
   cluster's start-up (processes, imports, the warm-up run).

The overhead of the machinery is (campaign wall per run - bare run) / bare run, with the bare run timed
in this process and, as plain Dask tasks, in the worker process itself (the fair comparison: the same
process, whose speed can differ from this one's by a few per cent).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from distributed import Client  # noqa: E402

from edt_dynamics.simulation import Simulation  # noqa: E402
from edt_sweep.campaign import PLUGIN, WarmUp, local_cluster, prepare, run_campaign  # noqa: E402
from edt_sweep.run import execute  # noqa: E402
from edt_sweep.spec import load_spec, spec_from_dict  # noqa: E402

LENGTH_CURRENT = ROOT / "config" / "sweeps" / "length_current.yaml"


def default_point():
    """The run of length_current.yaml at L = 20 km, i = 1 A (the default scenario, one orbit)."""
    spec = load_spec(LENGTH_CURRENT)
    return next(r for r in spec.runs() if r.values == {"tether.length": 20000.0, "scenario.current": 1.0})


def bare_run(run) -> float:
    """The bare core run of ``run`` (s): Simulation(cfg).run(duration, output_interval), nothing else."""
    start = time.perf_counter()
    Simulation(run.config()).run(run.duration, run.output_interval)
    return time.perf_counter() - start


def bare_and_execute(repeats: int) -> dict:
    """Medians of the bare core run and of execute() on the same run, alternated in this process (s)."""
    run = default_point()
    execute(run)  # compile and load
    bare, swept = [], []
    for _ in range(repeats):
        bare.append(bare_run(run))
        swept.append(execute(run)["wall_s"])
    return {"bare_s": statistics.median(bare), "execute_s": statistics.median(swept), "bare_all": bare,
            "execute_all": swept}


def identical_campaign(repeats: int) -> dict:
    """``repeats`` copies of the default point as one campaign (a grid axis with one value repeated)."""
    return {"name": "overhead", "base": str(ROOT / "config" / "default.yaml"), "seed": 1,
            "run": {"orbits": 1, "output_interval": 10.0}, "grid": {"scenario.current": [1.0] * repeats}}


def campaign_overhead(repeats: int) -> dict:
    """Wall time per run of ``repeats`` default-point runs on a warm one-worker local cluster (s)."""
    spec = spec_from_dict(identical_campaign(repeats), ROOT)
    cluster = local_cluster(1)
    with Client(cluster) as client, tempfile.TemporaryDirectory() as out:
        client.register_plugin(WarmUp(), name=PLUGIN)
        client.submit(execute, spec.run(0), pure=False).result()  # the worker's first run loads everything

        def in_worker():  # the bare run in the worker itself, as plain tasks (no execute, no table)
            return [client.submit(bare_run, spec.run(0), pure=False).result() for _ in range(3)]

        before = in_worker()
        outcome = run_campaign(prepare(spec, out), client, progress=False)
        in_worker = before + in_worker()  # before and after: the machine's speed drifts by a few per cent
        from edt_sweep.results import read_results
        table = read_results(out)
    cluster.close()
    return {"wall_per_run_s": outcome.wall_s / repeats, "worker_wall_s": float(table["wall_s"].median()),
            "worker_core_s": float(table["core_s"].median()), "bare_in_worker_s": statistics.median(in_worker),
            "ok": outcome.counts["ok"]}


def throughput(workers: int) -> dict:
    """config/sweeps/length_current.yaml on a new local cluster of ``workers``: walls and runs per hour."""
    spec = load_spec(LENGTH_CURRENT)
    start = time.perf_counter()
    cluster = local_cluster(workers)
    with Client(cluster) as client, tempfile.TemporaryDirectory() as out:
        up = time.perf_counter() - start
        outcome = run_campaign(prepare(spec, out), client, progress=False)
    total = time.perf_counter() - start
    cluster.close()
    return {"workers": workers, "runs": spec.size, "ok": outcome.counts["ok"], "cluster_up_s": up,
            "campaign_s": outcome.wall_s, "total_s": total, "runs_per_hour": spec.size / total * 3600,
            "runs_per_hour_steady": spec.size / outcome.wall_s * 3600}


def measure(repeats: int = 5, campaign_repeats: int = 10, workers=(1, 2)) -> dict:
    local = bare_and_execute(repeats)
    dask = campaign_overhead(campaign_repeats)
    scaling = [throughput(n) for n in workers]
    bare = local["bare_s"]
    return {**local, **dask, "execute_overhead": local["execute_s"] / bare - 1,
            "campaign_overhead": dask["wall_per_run_s"] / bare - 1,
            "campaign_overhead_in_worker": dask["wall_per_run_s"] / dask["bare_in_worker_s"] - 1, "scaling": scaling}


def report(r: dict) -> None:
    print(f"bare core run (N_e = 10, one orbit): {r['bare_s']:.3f} s (median)")
    print(f"execute() in-process: {r['execute_s']:.3f} s, overhead {r['execute_overhead']:+.1%}")
    print(f"campaign of identical runs, 1 warm worker: {r['wall_per_run_s']:.3f} s per run "
          f"(worker: wall {r['worker_wall_s']:.3f} s, core {r['worker_core_s']:.3f} s), "
          f"overhead {r['campaign_overhead']:+.1%} of the bare run here, "
          f"{r['campaign_overhead_in_worker']:+.1%} of the bare run in the worker ({r['bare_in_worker_s']:.3f} s)")
    for s in r["scaling"]:
        print(f"length_current.yaml, {s['workers']} worker(s): {s['runs']} runs ({s['ok']} ok) in {s['total_s']:.1f} s "
              f"with the cluster's start ({s['cluster_up_s']:.1f} s): {s['runs_per_hour']:.0f} runs/h; "
              f"campaign alone {s['campaign_s']:.1f} s: {s['runs_per_hour_steady']:.0f} runs/h")


if __name__ == "__main__":
    report(measure())
