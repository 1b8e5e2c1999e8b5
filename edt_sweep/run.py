"""One run of a campaign, in-process: build the simulation, drive its current program, return its table row.

:func:`execute` never raises for a run's own trouble: a configuration the
model rejects gives ``status: invalid``, an integration failure (or a
physics stop, ``health.policy: stop``) or any other error ``status: failed``,
each with the error's text and the figures of the samples reached. The same
function runs in a Dask worker, in ``edt-sweep rerun`` and in tests, so a row
is reproduced by calling it again with the same :class:`~edt_sweep.spec.RunSpec`.
"""

from __future__ import annotations

import math
import os
import socket
import time

import numpy as np

from edt_dynamics.integrate import IntegrationError
from edt_dynamics.orbit import orbital_period
from edt_dynamics.parameters import ParameterError
from edt_dynamics.simulation import Simulation

from .merit import FIGURES, Figures
from .spec import RunSpec

STATUSES = ("ok", "failed", "invalid")


def execute(run: RunSpec) -> dict:
    """Run ``run`` and return its row: identity, status, error, figures of merit, timings (see merit.FIGURES)."""
    start = time.perf_counter()
    row = {"run_id": run.run_id, "index": run.index, "status": "ok", "error": "",
           "worker": f"{socket.gethostname()}:{os.getpid()}", **run.values, **blank_figures()}
    try:
        cfg = run.config()
    except ParameterError as err:
        row.update(status="invalid", error=str(err), wall_s=time.perf_counter() - start, core_s=0.0)
        return row
    core = [0.0]  # s spent building and integrating, kept when the run fails part-way
    try:
        t0 = time.perf_counter()
        sim = Simulation(cfg)
        core[0] += time.perf_counter() - t0
        figures = Figures(sim.model, orbital_period(cfg.orbit.semi_major_axis, cfg.environment.mu))
        controller = run.program.controller(cfg.scenario.current, run.seed)
        try:
            _drive(sim, run, figures, controller, core)
        except Exception as err:  # noqa: BLE001 - any failure is the run's, recorded, never the campaign's
            row.update(status="failed", error=_describe(err))
        if run.trajectories and figures.t:  # the samples the figures were computed from
            from .trajectories import write_run
            write_run(run.trajectories, run.run_id, figures, sim.model)
        if figures.t:
            row.update(figures.result(sim.health.summary(), sim.integrator.work.as_dict(), controller.commands))
    except Exception as err:  # noqa: BLE001 - e.g. a model the build rejects
        row.update(status="failed", error=_describe(err))
    row.update(core_s=core[0], wall_s=time.perf_counter() - start)
    return row


def _drive(sim: Simulation, run: RunSpec, figures: Figures, controller, core: list) -> None:
    """Advance through the output, orbit-mark and command times; adds the time spent integrating to core[0] (s)."""
    n = max(1, int(round(run.duration / run.output_interval)))
    outputs = np.linspace(0.0, run.duration, n + 1)
    marks = figures.period * np.arange(0, math.floor(run.duration / figures.period * (1 + 1e-12)) + 1)
    commands = run.program.command_times(run.duration)
    output_set, mark_set, command_set = set(outputs.tolist()), set(marks.tolist()), set(commands.tolist())
    for t in np.unique(np.concatenate([outputs, marks, commands])).tolist():
        t0 = time.perf_counter()
        y = sim.advance(t) if t > sim.t else sim.y
        core[0] += time.perf_counter() - t0
        if t in output_set:
            figures.sample(t, y, sim.current)
        if t in mark_set:
            figures.orbit_mark(y)
        if t in command_set:
            current = controller.command(t, y, sim.model)
            t0 = time.perf_counter()
            sim.set_current(current)
            core[0] += time.perf_counter() - t0


def _describe(err: BaseException) -> str:
    kind = "integration failed" if isinstance(err, IntegrationError) else type(err).__name__
    return f"{kind}: {err}"


def blank_figures() -> dict:
    """Every figure of merit unset (NaN, 0, empty), for a run that never sampled."""
    blank = {"float64": math.nan, "int64": 0, "string": "", "list<float64>": []}
    return {name: blank[kind] for name, kind in FIGURES} | {"core_s": 0.0, "wall_s": 0.0}
