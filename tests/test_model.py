"""Structure and conservation checks of the full model (paper Sec. II)."""

import math

import numpy as np
import pytest

from edt_dynamics import state as S
from edt_dynamics.frames import quat_to_dcm
from edt_dynamics.model import EDTModel
from edt_dynamics.orbit import orbital_period
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation


def generic_state(model, seed=1):
    """A state away from every symmetry (all couplings active)."""
    from edt_dynamics.initial import initial_state

    rng = np.random.default_rng(seed)
    y = initial_state(model)
    y[model.layout.q] += 0.5 * rng.standard_normal(model.tether.n_q) * np.where(
        ["node" in k and ".d" in k for k in model.tether.labels], 1e-4, 1.0)
    y[model.layout.q_dot] += 1e-2 * rng.standard_normal(model.tether.n_q)
    y[S.LIBRATION_STATE] = [0.02, -0.03, 1e-4, -2e-4]
    y[S.OMEGA_A] += [1e-3, -2e-3, 5e-4]
    y[S.OMEGA_B] += [-1e-3, 1e-3, 2e-3]
    return y


#: the environment of config/mission.yaml: zonal gravity and the IGRF field at an epoch
MISSION_ENVIRONMENT = {"gravity": "zonal", "zonal_degree": 6, "field_degree": 13, "epoch": "2026-12-18T00:00:00Z"}


@pytest.fixture(scope="module", params=[("consistent", {}), ("paper", {}), ("consistent", MISSION_ENVIRONMENT),
                                        ("paper", MISSION_ENVIRONMENT)],
                ids=["consistent", "paper", "consistent-mission", "paper-mission"])
def model(request):
    coupling, environment = request.param
    return EDTModel(SimulationConfig().replace(discretization={"num_elements": 4},
                                               model={"end_coupling": coupling}, environment=environment))


def test_residual_vanishes_on_the_explicit_derivative(model):
    y = generic_state(model)
    yp = model.rhs(0.0, y)
    res = np.zeros_like(y)
    model.residual(0.0, y, yp, res)
    scale = np.abs(model.tether.mass_times(yp[model.layout.q_dot])).max()
    assert np.abs(res).max() < 1e-12 * scale


def test_jacobian_sparsity_covers_every_numerical_dependence(model):
    """Each column perturbation of y and y' changes only rows inside the declared pattern."""
    y = generic_state(model, seed=2)
    yp = model.rhs(0.3, y)
    N = y.size
    pattern = model.jacobian_sparsity().toarray() != 0
    r0 = np.zeros(N)
    model.residual(0.3, y, yp, r0)
    missing = []
    for j in range(N):
        for which in (0, 1):
            y2, yp2 = y.copy(), yp.copy()
            (y2 if which == 0 else yp2)[j] += 1e-6 * max(1.0, abs((y, yp)[which][j]))
            r1 = np.zeros(N)
            model.residual(0.3, y2, yp2, r1)
            changed = np.abs(r1 - r0) > 1e-12 * (1.0 + np.abs(r0))
            missing += [(i, j) for i in np.nonzero(changed & ~pattern[:, j])[0]]
    assert missing == []


@pytest.mark.parametrize("coupling", ["consistent", "paper"])
def test_jacobian_sparsity_is_sparse(coupling):
    """Dense only in the border (globals, the first element's coordinates with the consistent coupling)."""
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 16},
                                                model={"end_coupling": coupling}))
    N = model.layout.size
    assert model.jacobian_sparsity().nnz < 0.25 * N * N


def test_kepler_orbit_without_tether_force():
    """Tether force off: a, e, I, Omega, omega constant and nu follows Kepler's equation."""
    cfg = SimulationConfig().replace(
        discretization={"num_elements": 2}, model={"tether_force_on_orbit": False},
        orbit={"eccentricity": 0.02, "arg_periapsis_deg": 30.0, "raan_deg": 40.0},
        integrator={"rtol": 1e-11, "atol": 1e-11},
    )
    sim = Simulation(cfg)
    y0 = sim.y.copy()
    T = orbital_period(cfg.orbit.semi_major_axis, cfg.environment.mu)
    y1 = sim.advance(0.25 * T)
    np.testing.assert_allclose(y1[[0, 1, 2, 3, 4]], y0[[0, 1, 2, 3, 4]], rtol=1e-13, atol=1e-12)
    e = cfg.orbit.eccentricity
    # mean anomaly from nu (Vallado, Fundamentals of Astrodynamics, eqs. 2-9 and 2-4)
    E = 2 * math.atan(math.sqrt((1 - e) / (1 + e)) * math.tan(y1[5] / 2))
    M = E - e * math.sin(E)
    E0 = 2 * math.atan(math.sqrt((1 - e) / (1 + e)) * math.tan(y0[5] / 2))
    n = 2 * math.pi / T
    assert abs((M - (E0 - e * math.sin(E0))) - n * 0.25 * T) < 1e-8


