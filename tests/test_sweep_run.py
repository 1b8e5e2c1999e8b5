"""One campaign run in-process (edt_sweep.run.execute): its figures against the core run directly, its programs
against the same commands given by hand, its failures recorded, never raised."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from edt_dynamics import state as S
from edt_dynamics.control import DampingLaw
from edt_dynamics.diagnostics import snapshot
from edt_dynamics.initial import initial_state
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation
from edt_sweep.run import execute
from edt_sweep.spec import spec_from_dict

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"discretization.num_elements": 2}
DURATION = 300.0


def campaign(**doc):
    doc.setdefault("set", SMALL)
    doc.setdefault("run", {"duration": DURATION, "output_interval": 10.0})
    return spec_from_dict(doc, ROOT / "config")


def direct(cfg: SimulationConfig, commands=()):
    """The core on its own: sample every 10 s, apply (t, i) commands by hand."""
    sim = Simulation(cfg)
    pending = sorted(commands)
    ys, currents = [], []
    for t in np.arange(0.0, DURATION + 1e-9, 10.0):
        y = sim.advance(t) if t > sim.t else sim.y
        ys.append(y.copy())
        currents.append(sim.current)
        while pending and pending[0][0] <= t:
            sim.set_current(pending.pop(0)[1])
    return sim, np.array(ys), np.array(currents)


def test_figures_are_those_of_the_core_run():
    spec = campaign(grid={"scenario.current": [1.5]})
    run = spec.run(0)
    row = execute(run)
    assert row["status"] == "ok" and row["error"] == "" and row["scenario.current"] == 1.5
    sim, Y, _ = direct(run.config())
    assert row["t_end_s"] == DURATION
    assert row["alpha_max_abs_deg"] == math.degrees(np.abs(Y[:, 20]).max())  # the same integration, bit for bit
    assert row["beta_max_abs_deg"] == math.degrees(np.abs(Y[:, 21]).max())
    el = sim.model.orbit_elements(Y)
    assert row["da_total_m"] == pytest.approx(el[-1, 0] - el[0, 0], rel=1e-12)
    assert math.isnan(row["da_per_orbit_mean_m"]) and row["da_per_orbit_m"] == []  # shorter than an orbit
    s = np.linspace(0.0, 2e4, 5)  # nodes and element midpoints of N_e = 2
    snaps = [snapshot(sim.model, y, s) for y in Y]
    tension = np.array([sn.tension for sn in snaps])
    assert row["tension_min_N"] == pytest.approx(tension.min(), rel=1e-10)
    assert row["tension_max_N"] == pytest.approx(tension.max(), rel=1e-10)
    deflection = max(np.hypot(sn.displacement[0], sn.displacement[1]).max() for sn in snaps)
    assert row["transverse_max_m"] == pytest.approx(deflection, rel=1e-10)
    rates = np.linalg.norm(Y[:, S.OMEGA_A], axis=1).max(), np.linalg.norm(Y[:, S.OMEGA_B], axis=1).max()
    assert row["body_rate_max_rad_s"] == pytest.approx(max(rates), rel=1e-12)
    assert row["current_mean_A"] == pytest.approx(1.5) and row["commands"] == 1
    assert row["health"] == sim.health.summary()["level"]
    slack = tension.min(axis=1)[1:] <= 0.0  # N_e = 2 at 1.5 A: slack in the start-up transient
    assert slack.any() and row["slack_time_s"] == pytest.approx(10.0 * slack.sum())
    assert row["nsteps"] == sim.integrator.work.nsteps and row["nfev"] > row["nsteps"] > 0
    assert 0 < row["core_s"] <= row["wall_s"]


def test_per_orbit_decay_at_whole_orbits():
    spec = spec_from_dict({"set": SMALL, "run": {"orbits": 2, "output_interval": 50.0}}, ROOT / "config")
    row = execute(spec.run(0))
    period = spec.duration / 2
    sim = Simulation(spec.run(0).config())
    a = [sim.model.orbit_elements(sim.advance(t))[0] for t in (period, 2 * period)]
    a0 = sim.model.orbit_elements(initial_state(sim.model))[0]
    assert row["da_per_orbit_m"] == pytest.approx([a[0] - a0, a[1] - a[0]], rel=1e-9)
    assert row["da_per_orbit_mean_m"] == pytest.approx((a[1] - a0) / 2, rel=1e-9) and row["da_per_orbit_mean_m"] < 0


def test_schedule_program_is_the_same_as_commands_by_hand():
    steps = [[0.0, 0.5], [100.0, 1.5], [200.0, 0.0]]
    run = campaign(program={"kind": "schedule", "steps": steps}).run(0)
    row = execute(run)
    _, Y, currents = direct(run.config(), [tuple(s) for s in steps])
    assert row["alpha_max_abs_deg"] == math.degrees(np.abs(Y[:, 20]).max())
    assert row["current_mean_A"] == pytest.approx((0.5 + 1.5 + 0.0) / 3)
    assert row["commands"] == 3 and row["nrestarts"] == 1 + 3  # the start, then each change


def test_damping_program_is_the_law_in_closed_loop():
    law = {"k_alpha": 4000.0, "k_beta": 1000.0, "filter_tau": 50.0, "period": 20.0}
    run = campaign(program={"kind": "damping", **law}).run(0)
    row = execute(run)
    cfg = run.config()
    sim = Simulation(cfg)
    ref = DampingLaw(nominal=cfg.scenario.current, k_alpha=4000.0, k_beta=1000.0, filter_tau=50.0)
    alpha, commands = [], []
    for t in np.arange(0.0, DURATION + 1e-9, 10.0):
        y = sim.advance(t) if t > sim.t else sim.y
        alpha.append(abs(y[20]))
        if t < DURATION and t % 20.0 == 0.0:
            el = sim.model.orbit_elements(y)
            commands.append(ref.update(t, y[22], y[23], el[4] + el[5]))
            sim.set_current(commands[-1])
    assert row["commands"] == len(commands) == 15
    assert np.ptp(commands) > 0.01  # the law acts
    assert row["alpha_max_abs_deg"] == math.degrees(max(alpha))


def test_command_noise_is_reproducible_per_run():
    spec = campaign(program={"kind": "constant", "noise_std": 0.3, "period": 30.0},
                    random={"samples": 2, "axes": {"tether.damping": {"uniform": [0.05, 0.07]}}})
    first, again, other = execute(spec.run(0)), execute(spec.run(0)), execute(spec.run(1))
    assert first["commands"] == 10 and first["current_mean_A"] != pytest.approx(1.0, abs=1e-6)
    for key in ("alpha_max_abs_deg", "tension_min_N", "current_mean_A", "nsteps"):
        assert first[key] == again[key]
    assert first["current_mean_A"] != other["current_mean_A"]


def test_initial_libration_from_the_scenario():
    cfg = SimulationConfig().replace(scenario={"initial_alpha_deg": 3.0, "initial_beta_deg": -2.0,
                                               "initial_alpha_rate": 1e-4})
    y = Simulation(cfg.replace(discretization={"num_elements": 2})).y
    assert tuple(y[S.LIBRATION_STATE]) == (math.radians(3.0), math.radians(-2.0), 1e-4, 0.0)
    row = execute(campaign(grid={"scenario.initial_alpha_deg": [3.0]}).run(0))
    assert row["alpha_max_abs_deg"] >= 3.0


def test_a_bad_combination_is_an_invalid_row():
    spec = campaign(set={**SMALL, "model.orbit_state": "cartesian"},
                    grid={"model.orbit_state": ["classical"], "orbit.eccentricity": [0.0]})
    row = execute(spec.run(0))
    assert row["status"] == "invalid" and row["error"].startswith("orbit.eccentricity")
    assert math.isnan(row["t_end_s"]) and row["model.orbit_state"] == "classical"


def test_a_physics_stop_is_a_failed_row_with_the_samples_reached():
    """health.policy: stop with a tension limit the run passes: PhysicsError, recorded, not raised."""
    spec = campaign(set={**SMALL, "health.policy": "stop", "health.tension_error": 5.0, "scenario.current": 2.0},
                    run={"duration": 3000.0, "output_interval": 10.0})
    row = execute(spec.run(0))
    assert row["status"] == "failed" and "left physics" in row["error"] and "tension" in row["error"]
    assert 0 < row["t_end_s"] < 3000.0 and row["health"] == "error" and "tension_error" in row["health_first"]


def test_trajectories_are_the_samples(tmp_path):
    import zarr

    from edt_sweep.trajectories import create_store

    store = create_store(tmp_path)
    spec = campaign(trajectories=True)
    row = execute(spec.run(0, store))
    assert row["status"] == "ok"
    group = zarr.open_group(store, mode="r")["r00000"]
    _, Y, currents = direct(spec.run(0).config())
    assert np.array_equal(group["t"][:], np.arange(0.0, DURATION + 1e-9, 10.0))
    assert np.array_equal(group["y"][:], Y) and np.array_equal(group["current"][:], currents)
    assert group.attrs["names"][20] == "alpha"


def test_rerun_compares_every_figure_and_says_which_differ(tmp_path, capsys):
    """A campaign directory written without Dask (the store itself); rerun matches it, then a tampered row."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from edt_sweep.cli import main
    from edt_sweep.results import ResultStore

    spec = campaign(grid={"scenario.current": [0.5, 1.0]})
    store = ResultStore(tmp_path, spec)
    assert store.open(resume=False) == set()
    store.create()
    for run in spec.runs():
        store.add(execute(run))
    store.compact()
    assert main(["rerun", "r00001", "--out", str(tmp_path)]) == 0
    assert "every figure equals the recorded row" in capsys.readouterr().out
    (part,) = (tmp_path / "results").glob("part-*.parquet")
    table = pq.read_table(part)
    alpha = table.column("alpha_max_abs_deg").to_pylist()
    alpha[1] *= 1 + 1e-15
    pq.write_table(table.set_column(table.schema.get_field_index("alpha_max_abs_deg"), "alpha_max_abs_deg",
                                    pa.array(alpha)), part)
    assert main(["rerun", "r00001", "--out", str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert "DIFFERS" in captured.out and "1 figures differ from the recorded row: alpha_max_abs_deg" in captured.err


def test_missing_campaign_libraries_are_one_line(monkeypatch, capsys):
    import sys

    from edt_sweep.cli import main

    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["x.yaml", "--out", "y"]) == 2
    err = capsys.readouterr().err
    assert "needs dask[distributed], pyarrow, pandas and zarr" in err and "pip install 'edt-sim[sweep]'" in err
    assert err.count("\n") == 1
