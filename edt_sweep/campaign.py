"""Run a campaign on Dask: a local cluster by default, an existing one by address.

Each run is one task, :func:`edt_sweep.run.execute` on a :class:`~edt_sweep.spec.RunSpec`,
run in-process in a worker: a worker imports the core and loads its compiled
code once (:class:`WarmUp`, at worker start), then runs task after task. The
client gathers rows as they finish and writes them to the results table
(:class:`~edt_sweep.results.ResultStore`). A run's own failure is a row with
its reason; a task Dask gives up on (its worker died ``allowed-failures``
times, distributed's setting, 3 by default) is recorded as failed with
Dask's reason. A worker that dies is restarted by its nanny and its runs go
to the workers left: no run is lost, none is recorded twice.

The local cluster listens on loopback only (its scheduler's HTTP server too)
and runs ``workers`` processes of one thread each (the core is single-threaded;
the nanny sets ``OMP_NUM_THREADS=1``). The workers share the compiled-code cache on disk (numba's
``__pycache__`` next to the sources, or ``NUMBA_CACHE_DIR``, inherited).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from distributed import Client, LocalCluster, WorkerPlugin, as_completed
from tqdm import tqdm

from .results import ResultStore, failed_ids
from .run import blank_figures, execute
from .spec import CampaignSpec, RunSpec, run_id

#: Name of the warm-up plugin on the scheduler (registering it again replaces it).
PLUGIN = "edt-sweep-warm-up"


class WarmUp(WorkerPlugin):
    """Import the core and load its compiled code when a worker starts (again after a restart).

    ``local``: the worker belongs to our own local cluster, so Ctrl-C at the terminal (SIGINT to the whole
    process group) is for the client alone, which stops the campaign and the cluster in order; a worker of
    someone else's cluster keeps its own handling.
    """

    def __init__(self, local: bool = False):
        self.local = local

    def setup(self, worker) -> None:
        if self.local:
            _ignore_interrupt()
        warm_up()


def _ignore_interrupt():
    """Ignore SIGINT in this process (from its main thread only; elsewhere it cannot be changed); the previous handler."""
    if threading.current_thread() is threading.main_thread():
        return signal.signal(signal.SIGINT, signal.SIG_IGN)
    return None


def warm_up() -> float:
    """Build and advance a two-element model once: loads every compiled kernel a run needs (s spent)."""
    start = time.perf_counter()
    from edt_dynamics.parameters import SimulationConfig
    from edt_dynamics.simulation import Simulation

    Simulation(SimulationConfig().replace(discretization={"num_elements": 2})).advance(1.0)
    return time.perf_counter() - start


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` processes of one thread each, every socket on loopback.

    The worker processes are started with SIGINT ignored (they inherit it), so that Ctrl-C reaches the
    client only (see :class:`WarmUp`).
    """
    previous = _ignore_interrupt()
    try:
        # The scheduler always serves HTTP (health, metrics; the dashboard if bokeh is installed): on loopback
        # and a free port, not distributed's default of port 8787 on every interface.
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


@dataclass
class Outcome:
    """What a campaign did: runs recorded now, by status; runs skipped as already recorded; wall time (s)."""

    done: int = 0
    counts: dict = field(default_factory=lambda: {"ok": 0, "failed": 0, "invalid": 0})
    skipped: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    physics: list = field(default_factory=list)  # run ids whose health reached "error"


def pending(spec: CampaignSpec, done: set[str], retry: set[str] = frozenset()) -> list[int]:
    """Indices of the runs with no row (and of those in ``retry``)."""
    return [k for k in range(spec.size) if run_id(k) not in done or run_id(k) in retry]


@dataclass
class Plan:
    """A campaign directory opened for work: its store and the indices of the runs still to do."""

    spec: CampaignSpec
    out: Path
    store: ResultStore
    todo: list[int]
    spec_text: str | None = None


