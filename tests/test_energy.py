"""Energy of the conservative system (i = 0, c = 0), and why it drifts (NOTES.md item 6).

With the paper's Keplerian rates of F_O (eqs. 5-6) the total energy drifts by
an amount that does not shrink with the integration tolerance or the mesh:
the osculating frame also turns at ``r a_D2 / h`` about o3 and its rate
gains ``a_D1 / r``, which eqs. (5)-(6) drop. Adding those terms
(``model.orbital_frame = "osculating"``) removes most of the drift; what is
left falls with mesh refinement (the tip force on B is the pointwise T(L),
not the Galerkin-consistent one, so the semi-discrete system is conservative
only in the limit).
"""

import numpy as np
import pytest

from edt_dynamics.diagnostics import total_energy
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation


def energy_drift(frame: str, tol: float, duration: float, elements: int = 4) -> tuple[float, float]:
    cfg = SimulationConfig().replace(
        discretization={"num_elements": elements}, scenario={"current": 0.0}, tether={"damping": 0.0},
        integrator={"rtol": tol, "atol": tol}, model={"orbital_frame": frame},
    )
    sim = Simulation(cfg)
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


@pytest.mark.slow
def test_one_orbit_energy_drift_report():
    for frame in ("paper", "osculating"):
        drift, scale = energy_drift(frame, 1e-10, 5553.6, elements=8)
        print(f"{frame}: max |dE| over one orbit = {drift:.3e} J ({drift / scale:.2e} relative)")
        assert drift < 1e-7 * scale
