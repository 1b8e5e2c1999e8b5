"""The physics health checks (edt_dynamics.health): quiet on healthy runs, loud and early on diverging ones."""

import numpy as np
import pytest

from edt_dynamics.health import PhysicsError
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_dynamics.simulation import Simulation

ORBIT = 5553.6


def test_the_default_scenario_is_healthy_and_its_energy_balance_closes():
    """One orbit at N_e = 10, i = 1 A: E - E0 - W stays near 100 J against W ~ -7.6 MJ of the current's work."""
    sim = Simulation(SimulationConfig())
    sim.advance(ORBIT)
    summary = sim.health.summary()
    assert summary["level"] == "ok" and summary["first"] == {}
    assert summary["checks"] == int(ORBIT // sim.config.health.check_interval)
    last = sim.health.last.values
    assert last["work"] < -5e6  # J: the electrodynamic drag takes energy out
    assert abs(summary["extremes"]["energy_error"]) < 1e3
    assert 2.0 < summary["extremes"]["tension_min"] and summary["extremes"]["tension_max"] < 6.0


def test_the_balance_follows_a_change_of_current():
    """The work integral is closed at a current change, so the balance holds across it (0 -> 2 A -> 0.5 A)."""
    sim = Simulation(SimulationConfig().replace(scenario={"current": 0.0}))
    sim.advance(600.0)
    sim.set_current(2.0)
    sim.advance(1500.0)
    sim.set_current(0.5)
    sim.advance(2400.0)
    values = sim.health.last.values
    assert values["work"] < -1e6
    assert abs(values["energy_error"]) < 1e-4 * abs(values["work"])


def test_the_paper_coupling_divergence_is_caught_and_stopped():
    """The paper's pointwise coupling at N_e = 10 leaves physics in the third orbit (issue 10): with
    policy stop the run ends there with an IntegrationError naming the time and the cause."""
    cfg = SimulationConfig().replace(model={"end_coupling": "paper"}, health={"policy": "stop"})
    sim = Simulation(cfg)
    with pytest.raises(PhysicsError, match=r"left physics at t = \d+ s: .*(energy balance|slack)"):
        sim.advance(4 * ORBIT)
    assert 1.5 * ORBIT < sim.t < 2.5 * ORBIT
    first = sim.health.summary()["first"]
    assert "energy_warn" in first and first["energy_warn"] < first["energy_error"] <= sim.t


def test_thresholds_fire_warnings_with_their_values():
    cfg = SimulationConfig().replace(health={"body_rate_warn": 1e-4, "libration_warn_deg": 0.5})
    sim = Simulation(cfg)
    sim.advance(600.0)
    status = sim.health.last
    assert status.level == "warn"
    assert any(m.startswith("body rate") and "warn > 0.0001" in m for m in status.messages)
    assert any(m.startswith("libration") for m in status.messages)
    assert set(sim.health.first) == {"body_rate_warn", "libration_warn"}


def slack_release(model):
    """The default state with the tether 10 m short of its length: compressed, so slack everywhere at t = 0."""
    from edt_dynamics.initial import initial_state

    y = initial_state(model)
    L = model.L
    y[model.layout.q] = model.tether.fit(lambda s: np.stack([0 * s, 0 * s, -10.0 * s / L, 0 * s, 0 * s,
                                                              np.full(s.size, -10.0 / L)]))
    return y


def test_a_slack_release_is_reported_and_stays_physical():
    """A tether released 10 m slack (zero tension): reported slack at once (an error: > 50 %), then it snaps
    taut (snatch loads above 10 N), goes slack again and swings the bodies. Through all of it the energy
    balance holds to ~20 J (measured; no gain), against 1.7 MJ of the current's work in 600 s."""
    cfg = SimulationConfig().replace(health={"check_interval": 5.0})
    sim = Simulation(cfg, y0=slack_release)
    sim.advance(600.0)
    first, extremes = sim.health.first, sim.health.extremes
    assert first["slack_error"] == 5.0 and extremes["slack_fraction"] == 1.0 and sim.health.worst == "error"
    assert extremes["tension_max"] > 10.0 and extremes["tension_min"] == 0.0
    assert sim.health.last.values["work"] < -1e6
    assert abs(extremes["energy_error"]) < 100.0


@pytest.mark.slow
def test_a_current_pulse_that_tumbles_the_tether_is_reported_and_gains_no_energy():
    """10 A for 3000 s drives the libration past 60 deg; the tether flips over, goes slack, snatches
    (up to ~230 N) and spins the bodies (up to ~0.9 rad/s). Physics (the libration limit of a constant
    current), reported as such; the energy balance stays within 1e-6 of |E| (11 kJ measured) where the
    paper's coupling gained 3e8 J."""
    sim = Simulation(SimulationConfig().replace(scenario={"current": 10.0}))
    sim.advance(3000.0)
    sim.set_current(0.0)
    sim.advance(6000.0)
    first = sim.health.first
    assert first["libration_warn"] < 2000.0 and "slack_error" in first and "body_rate_warn" in first
    assert sim.health.extremes["energy_error_rel"] < 1e-6


def test_manufactured_runs_skip_the_energy_balance():
    from edt_dynamics.mms.manufactured import ManufacturedForcing, fem_solution
    from edt_dynamics.mms.study import mms_config

    cfg = mms_config(num_elements=2).replace(health={"check_interval": 1.0})
    solution = fem_solution(cfg)
    sim = Simulation(cfg, forcing=ManufacturedForcing(solution), y0=solution.initial_state)
    sim.advance(2 * np.pi)
    assert not sim.health.energy_checked and "energy_error" not in sim.health.last.values


def test_inconsistent_thresholds_are_refused_by_name():
    with pytest.raises(ParameterError, match="slack_warn = 0.8 exceeds slack_error = 0.5"):
        SimulationConfig().replace(health={"slack_warn": 0.8})