def prepare(spec: CampaignSpec, out: str | Path, *, resume: bool = False, retry_failed: bool = False,
            spec_text: str | None = None) -> Plan:
    """Check ``out`` for ``spec`` and list what is left to run; nothing is written, no cluster is needed.

    Raises :class:`~edt_sweep.results.CampaignExists` if ``out`` holds another campaign, or this one
    without ``resume``. The directory is created when the campaign starts (:func:`run_campaign`).
    """
    store = ResultStore(out, spec)
    done = store.open(resume)
    retry = failed_ids(out) if retry_failed else set()
    return Plan(spec, Path(out), store, pending(spec, done, retry), spec_text)


def run_campaign(plan: Plan, client: Client, *, progress: bool = True, local: bool = False,
                 on_row: Callable[[dict], None] | None = None) -> Outcome:
    """Run the runs of ``plan`` on ``client``'s cluster; their rows go to the store as they finish.

    ``on_row`` is called with each row as it is recorded. Ctrl-C cancels the rest and keeps what finished.
    ``local``: the cluster is our own :func:`local_cluster` (its workers leave Ctrl-C to the client).
    """
    start = time.perf_counter()
    spec, store, todo = plan.spec, plan.store, plan.todo
    outcome = Outcome(skipped=spec.size - len(todo))
    if not todo:
        return outcome
    store.create(plan.spec_text)
    trajectories = None
    if spec.trajectories:
        from .trajectories import create_store
        trajectories = create_store(plan.out.resolve())
    client.register_plugin(WarmUp(local=local), name=PLUGIN)
    digest, queue = spec.digest(), iter(todo)
    in_flight: dict[str, RunSpec] = {}

    def submit() -> list:
        """The next run as a task (none when all are out); its RunSpec is built only now."""
        index = next(queue, None)
        if index is None:
            return []
        run = spec.run(index, trajectories)
        key = f"edt-run-{digest}-{run.run_id}"
        in_flight[key] = run
        return [client.submit(execute, run, key=key, pure=False)]

    # A bounded window of tasks: a million-run campaign holds a few dozen runs in memory, not a million
    window = max(16, 4 * len(client.scheduler_info(n_workers=-1)["workers"]))
    first = [f for _ in range(window) for f in submit()]
    tasks = as_completed(first, with_results=True, raise_errors=False)
    bar = tqdm(total=len(todo), desc=spec.name, unit="run", disable=not progress, dynamic_ncols=True)
    try:
        for future, result in tasks:
            run = in_flight.pop(future.key)
            row = result if isinstance(result, dict) else _dask_failure(run, result)
            future.release()
            for nxt in submit():
                tasks.add(nxt)
            store.add(row)
            _count(outcome, row)
            bar.set_postfix(ok=outcome.counts["ok"], failed=outcome.counts["failed"] + outcome.counts["invalid"],
                            refresh=False)
            bar.update(1)
            if on_row is not None:
                on_row(row)
    except KeyboardInterrupt:
        outcome.interrupted = True
        client.cancel(list(tasks.futures))
    finally:
        bar.close()
        store.flush()
    if not outcome.interrupted:
        store.compact()
    outcome.wall_s = time.perf_counter() - start
    return outcome


def _count(outcome: Outcome, row: dict) -> None:
    outcome.done += 1
    outcome.counts[row["status"]] = outcome.counts.get(row["status"], 0) + 1
    if row.get("health") == "error":
        outcome.physics.append(row["run_id"])


def _dask_failure(run: RunSpec, error) -> dict:
    """The row of a run Dask gave up on (e.g. ``KilledWorker``: its worker died too often).

    ``error``: what ``as_completed(raise_errors=False)`` gives for an erred task, the ``(type, exception,
    traceback)`` triple, or the exception itself.
    """
    if isinstance(error, tuple) and len(error) == 3:
        error = error[1]
    return {"run_id": run.run_id, "index": run.index, "status": "failed", "worker": "", **run.values,
            "error": f"dask: {type(error).__name__}: {error}", **blank_figures()}


def open_client(scheduler: str | None, workers: int | None) -> tuple[Client, LocalCluster | None]:
    """A client of the cluster at ``scheduler``, or of a new local cluster of ``workers`` processes."""
    if scheduler:
        return Client(scheduler, timeout="20s"), None
    cluster = local_cluster(workers or os.cpu_count() or 1)
    return Client(cluster), cluster
