"""Benchmarks of the EDT core, measured side by side with a straightforward reference configuration.

    python benchmarks/bench.py            # everything (several minutes)
    python benchmarks/bench.py --quick    # smaller sizes, shorter runs
    python benchmarks/bench.py --load     # only the node under load (benchmarks/load.py), ~2 minutes
    python benchmarks/bench.py --mission  # only config/mission.yaml against the paper profile, N_e = 32
    python benchmarks/bench.py --sweep    # only the campaign machinery (benchmarks/sweep.py), ~3 minutes

Reference configuration = the paper's setup as one would first write it with
this code: the paper's equations (pointwise end coupling, Keplerian frame
rates), Simpson's rule with 101 points per element, scipy's BDF on the
explicit form with a dense finite-difference Jacobian. Fast configuration =
the defaults: the consistent end coupling and osculating frame rates
(docs/model/end-coupling.md), Gauss-Legendre 5 points, SUNDIALS IDA on the
residual form with the coloured sparse Jacobian and the structured Newton
LU, IDA calling the compiled residual and solve directly (the direct path).
The fast configuration is also measured on IDA's public path (scikit-sundae's
API, what runs where the direct path's guard fails: GMRES preconditioned by
the structured LU, its default, and SuperLU_MT on the coloured Jacobian),
side by side with the direct path in the same run. Both use the same compiled kernels.
The consistent coupling has no explicit chain (its explicit
form solves the residual form), so the reference keeps the paper's; the
cost of the coupling itself is measured separately, both couplings with the
fast solver on the same run. Numba compilation is done (and cached) before
anything is timed.

The node under load (:func:`node_load`, last): the node at a real-time factor
of 100 with a controller sending 100 commands per wall second, alone and with
two subscribers to every output; the achieved factor (from ``/clock`` at the
controller), the node's windowed and since-start figures, command intake,
against the core alone on the same steps with a new current at every step.

Output: a table ``what | size | time | ratio`` and ``benchmarks/results.json``
(``--load``: ``benchmarks/results_load.json``, ``--mission``: ``benchmarks/results_mission.json``,
``--sweep``: ``benchmarks/results_sweep.json``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from edt_dynamics import ida_public
from edt_dynamics.config import load_config
from edt_dynamics.mms.manufactured import ManufacturedForcing, fem_solution
from edt_dynamics.mms.study import fem_study, mms_config
from edt_dynamics.model import EDTModel
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation

FAST = dict(quadrature="gauss", integrator="ida")
REFERENCE = dict(quadrature="simpson", integrator="scipy-bdf")
#: the paper's equations as written (the reference's model), and the MMS base with them
PAPER_MODEL = {"end_coupling": "paper", "orbital_frame": "paper"}
MMS_PAPER = SimulationConfig().replace(orbit={"eccentricity": 0.01}, model=PAPER_MODEL)
ROWS: list[dict] = []


def row(what: str, size: str, seconds: float | None, ratio: float | None = None, note: str = "") -> None:
    ROWS.append(dict(what=what, size=size, time_s=seconds, ratio=ratio, note=note))
    r = "" if ratio is None else f"{ratio:8.2f}x"
    t = "—" if seconds is None else f"{seconds:11.4g} s"
    print(f"| {what:<50} | {size:<16} | {t:>13} | {r:>9} | {note}", flush=True)


@contextlib.contextmanager
def ida_path(path: str, linsolver: str = ida_public.DEFAULT_LINEAR_SOLVER):
    """Run the block on IDA's ``path`` (``EDT_IDA_PATH``), the public one with ``linsolver``."""
    saved = os.environ.get("EDT_IDA_PATH"), ida_public.DEFAULT_LINEAR_SOLVER
    os.environ["EDT_IDA_PATH"], ida_public.DEFAULT_LINEAR_SOLVER = path, linsolver
    try:
        yield
    finally:
        if saved[0] is None:
            os.environ.pop("EDT_IDA_PATH")
        else:
            os.environ["EDT_IDA_PATH"] = saved[0]
        ida_public.DEFAULT_LINEAR_SOLVER = saved[1]


def best_orbit_run(repeats: int, *args, **kwargs) -> tuple[float, dict]:
    """:func:`orbit_run` ``repeats`` times: the fastest wall time, with its work."""
    return min((orbit_run(*args, **kwargs) for _ in range(repeats)), key=lambda r: r[0])


