"""Energy and momentum of the conservative system (i = 0, c = 0, field off or on).

With the consistent end coupling (the default, docs/model/end-coupling.md)
the discrete system conserves linear momentum to rounding and, with the
osculating frame rates, energy to the integrator's error. Two model
properties remain selectable and are checked here too:

- The paper's Keplerian rates of F_O (eqs. 5-6) miss the rotation
  ``r a_D2 / h`` about o3 and the rate term ``a_D1 / r``; the drift they cause
  does not follow the tolerance.
- The paper's pointwise coupling (``model.end_coupling: paper``) does not
  conserve linear momentum: the end forces on A and B are the pointwise
  tensions T(0, t), T(L, t). The defect (1e-4 to 1e-2 N, falling with the
  mesh) does work at the orbital speed: dE/dt = defect . v_A.
"""

import numpy as np
import pytest

from edt_dynamics.diagnostics import energy_rate, momentum_defect, total_energy
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation


def conservative(frame: str, tol: float, elements: int, coupling: str = "consistent") -> SimulationConfig:
    return SimulationConfig().replace(
        discretization={"num_elements": elements}, scenario={"current": 0.0}, tether={"damping": 0.0},
        integrator={"rtol": tol, "atol": tol}, model={"orbital_frame": frame, "end_coupling": coupling},
    )


def energy_drift(frame: str, tol: float, duration: float, elements: int = 4,
                 coupling: str = "consistent") -> tuple[float, float]:
    sim = Simulation(conservative(frame, tol, elements, coupling))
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
    assert paper_tight > 1e-12 * scale  # 0.59 J of 1.8e10 J measured
    # with the disturbance terms of the osculating frame it goes, to near the rounding of E
    assert osculating < paper_tight / 500


def test_consistent_coupling_conserves_energy_where_the_paper_coupling_drifts():
    """Osculating kinematics, N_e = 4, 600 s: the paper's pointwise coupling drifts by ~0.1 J; the
    consistent coupling stays within a few hundred ulps of E (~1.8e10 J, one ulp 4e-6 J)."""
    paper, _ = energy_drift("osculating", 1e-10, 600.0, elements=4, coupling="paper")
    consistent, scale = energy_drift("osculating", 1e-10, 600.0, elements=4)
    assert paper > 0.01
    assert consistent < 1e-3 and consistent < paper / 30
    assert consistent < 1e-13 * scale


def test_energy_rate_is_the_work_of_the_momentum_defect_of_the_paper_coupling():
    """dE/dt of the semi-discrete system equals defect . v_A wherever the drift is well above rounding."""
    sim = Simulation(conservative("osculating", 1e-9, 4, coupling="paper"))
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


def test_momentum_defect_of_the_paper_coupling_falls_with_the_mesh():
    defects = []
    for elements in (4, 8, 16, 32):
        sim = Simulation(conservative("osculating", 1e-9, elements, coupling="paper"))
        defects.append(np.linalg.norm(momentum_defect(sim.model, 50.0, sim.advance(50.0))["defect"]))
    assert defects[0] > 1e-3  # N: large enough to matter at 7.7 km/s (W)
    assert defects[-1] < defects[0] / 30
    assert all(b < a for a, b in zip(defects, defects[1:], strict=False))


@pytest.mark.parametrize("disc", [{"num_elements": 4}, {"num_elements": 9},
                                  {"method": "amm", "transverse_modes": 4, "longitudinal_modes": 3}])
@pytest.mark.parametrize("frame", ["paper", "osculating"])
def test_consistent_coupling_conserves_linear_momentum(disc, frame):
    """defect = dP/dt - F_gravity at rounding: P ~ 4.6e6 kg m/s differenced over 2e-3 s resolves ~1e-6 N
    (the paper's coupling: 6.5e-3 N at N_e = 4)."""
    cfg = conservative(frame, 1e-9, 4).replace(discretization=disc)
    sim = Simulation(cfg)
    for t in (0.0, 50.0, 300.0):
        y = sim.advance(t) if t > 0 else sim.y
        assert np.linalg.norm(momentum_defect(sim.model, t, y)["defect"]) < 3e-6


@pytest.mark.parametrize("frame", ["osculating", "paper"])
def test_a_tilted_tether_with_damping_never_gains_energy(frame):
    """The case that diverged with the paper coupling (i = 0, field off, default damping, alpha0 = 5 deg,
    N_e = 10): +31 kJ by 2,250 s, then alpha 84 deg and |omega_B| 2.4 rad/s. Over two orbits with the
    consistent coupling the libration stays at 5 deg and the bodies only swing on their attachments
    (~0.01 rad/s: a 5 deg pendulum of ~0.1 rad/s). With exact (osculating) frame rates E only falls, by the
    damping (-0.17 J measured); with the paper's Keplerian rates it oscillates by the frame's error
    (up to 765 J measured, +234 J at the end: a_D1 of the tilted tether is large), a bounded model error
    of eqs. (5)-(6), not a growth."""
    from edt_dynamics.initial import initial_state

    cfg = SimulationConfig().replace(discretization={"num_elements": 10}, scenario={"current": 0.0},
                                     environment={"magnetic_field": False}, model={"orbital_frame": frame})

    def tilted(model):
        y = initial_state(model)
        y[20] = np.radians(5.0)
        return y

    sim = Simulation(cfg, y0=tilted)
    traj = sim.run(2 * 5553.6, 250.0)
    E = np.array([total_energy(sim.model, y)["total"] for y in traj.y])
    if frame == "osculating":
        assert np.all(np.diff(E) < 0.1)  # J: no gain beyond the integrator's error (rtol 1e-8; 0.02 J measured)
        assert -1.0 < E[-1] - E[0] < 0.0
    else:
        assert np.abs(E - E[0]).max() < 2e3
    assert np.degrees(np.abs(traj.y[:, 20]).max()) < 5.5
    assert np.abs(traj.y[:, 10:13]).max() < 0.02 and np.abs(traj.y[:, 17:20]).max() < 0.02


@pytest.mark.slow
def test_one_orbit_energy_drift_report():
    """One orbit, N_e = 8, rtol 1e-10: the paper's Keplerian frame rates leave tens of joules (57 J measured);
    with the osculating rates the consistent coupling conserves E to ~1e-13 of it."""
    drifts = {}
    for frame in ("paper", "osculating"):
        drift, scale = energy_drift(frame, 1e-10, 5553.6, elements=8)
        print(f"{frame}: max |dE| over one orbit = {drift:.3e} J ({drift / scale:.2e} relative)")
        drifts[frame] = drift / scale
    assert drifts["paper"] < 1e-8
    assert drifts["osculating"] < 1e-12 and drifts["osculating"] < drifts["paper"] / 1000