def test_torque_free_bodies_conserve_momentum_energy_and_unit_quaternions():
    cfg = SimulationConfig().replace(
        discretization={"num_elements": 2},
        model={"tether_torques": False, "gravity_gradient_torque": False},
        integrator={"rtol": 1e-11, "atol": 1e-11},
    )

    def y0(model):
        from edt_dynamics.initial import initial_state

        y = initial_state(model)
        y[S.OMEGA_A] = [0.02, 0.05, -0.03]  # a tumbling body: all three axes excited
        y[S.OMEGA_B] = [-0.1, 0.04, 0.2]
        return y

    sim = Simulation(cfg, y0=y0)
    IA, IB = np.array(cfg.body_a.inertia), np.array(cfg.body_b.inertia)

    def invariants(y):
        out = []
        for quat, w, inertia in ((S.QUAT_A, S.OMEGA_A, IA), (S.QUAT_B, S.OMEGA_B, IB)):
            H_N = quat_to_dcm(y[quat]) @ (inertia * y[w])
            out.append((H_N, 0.5 * y[w] @ (inertia * y[w]), np.linalg.norm(y[quat])))
        return out

    ref = invariants(sim.y)
    traj = sim.run(300.0, 30.0)
    for y in traj.y:
        for (H, K, qn), (H0, K0, _) in zip(invariants(y), ref, strict=True):
            np.testing.assert_allclose(H, H0, rtol=1e-8, atol=1e-10 * np.linalg.norm(H0))
            assert abs(K - K0) < 1e-8 * K0
            assert abs(qn - 1.0) < 1e-10


def test_quaternion_norms_stay_one_in_the_full_model():
    """|q| - 1 stays at the integrator's error level (the norm gain keeps it from drifting)."""
    cfg = SimulationConfig().replace(discretization={"num_elements": 4})
    sim = Simulation(cfg)
    traj = sim.run(1200.0, 60.0)
    for sl in (S.QUAT_A, S.QUAT_B):
        err = np.abs(np.linalg.norm(traj.y[:, sl], axis=1) - 1.0)
        assert err.max() < 50 * cfg.integrator.rtol
        assert err[len(err) // 2:].max() < 50 * cfg.integrator.rtol  # no secular growth


def test_current_change_restarts_and_is_applied():
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 2}))
    sim.advance(10.0)
    restarts = sim.integrator.work.nrestarts
    sim.set_current(0.0)
    assert sim.model.current == 0.0 and sim.integrator.work.nrestarts == restarts + 1
    sim.set_current(0.0)  # unchanged: no restart
    assert sim.integrator.work.nrestarts == restarts + 1
    with pytest.raises(ValueError, match="current"):
        sim.set_current(float("nan"))


def test_ida_step_count_is_exact_across_output_times():
    """nsteps (IDA's own counter) equals the number of IDA's one-step returns of an uninterrupted run.

    The output times between do not change IDA's steps (no tstop), so a run
    with twelve outputs must count the steps of one uninterrupted run.
    """
    cfg = SimulationConfig().replace(discretization={"num_elements": 2})
    sim = Simulation(cfg)
    for t in np.linspace(5.0, 60.0, 12):
        sim.advance(t)
    solver = Simulation(cfg).integrator._solver
    steps, t = 0, 0.0
    while t < 60.0:
        flag, t = solver.solve(60.0, one_step=True)
        assert flag >= 0
        steps += 1
    assert sim.integrator.work.nsteps == steps > 50


def _dense_pattern(model):
    """The residual Jacobian's structure by the rules of EDTModel.jacobian_sparsity, on dense arrays."""
    disc, lay, n_g = model.tether, model.layout, S.N_GLOBAL
    P, q, qd = disc.n_points, lay.q, lay.q_dot
    basis = np.abs(disc.basis.toarray())
    A = sum(basis[k * P:(k + 1) * P] for k in range(6)) != 0
    local = ((A.T.astype(float) @ A.astype(float)) != 0) | (disc.mass.toarray() != 0)
    ends = np.any(disc.end_slopes != 0, axis=(0, 1)) | (disc.tip != 0)
    start = np.any(disc.end_slopes[0] != 0, axis=0)
    tip = np.any(disc.end_slopes[1] != 0, axis=0)
    if model.consistent:  # the reactions: fields where an end test function lives, and its mass row
        for end in (0, 1):
            live = np.any((disc.end_phi[end] != 0) | (disc.end_dphi[end] != 0), axis=0)
            support = np.any(basis[np.concatenate([k * P + np.nonzero(live)[0] for k in range(6)])] != 0, axis=0)
            support |= np.any(disc.end_mass[end] != 0, axis=0)
            ends |= support
            if end == 1:
                tip |= support
        start[:] = False  # the tether rows take a_D from the element rates, not from T(0)
    J = np.zeros((lay.size, lay.size), dtype=bool)
    glob_cols = np.zeros(lay.size, dtype=bool)
    glob_cols[:n_g] = True
    glob_cols[q][ends] = True
    glob_cols[qd][ends] = True
    J[:n_g, glob_cols] = True
    J[qd.start + disc.tip_row, glob_cols] = True
    J[qd, :n_g] = True
    J[qd, q.start + np.nonzero(start)[0]] = True
    J[qd, qd.start + np.nonzero(start)[0]] = True
    at_end = qd.start + np.nonzero(np.any(disc.end_test != 0, axis=1))[0]
    J[np.ix_(at_end, q.start + np.nonzero(tip)[0])] = True
    J[np.ix_(at_end, qd.start + np.nonzero(tip)[0])] = True
    J[qd, q] |= local
    J[qd, qd] |= local
    J[q, q] |= np.eye(disc.n_q, dtype=bool)
    J[q, qd] |= np.eye(disc.n_q, dtype=bool)
    return J