def residual_cost(ne: int, quadrature: str, forcing: bool, repeat: int) -> float:
    """Mean wall time of one residual evaluation (s)."""
    cfg = mms_config(num_elements=ne, quadrature=quadrature)
    sol = fem_solution(cfg)
    model = EDTModel(cfg, ManufacturedForcing(sol) if forcing else None)
    y = sol.initial_state(model)
    yp = model.rhs(0.0, y)
    res = np.zeros_like(y)
    model.residual(0.1, y, yp, res)
    best = math.inf
    for _ in range(3):  # best of three batches: robust to a busy machine
        start = time.perf_counter()
        for k in range(repeat):
            model.residual(0.1 + 1e-3 * k, y, yp, res)
        best = min(best, (time.perf_counter() - start) / repeat)
    return best


def orbit_run(ne: int, duration: float, integrator: str, quadrature: str, paper: bool = False) -> tuple[float, dict]:
    """Wall time and work of ``duration`` s of the default scenario (``paper``: the paper's coupling and frame)."""
    cfg = SimulationConfig().replace(
        discretization={"num_elements": ne, "quadrature": quadrature}, integrator={"method": integrator},
        model=PAPER_MODEL if paper else {},
    )
    start = time.perf_counter()
    sim = Simulation(cfg)
    traj = sim.run(duration, 60.0)
    return time.perf_counter() - start, traj.work


def mission_cost(quick: bool) -> None:
    """Cost per simulated second of config/mission.yaml (every effect on) against the paper profile, same run."""
    root = Path(__file__).resolve().parents[1] / "config"
    duration = 600.0 if quick else 5553.6
    walls = {}
    for name in ("default", "mission"):
        cfg = load_config(root / f"{name}.yaml").replace(discretization={"num_elements": 32})
        Simulation(cfg).run(10.0, 10.0)  # compile / load the cache of this profile's residual
        start = time.perf_counter()
        traj = Simulation(cfg).run(duration, 60.0)
        walls[name] = time.perf_counter() - start
        note = f"{traj.work['nsteps']} steps, {1e3 * walls[name] / duration:.3f} ms per simulated s"
        if name == "mission":
            row("mission.yaml: J2..J6, IGRF 13, OML, NRLMSIS, Cartesian orbit", f"N_e=32, {duration:.0f} s",
                walls[name], walls[name] / walls["default"], "mission / paper profile, same run; " + note)
        else:
            row("paper profile (config/default.yaml)", f"N_e=32, {duration:.0f} s", walls[name], None, note)


def warm_up() -> None:
    """Compile (or load from cache) every kernel signature used below."""
    for integ, quad, base in (("ida", "gauss", None), ("ida", "gauss", MMS_PAPER), ("scipy-bdf", "simpson", MMS_PAPER)):
        fem_study([2], base=base, quadrature=quad, integrator=integ, rtol=1e-6, atol=1e-6)
        orbit_run(2, 10.0, integ, quad, paper=base is not None)
    for linsolver in ida_public.LINEAR_SOLVERS:  # the public path's own signatures (read-only arrays)
        with ida_path("public", linsolver):
            fem_study([2], rtol=1e-6, atol=1e-6, **FAST)
            orbit_run(2, 10.0, "ida", "gauss")


def _node_run(ne: int, duration: float, every: int) -> tuple[float, int, float, float]:
    """One node run (logging on, max speed).

    Returns wall time (s), log size (bytes), time inside the log writer (s) and
    time inside the core's ``Simulation.advance`` (s): node wall minus that is
    the node's overhead measured within one run, which contention from other
    processes shifts less than a comparison of two separate runs.
    """
    import tempfile

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from edt_ros.node import EDTSimNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    with tempfile.TemporaryDirectory() as tmp:
        node = EDTSimNode(context=ctx, parameter_overrides=[
            Parameter("discretization.num_elements", value=ne), Parameter("scenario.duration", value=duration),
            Parameter("sim.log_path", value=f"{tmp}/bench.mcap"), Parameter("sim.progress_every", value=0.0),
            Parameter("sim.publish_every", value=every)])
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        in_core = [0.0]
        advance = node.sim.advance

        def timed_advance(t):  # the instance attribute shadows the method for this run
            t0 = time.perf_counter()
            out = advance(t)
            in_core[0] += time.perf_counter() - t0
            return out

        node.sim.advance = timed_advance
        start = time.perf_counter()
        while not node.done:
            executor.spin_once(timeout_sec=0.0)
        node_wall = time.perf_counter() - start
        executor.shutdown()
        write_seconds = node.log.write_seconds
        node.close()
        size = Path(f"{tmp}/bench.mcap").stat().st_size
        node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return node_wall, size, write_seconds, in_core[0]


