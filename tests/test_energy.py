"""Energy of the conservative system (i = 0, c = 0), and why it drifts.

Two sources, both in the equations, not the integrator:

- With the paper's Keplerian rates of F_O (eqs. 5-6) the orbital frame misses
  the rotation ``r a_D2 / h`` about o3 and the rate term ``a_D1 / r`` (NOTES.md
  item 6). ``model.orbital_frame = "osculating"`` adds them and removes most of
  the drift over the first 600 s.
- The discrete system does not conserve linear momentum exactly: the end
  forces on A and B are the pointwise tensions T(0, t), T(L, t), not the
  Galerkin-consistent reactions of the constrained end coordinates. The
  defect (1e-4 to 1e-2 N, falling with the mesh) does work at the orbital
  speed, 7.7 km/s: dE/dt = defect . v_A. Over a full orbit this is the drift
  of hundreds of J that remains with either kinematics.
"""

import numpy as np
import pytest

from edt_dynamics.diagnostics import energy_rate, momentum_defect, total_energy
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation


def conservative(frame: str, tol: float, elements: int) -> SimulationConfig:
    return SimulationConfig().replace(
        discretization={"num_elements": elements}, scenario={"current": 0.0}, tether={"damping": 0.0},
        integrator={"rtol": tol, "atol": tol}, model={"orbital_frame": frame},
    )


def energy_drift(frame: str, tol: float, duration: float, elements: int = 4) -> tuple[float, float]:
    sim = Simulation(conservative(frame, tol, elements))
    traj = sim.run(duration, duration / 10)
    E = np.array([total_energy(sim.model, y)["total"] for y in traj.y])
    return float(np.abs(E - E[0]).max()), float(abs(E[0]))


def test_energy_parts_are_consistent_at_start():
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 4}))
    parts = total_energy(sim.model, sim.y)
    assert parts["elastic"] > 0 and parts["kinetic_tether"] > 0
    assert parts["total"] == pytest.approx(sum(v for k, v in parts.items() if k != "total"))
    # vis-viva for A alone: kinetic + point-mass potential = -mu m / (2 a) (Vallado eq. 1-31)
    cfg = sim.config
    mu, a, m = cfg.environment.mu, cfg.orbit.semi_major_axis, cfg.body_a.mass
    assert parts["kinetic_A"] - mu * m / np.linalg.norm(
        __import__("edt_dynamics.orbit", fromlist=["x"]).position_velocity_N(sim.y[:6], mu)[0]
    ) == pytest.approx(-mu * m / (2 * a), rel=1e-12)


def test_paper_kinematics_drift_is_a_model_property_and_osculating_rates_remove_it():
    paper_loose, scale = energy_drift("paper", 1e-9, 600.0, elements=8)
    paper_tight, _ = energy_drift("paper", 1e-11, 600.0, elements=8)
    osculating, _ = energy_drift("osculating", 1e-11, 600.0, elements=8)
    # the drift does not follow the tolerance: it is in the equations, not the integrator
    assert paper_tight == pytest.approx(paper_loose, rel=0.05)
    assert paper_tight > 1e-12 * scale
    # with the disturbance terms of NOTES.md item 6 most of it goes
    assert osculating < paper_tight / 20


def test_remaining_drift_is_discretisation_error():
    """What is left with osculating rates falls as the mesh is refined."""
    coarse, _ = energy_drift("osculating", 1e-10, 300.0, elements=4)
    fine, _ = energy_drift("osculating", 1e-10, 300.0, elements=8)
    assert fine < coarse / 3


def test_energy_rate_is_the_work_of_the_momentum_defect():
    """dE/dt of the semi-discrete system equals defect . v_A wherever the drift is well above rounding."""
    sim = Simulation(conservative("osculating", 1e-9, 4))
    rates, powers = [], []
    for t in np.arange(100.0, 1501.0, 100.0):
        y = sim.advance(float(t))
        rates.append(energy_rate(sim.model, float(t), y))
        powers.append(momentum_defect(sim.model, float(t), y)["power"])
    rates, powers = np.array(rates), np.array(powers)
    clear = np.abs(rates) > 0.05  # W; energy_rate resolves ~2e-3 W
    assert clear.sum() >= 5
    # the rest is the defect's work at the tether's speed relative to A (~20 m/s, against 7.7 km/s)
    np.testing.assert_allclose(powers[clear], rates[clear], rtol=0.1)
    assert np.sum(np.abs(powers[clear] - rates[clear])) < 0.05 * np.sum(np.abs(rates[clear]))


def test_momentum_defect_falls_with_the_mesh():
    defects = []
    for elements in (4, 8, 16, 32):
        sim = Simulation(conservative("osculating", 1e-9, elements))
        defects.append(np.linalg.norm(momentum_defect(sim.model, 50.0, sim.advance(50.0))["defect"]))
    assert defects[0] > 1e-3  # N: large enough to matter at 7.7 km/s (W)
    assert defects[-1] < defects[0] / 30
    assert all(b < a for a, b in zip(defects, defects[1:], strict=False))


@pytest.mark.slow
def test_one_orbit_energy_drift_report():
    for frame in ("paper", "osculating"):
        drift, scale = energy_drift(frame, 1e-10, 5553.6, elements=8)
        print(f"{frame}: max |dE| over one orbit = {drift:.3e} J ({drift / scale:.2e} relative)")
        assert drift < 1e-7 * scale