@pytest.mark.parametrize("disc", [
    {"num_elements": 1}, {"num_elements": 5}, {"num_elements": 3, "quadrature": "simpson"},
    {"method": "amm", "transverse_modes": 3, "longitudinal_modes": 2},
])
@pytest.mark.parametrize("coupling", ["consistent", "paper"])
def test_jacobian_sparsity_matches_a_dense_construction(disc, coupling):
    model = EDTModel(SimulationConfig().replace(discretization=disc, model={"end_coupling": coupling}))
    J = model.jacobian_sparsity()
    assert J.format == "csc" and J.has_sorted_indices and np.all(J.data == 1.0)
    np.testing.assert_array_equal(J.toarray() != 0, _dense_pattern(model))


def _mms_model(num_elements, coupling="consistent"):
    from edt_dynamics.mms.manufactured import ManufacturedForcing, fem_solution
    from edt_dynamics.mms.study import mms_config

    config = mms_config(num_elements=num_elements).replace(model={"end_coupling": coupling})
    solution = fem_solution(config)
    return EDTModel(config, ManufacturedForcing(solution)), solution


class _PythonForcing:
    """The same manufactured forcing, evaluated from Python only (no ``compiled``)."""

    def __init__(self, forcing):
        self.forcing = forcing

    def __call__(self, t, model, y):
        return self.forcing(t, model, y)


@pytest.mark.parametrize("coupling", ["consistent", "paper"])
@pytest.mark.parametrize("num_elements", [2, 9])
def test_the_compiled_forcing_is_the_python_forcing(num_elements, coupling):
    """The manufactured forcing evaluated inside the compiled residual (edt_dynamics.mms.kernels) and
    handed in from Python through the extra-load hook give the same residual and explicit form, at
    states off the solution and after a current change (to rounding)."""
    model, solution = _mms_model(num_elements, coupling)
    python = EDTModel(model.config, _PythonForcing(model.forcing))
    assert model.c_residual() is not None and python.c_residual() is None
    y0 = solution.initial_state(model)
    rng = np.random.default_rng(3)
    for k in range(4):
        if k == 2:
            model.current = python.current = -0.7
        y = y0 * (1 + 1e-3 * rng.standard_normal(y0.size))
        yp = model.rhs(0.4 * k, y) * (1 + 1e-2 * rng.standard_normal(y0.size))
        res, ref = np.zeros_like(y), np.zeros_like(y)
        n0 = model.n_rhs
        model.residual(0.4 * k, y, yp, res)
        assert model.n_rhs == n0 + 1
        python.residual(0.4 * k, y, yp, ref)
        np.testing.assert_allclose(res, ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())
        out, out_ref = model.rhs(0.4 * k, y), python.rhs(0.4 * k, y)
        np.testing.assert_allclose(out, out_ref, rtol=1e-10, atol=1e-12 * np.abs(out_ref).max())
        model.residual(0.4 * k, y, out, res)  # the explicit form solves the residual form
        scale = np.abs(model.tether.mass_times(out[model.layout.q_dot])).max()
        assert np.abs(res[model.layout.q_dot]).max() < 1e-10 * scale


def test_a_forcing_that_changes_call_is_called_from_python():
    from edt_dynamics.mms.manufactured import ManufacturedForcing

    class Doubled(ManufacturedForcing):
        def __call__(self, t, model, y):
            f_T, f_L = super().__call__(t, model, y)
            return 2.0 * f_T, f_L

    model, solution = _mms_model(3)
    doubled = EDTModel(model.config, Doubled(solution))
    assert doubled.forcing.compiled(doubled) is None and doubled.c_residual() is None
    y = solution.initial_state(model)
    yp = model.rhs(0.0, y)
    r1, r2 = np.zeros_like(y), np.zeros_like(y)
    model.residual(0.1, y, yp, r1)
    doubled.residual(0.1, y, yp, r2)
    assert not np.allclose(r1[model.layout.q_dot], r2[model.layout.q_dot])
    model.forcing = None  # a new forcing is packed anew
    model.residual(0.1, y, yp, r2)
    assert not np.allclose(r1[model.layout.q_dot], r2[model.layout.q_dot])