def node_overhead(quick: bool) -> None:
    """The ROS node (logging on, as fast as possible, 1 s steps) against the core alone, same steps."""
    try:
        import rclpy  # noqa: F401

        import edt_ros.node  # noqa: F401
    except ImportError as err:  # the core benchmarks do not need ROS
        print(f"(node benchmark skipped: {err})")
        return
    import os

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    duration = 300.0 if quick else 1800.0
    repeat = 1 if quick else 3  # the fastest of 3 node runs and of 3 core runs: on a shared machine one run is noise
    for ne, every in ((2, 1), (10, 1), (32, 1), (32, 2), (32, 4)):  # the first run only loads compiled code
        runs = [_node_run(ne, duration, every) for _ in range(1 if ne == 2 else repeat)]
        node_wall, size, write_seconds, in_core = min(runs)
        core_wall = min(_core_run(ne, duration) for _ in range(1 if ne == 2 else repeat))
        if ne == 2:
            continue
        in_run = sorted((wall - core) / wall for wall, _, _, core in runs)[len(runs) // 2]
        row(f"node, logging on, max speed, outputs every {every} s", f"N_e={ne}, {duration:.0f} s", node_wall, None,
            f"real-time factor {duration / node_wall:.0f}x, log {size / 1e6:.1f} MB; outside the core "
            f"{in_run:.0%} of the run (median)")
        row("core alone, same 1 s steps", f"N_e={ne}, {duration:.0f} s", core_wall, node_wall / core_wall,
            f"node overhead {(node_wall - core_wall) / node_wall:.0%} of node wall time")
        if (ne, every) == (32, 1):
            library_share(ne, duration, node_wall, write_seconds)


def _core_run(ne: int, duration: float) -> float:
    """Wall time (s) of the core alone advancing by the node's 1 s steps."""
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": ne}, scenario={"duration": duration}))
    start = time.perf_counter()
    for k in range(1, int(duration) + 1):
        sim.advance(float(k))
    return time.perf_counter() - start


def library_share(ne: int, duration: float, node_wall: float, write_seconds: float) -> None:
    """The node's hand-written pieces against the libraries, as shares of its wall time (same run, same samples).

    Serializing each sample with rclpy/rosbags instead of edt_ros/cdr.py (measured
    on one sample), and logging with mcap.writer.Writer instead of
    edt_ros/mcap_writer.py (the same node run again with the other writer; the
    time inside the writer as a share of that run's wall time).
    """
    from serialization import per_sample_us

    import edt_ros.mcap_log

    samples = int(duration) + 1
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": ne}))
    sim.advance(60.0)
    s = np.linspace(0.0, sim.model.L, ne + 1)
    cost = per_sample_us(sim.model, s, sim.y)
    extra = (cost["libraries"] - cost["in_place"]) * 1e-6 * samples
    row("one sample serialized in place (edt_ros/cdr.py)", "10 messages", cost["in_place"] * 1e-6)
    row("the same by rclpy + rosbags serializers", "10 messages", cost["libraries"] * 1e-6,
        cost["libraries"] / cost["in_place"],
        f"would add {extra:.2f} s = {extra / node_wall:.0%} of the node's wall time")
    edt_ros.mcap_log.DEFAULT_WRITER = "mcap"
    try:
        mcap_wall, _, mcap_seconds, _ = min(_node_run(ne, duration, 1) for _ in range(3))
    finally:
        edt_ros.mcap_log.DEFAULT_WRITER = "chunked"
    row("time in the log writer, ChunkedWriter", f"N_e={ne}, {duration:.0f} s", write_seconds, None,
        f"{write_seconds / node_wall:.0%} of the node's wall time")
    row("time in the log writer, mcap.writer.Writer", f"N_e={ne}, {duration:.0f} s", mcap_seconds,
        mcap_seconds / write_seconds, f"{mcap_seconds / mcap_wall:.0%} of that node run's wall time "
        f"({mcap_wall:.3f} s)")


def _core_commanded(ne: int, steps: int) -> float:
    """Real-time factor of the core alone on 1 s steps with a new current at every step (what commands cost)."""
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": ne}, scenario={"duration": 0.0}))
    sim.advance(5.0)  # loads the compiled code
    start = time.perf_counter()
    for k in range(steps):
        sim.set_current(0.5 + 0.001 * (k % 500))
        sim.advance(6.0 + k)
    return steps / (time.perf_counter() - start)


def node_load(quick: bool) -> None:
    """The node at a real-time factor of 100 under a 100 Hz controller, alone and with two subscribers."""
    try:
        import rclpy  # noqa: F401
    except ImportError as err:
        print(f"(node load benchmark skipped: {err})")
        return
    from load import load_run

    ne = SimulationConfig().discretization.num_elements
    rtf, rate, seconds = 100.0, 100.0, 15.0 if quick else 30.0
    core = _core_commanded(ne, 300)
    row("core alone, 1 s steps, a new current every step", f"N_e={ne}", 1.0 / core, None,
        f"real-time factor {core:.0f}x (what the node could reach at most with commands every step)")
    load_avg = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    for subscribers in (0, 2):
        r = load_run(subscribers=subscribers, seconds=seconds, rtf=rtf, rate_hz=rate)
        who = "controller only" if subscribers == 0 else f"{subscribers} subscribers + controller"
        worst = "—" if r["worst_1s"] is None else f"{r['worst_1s']:.0f}x"
        row(f"node under load, {who}", f"N_e={ne}, factor {rtf:.0f}", r["seconds"], r["factor"] / rtf,
            f"achieved {r['factor']:.1f}x of {rtf:.0f}x (worst second {worst}; node's own: last 10 s "
            f"{r['windowed']:.1f}x, since start {r['since_start']:.1f}x); commands {r['received']}/{r['sent']} "
            f"= {r['intake']:.1%} at {rate:.0f} Hz, dropped {r['dropped']}, lost {r['lost']}; "
            f"node CPU {r['node_cpu']:.0%} of a core; load average {load_avg:.1f}")
        ROWS[-1]["load"] = r


def sweep_cost(quick: bool) -> None:
    """edt-sweep's overhead per run against the bare core run, and runs per hour at 1 and 2 workers."""
    from sweep import measure

    r = measure(repeats=3 if quick else 5, campaign_repeats=4 if quick else 10)
    row("bare core run, one orbit (Simulation.run)", "N_e=10", r["bare_s"], None, "median, in-process")
    row("  the same run through edt_sweep.run.execute", "N_e=10", r["execute_s"], r["execute_s"] / r["bare_s"],
        f"overhead {r['execute_overhead']:+.1%} (program loop, figures of merit, row)")
    row("  the same run as a campaign task, 1 warm worker", "N_e=10", r["wall_per_run_s"],
        r["wall_per_run_s"] / r["bare_s"], f"overhead {r['campaign_overhead']:+.1%} of the bare run here, "
        f"{r['campaign_overhead_in_worker']:+.1%} of it in the worker ({r['bare_in_worker_s']:.3f} s) (Dask, "
        f"transfer, figures, Parquet); worker wall {r['worker_wall_s']:.3f} s, core {r['worker_core_s']:.3f} s")
    for s in r["scaling"]:
        row(f"length_current.yaml, {s['workers']} worker{'s' if s['workers'] > 1 else ''}", f"{s['runs']} runs",
            s["total_s"], None, f"{s['runs_per_hour']:.0f} runs/h with the cluster's start ({s['cluster_up_s']:.1f} s); "
            f"{s['runs_per_hour_steady']:.0f} runs/h after it")
    ROWS[-1]["sweep"] = r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and shorter runs")
    ap.add_argument("--load", action="store_true", help="only the node under load (node_load)")
    ap.add_argument("--mission", action="store_true", help="only the mission profile's cost (mission_cost)")
    ap.add_argument("--sweep", action="store_true", help="only the campaign machinery's cost (sweep_cost)")
    ap.add_argument("--out", default=None, help="results file (default benchmarks/results.json, "
                                                "with --load benchmarks/results_load.json)")
    ap.add_argument("--nice", type=int, default=0,
                    help="change this process's niceness (and its children's) first; negative (root only) makes "
                         "other jobs on a shared machine yield to the benchmark")
    args = ap.parse_args()
    if args.nice:
        try:
            os.nice(args.nice)
        except PermissionError:
            ap.error(f"--nice {args.nice}: not permitted (a negative niceness needs root)")
    quick = args.quick
    only = "load" if args.load else "mission" if args.mission else "sweep" if args.sweep else ""
    out = args.out or str(Path(__file__).with_name(f"results_{only}.json" if only else "results.json"))

    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}, niceness {os.nice(0)}")
    if only:
        print(f"| {'what':<50} | {'size':<16} | {'time':>13} | {'ratio':>9} | note")
        print("|---|---|---|---|---|")
        if args.load:
            node_load(quick)
        elif args.sweep:
            sweep_cost(quick)
        else:
            mission_cost(quick)
        Path(out).write_text(json.dumps({"rows": ROWS, "quick": quick, "python": platform.python_version()}, indent=2))
        print(f"wrote {out}")
        return 0
    warm_up()
    print(f"| {'what':<50} | {'size':<16} | {'time':>13} | {'ratio':>9} | note")
    print("|---|---|---|---|---|")

    # 1. right-hand-side (residual) cost vs N_e, both quadratures
    sizes = [2, 8, 32, 128] if quick else [2, 4, 8, 16, 32, 64, 128]
    for forcing in (False, True):
        label = "MMS" if forcing else "physical"
        for ne in sizes:
            g = residual_cost(ne, "gauss", forcing, 300)
            s = residual_cost(ne, "simpson", forcing, 100)
            row(f"residual, {label}, gauss-5", f"N_e={ne}", g)
            row(f"residual, {label}, simpson-101", f"N_e={ne}", s, s / g, "simpson / gauss")

    # 2. the FEM MMS study at rtol = atol = 1e-12, both configurations
    elements = [2, 4, 8] if quick else [2, 4, 8, 16, 32]
    size = f"N_e={elements[0]}..{elements[-1]}"
    repeats = 3  # best of three for both: the fast study is short enough for scheduling noise to matter
    ref = min((fem_study(elements, base=MMS_PAPER, **REFERENCE) for _ in range(repeats)),
              key=lambda r: r["settings"]["wall_s"])
    fast = min((fem_study(elements, **FAST) for _ in range(repeats)), key=lambda r: r["settings"]["wall_s"])
    jobs = min(os.cpu_count() or 1, len(elements))
    threaded = min((fem_study(elements, jobs=jobs, **FAST) for _ in range(repeats)),
                   key=lambda r: r["settings"]["wall_s"])
    fast_paper = min((fem_study(elements, base=MMS_PAPER, **FAST) for _ in range(repeats)),
                     key=lambda r: r["settings"]["wall_s"])
    with ida_path("public"):
        public = min((fem_study(elements, **FAST) for _ in range(repeats)), key=lambda r: r["settings"]["wall_s"])
    row("FEM MMS study (reference: paper model, simpson-101, scipy BDF)", size, ref["settings"]["wall_s"], None,
        f"best of {repeats}, setup and scoring included")
    row("FEM MMS study (fast: gauss-5, IDA + structured LU)", size, fast["settings"]["wall_s"],
        ref["settings"]["wall_s"] / fast["settings"]["wall_s"], f"reference / fast, best of {repeats}")
    row(f"FEM MMS study (fast, levels in {jobs} threads)", size, threaded["settings"]["wall_s"],
        ref["settings"]["wall_s"] / threaded["settings"]["wall_s"],
        f"reference (serial) / fast in {jobs} threads, best of {repeats}; same numbers as serial: "
        f"{all(threaded[c]['error'] == fast[c]['error'] for c in 'uvw')}")
    row("FEM MMS study (fast solver, paper coupling)", size, fast_paper["settings"]["wall_s"],
        fast["settings"]["wall_s"] / fast_paper["settings"]["wall_s"], "consistent / paper coupling, same solver")
    slower = public["settings"]["wall_s"] / fast["settings"]["wall_s"]
    row(f"FEM MMS study (fast, IDA public path: {ida_public.DEFAULT_LINEAR_SOLVER})", size, public["settings"]["wall_s"],
        ref["settings"]["wall_s"] / public["settings"]["wall_s"],
        f"reference / public, best of {repeats}; public / direct {slower:.2f}")
    agree = max(abs(public[c]["error"][k] / fast[c]["error"][k] - 1) for c in "uvw" for k in range(len(elements)))
    row("  MMS errors, public vs direct path", size, None, None, f"largest relative difference {agree:.1e}")
    for k, ne in enumerate(elements):
        wr, wf = ref["work"][k], fast["work"][k]
        row("  MMS level, reference", f"N_e={ne}", wr["wall_s"], None,
            f"{wr['nsteps']} steps, {wr['nfev']} f-evals, {wr['njev']} jac")
        row("  MMS level, fast", f"N_e={ne}", wf["wall_s"], wr["wall_s"] / wf["wall_s"],
            f"{wf['nsteps']} steps, {wf['nfev']} f-evals, {wf['njev']} jac")
    for c in "uvw":
        e_r, e_f = ref[c]["error"][-1], fast[c]["error"][-1]
        row(f"  MMS {c} error at finest level (ref / fast)", f"N_e={elements[-1]}", None, e_r / e_f,
            f"fast {e_f:.4e} m, ref {e_r:.4e} m, order fast {fast[c]['order'][-1]:.3f} ref {ref[c]['order'][-1]:.3f}")

    # 3. one orbit of the default scenario (i = 1 A, rtol 1e-8), fast configuration, both couplings
    period = 5553.6
    duration = 600.0 if quick else period
    for ne in (10, 32):
        wall, work = orbit_run(ne, duration, "ida", "gauss")
        wall_p, work_p = orbit_run(ne, duration, "ida", "gauss", paper=True)
        row("default scenario, fast", f"N_e={ne}, {duration:.0f} s", wall, None,
            f"real-time factor {duration / wall:.0f}x, {work['nsteps']} steps, "
            f"{1e3 * wall / duration:.3f} ms per simulated s")
        row("same run, paper coupling and frame", f"N_e={ne}, {duration:.0f} s", wall_p, wall / wall_p,
            f"consistent / paper; {work_p['nsteps']} steps, {1e3 * wall_p / duration:.3f} ms per simulated s")
    # the same orbit on IDA's public path (what runs where the direct path's guard fails), same run
    for ne in (10, 32):
        wall, work = best_orbit_run(2, ne, duration, "ida", "gauss")
        with ida_path("public", "gmres"):
            wall_g, work_g = best_orbit_run(2, ne, duration, "ida", "gauss")
        with ida_path("public", "sparse"):
            wall_s, work_s = best_orbit_run(2, ne, duration, "ida", "gauss")
        row("default scenario, fast, direct path", f"N_e={ne}, {duration:.0f} s", wall, None,
            f"best of 2, {work['nsteps']} steps, {work['nfev']} f-evals")
        row("same run, public path: GMRES + structured LU (default)", f"N_e={ne}, {duration:.0f} s", wall_g,
            wall_g / wall,
            f"public / direct; {work_g['nsteps']} steps, {work_g['nfev']} f-evals")
        row("same run, public path: SuperLU_MT on the coloured J", f"N_e={ne}, {duration:.0f} s", wall_s,
            wall_s / wall, f"public / direct; {work_s['nsteps']} steps, {work_s['nfev']} f-evals")
    # reference on the same problem (shorter window: it is slow), both sides the paper's model
    ref_dur = 300.0 if quick else 1200.0
    for ne in (10, 32):
        wr, work_r = orbit_run(ne, ref_dur, "scipy-bdf", "simpson", paper=True)
        wf, work_f = orbit_run(ne, ref_dur, "ida", "gauss", paper=True)
        row("default scenario, paper model, reference", f"N_e={ne}, {ref_dur:.0f} s", wr, None,
            f"real-time factor {ref_dur / wr:.1f}x, {work_r['nsteps']} steps")
        row("default scenario, paper model, fast", f"N_e={ne}, {ref_dur:.0f} s", wf, wr / wf,
            f"real-time factor {ref_dur / wf:.0f}x, {work_f['nsteps']} steps")

    # 4. cost per simulated second vs N_e (fast), growth exponent 16 -> 128
    span = 300.0 if quick else 1200.0
    costs = {}
    for ne in (16, 32, 64, 128):
        wall, work = orbit_run(ne, span, "ida", "gauss")
        costs[ne] = wall / span
        row("cost per simulated second, fast", f"N_e={ne}", costs[ne], None, f"{work['nsteps']} steps")
    slope = math.log(costs[128] / costs[16]) / math.log(8.0)
    row("growth exponent of cost, 16 -> 128 elements", "p in N_e^p", None, None, f"p = {slope:.2f}")

    mission_cost(quick)
    node_overhead(quick)
    node_load(quick)

    Path(out).write_text(json.dumps({"rows": ROWS, "quick": quick, "python": platform.python_version()}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
