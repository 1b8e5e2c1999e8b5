"""The assumed modes method: modes, matrices, MMS exactness, conditioning, FEM cross-check (issue 3)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from edt_dynamics.cli.mms import main as mms_main
from edt_dynamics.mms import amm_solution
from edt_dynamics.mms.exactness import amm_exactness, exact_coordinates
from edt_dynamics.model import EDTModel
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_dynamics.studies.conditioning import conditioning_study, physical_run
from edt_dynamics.studies.crosscheck import cross_check, histories
from edt_dynamics.tether import amm, quadrature

L = 20000.0


def _gauss(n=200):
    x, w = quadrature.gauss_legendre(n)
    return x * L, w * L


def amm_config(n_t=3, n_l=3, basis="monomial", **disc) -> SimulationConfig:
    return SimulationConfig().replace(discretization={
        "method": "amm", "transverse_modes": n_t, "longitudinal_modes": n_l, "longitudinal_basis": basis, **disc})


@pytest.mark.parametrize("n", [1, 3, 8, 12])
def test_orthonormal_modes_are_orthonormal_zero_at_root_and_nested(n):
    s, w = _gauss()
    N, dN = amm.orthonormal_modes(s, L, n)
    np.testing.assert_allclose((N * w) @ N.T / L, np.eye(n), atol=1e-12)
    np.testing.assert_allclose(amm.orthonormal_modes(np.array([0.0]), L, n)[0][:, 0], 0.0, atol=1e-12)
    # nested: phi_k is a polynomial of degree k (its (k+1)-th finite difference vanishes)
    x = np.linspace(0, L, 40)
    for k in range(n):
        coef = np.polynomial.polynomial.polyfit(x / L, amm.orthonormal_modes(x, L, n)[0][k], n)
        assert np.all(np.abs(coef[k + 2:]) < 1e-8 * np.abs(coef).max())
    # derivative consistent with the values (central differences)
    h = 1e-3
    mid = np.array([L / 3])
    fd = (amm.orthonormal_modes(mid + h, L, n)[0] - amm.orthonormal_modes(mid - h, L, n)[0]) / (2 * h)
    np.testing.assert_allclose(amm.orthonormal_modes(mid, L, n)[1], fd, rtol=1e-6, atol=1e-12)


def test_to_monomial_reproduces_the_field():
    s = np.linspace(0, L, 9)
    d = np.array([0.3, -1.2, 0.5, 2.0, -0.7])
    c = amm.to_monomial("orthonormal", d)
    field = sum(c[j] * (s / L) ** (j + 1) for j in range(5))
    np.testing.assert_allclose(d @ amm.orthonormal_modes(s, L, 5)[0], field, atol=1e-12)


def test_mass_matrix_blocks_match_the_paper_integrals():
    """Eqs. (34), (35), (41) in closed form (normalised by 1/L) and the boundary row (40)."""
    tether = EDTModel(amm_config(3, 4)).tether
    M = tether.mass.toarray()
    np.testing.assert_allclose(M[:6, :6], np.eye(6), atol=1e-12)  # sqrt 2 sin modes: orthonormal
    i = np.arange(1, 5)
    hilbert = 1.0 / (i[:, None] + i[None, :] + 1.0)  # (1/L) int (s/L)^(i+j) ds
    np.testing.assert_allclose(M[6:9, 6:], hilbert[:3], rtol=1e-12)
    np.testing.assert_allclose(M[9, 6:], np.ones(4) / 2.0)  # N_3j(L) = 1, row scaled to unit norm
    assert tether.tip_row == 9 and np.allclose(tether.tip[6:], 1.0) and not tether.tip[:6].any()
    assert tether.tip_scale == pytest.approx(0.5)


def test_condition_numbers_monomial_explodes_orthonormal_stays_small():
    kappa = {b: [np.linalg.cond(amm.longitudinal_matrices(L, n, b)[0]) for n in (2, 4, 8, 12)] for b in amm.BASES}
    assert max(kappa["orthonormal"]) < 10.0
    assert kappa["monomial"][2] > 1e9 and kappa["monomial"][-1] / kappa["monomial"][0] > 1e12


def test_fit_reproduces_paper_coordinates_85_to_90():
    """The L2 projection of the manufactured fields (82)-(84) gives (85)-(90) (monomial basis)."""
    cfg = amm_config(4, 5)
    model = EDTModel(cfg)
    sol = amm_solution(cfg)
    for t in (0.0, 0.7, 2.1):
        q = model.tether.fit(sol.displacement_fields(t))
        exact = np.concatenate(exact_coordinates(t, 4, 5))
        np.testing.assert_allclose(q, exact, atol=1e-9)


def test_exactness_falls_with_points_to_a_floor_and_bases_agree():
    """Sec. III.B in small form: Gauss 8 -> 16 -> 24 points; the floor is below 1e-7 relative."""
    study = {b: amm_exactness([8, 16, 24], basis=b, quadrature="gauss") for b in amm.BASES}
    for b in amm.BASES:
        for c in "uvw":
            rel = study[b][c]["relative"]
            assert rel[0] > 10 * rel[1], (b, c, rel)
            assert rel[2] < 1e-7, (b, c, rel)
    # same discrete system in exact arithmetic: same errors where quadrature dominates
    for c in "uvw":
        assert study["orthonormal"][c]["relative"][0] == pytest.approx(study["monomial"][c]["relative"][0], rel=1e-3)


def test_exactness_needs_three_modes():
    with pytest.raises(ValueError, match="N_T, N_L >= 3"):
        amm_exactness([11], n_t=2)


def test_monomial_and_orthonormal_runs_agree_when_well_conditioned():
    base = {"scenario": {"duration": 40.0}, "integrator": {"rtol": 1e-10, "atol": 1e-10}}
    runs = {}
    for b in amm.BASES:
        runs[b] = histories(amm_config(4, 4, b).replace(**base), 5.0)
    np.testing.assert_allclose(runs["monomial"][:, :2], runs["orthonormal"][:, :2], atol=1e-9)
    np.testing.assert_allclose(runs["monomial"][:, 2], runs["orthonormal"][:, 2], atol=1e-5)


def test_conditioning_study_small():
    study = conditioning_study([2, 6], duration=5.0, max_wall_s=60.0)
    rows = study["by_basis"]
    assert study["modes"] == [2, 6] and study["bases"] == ["monomial", "orthonormal"]
    assert rows["monomial"]["condition_number"][1] > 1e6 > 10 > max(rows["orthonormal"]["condition_number"])
    assert all(rows["orthonormal"]["bounded"]) and all(rows["monomial"]["bounded"])
    assert study["condition_number"] == rows["monomial"]["condition_number"]
    assert all(n > 0 for n in rows["orthonormal"]["nsteps"])


def test_conditioning_run_reports_an_exhausted_budget():
    res = physical_run(amm_config(3, 3, "orthonormal").replace(scenario={"duration": 30.0}), max_steps=50,
                       max_wall_s=60.0)
    assert not res["bounded"] and "step budget of 50" in res["reason"] and res["nsteps"] == 50


def test_fem_and_amm_agree_on_tip_and_libration():
    """Small cross-check: the FEM-AMM difference is within twice the sum of their refinement estimates."""
    base = SimulationConfig().replace(scenario={"duration": 50.0}, integrator={"rtol": 1e-10, "atol": 1e-10})
    res = cross_check(base, (16, 32), ((8, 6), (16, 8)))
    for name, r in res.items():
        assert r["ok"], (name, r)
        assert r["difference"] < r["amplitude"], (name, r)  # agreement is not vacuous


def test_bad_basis_and_method_name_errors():
    with pytest.raises(ParameterError, match="longitudinal_basis.*one of 'orthonormal', 'monomial'"):
        amm_config(basis="chebyshev")
    with pytest.raises(ParameterError, match="discretization.method.*one of 'fem', 'amm'"):
        SimulationConfig().replace(discretization={"method": "spectral"})
    with pytest.raises(ParameterError, match="longitudinal_modes"):
        amm_config(n_l=0)


def test_default_gauss_points_resolve_the_modes():
    assert amm_config(3, 3).discretization.points == 32
    assert amm_config(40, 8).discretization.points == 160
    assert SimulationConfig().discretization.points == 5


def test_cli_amm_writes_json_and_plot(tmp_path, capsys):
    rc = mms_main(["amm", "--points", "11", "21", "--out", str(tmp_path), "--quiet", "--grid-t", "8"])
    assert rc == 0
    data = json.loads((tmp_path / "amm_exactness.json").read_text())
    assert data["points"] == [11, 21] and all(len(data[c]["error"]) == 2 for c in "uvw")
    assert data["w"]["error"][1] < data["w"]["error"][0]
    assert (tmp_path / "amm_exactness.png").stat().st_size > 10_000
    assert "relative" in capsys.readouterr().out


def test_cli_conditioning_writes_json_and_plot(tmp_path):
    rc = mms_main(["amm-conditioning", "--modes", "2", "4", "--duration", "2", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    data = json.loads((tmp_path / "amm_conditioning.json").read_text())
    for key in ("modes", "condition_number", "wall_s", "bounded"):
        assert len(data[key]) == 2
    assert (tmp_path / "amm_conditioning.png").stat().st_size > 10_000


@pytest.mark.slow
def test_full_exactness_study_simpson():
    study = amm_exactness([11, 21, 41, 81, 161, 321, 641, 1281])
    for c in "uvw":
        rel = study[c]["relative"]
        assert all(a > b for a, b in zip(rel[:4], rel[1:5], strict=True))
        assert min(rel) < 1e-7


@pytest.mark.slow
def test_full_conditioning_study():
    study = conditioning_study([2, 4, 6, 8, 10, 12], max_wall_s=60.0)
    rows = study["by_basis"]
    assert max(rows["orthonormal"]["condition_number"]) < 10 and all(rows["orthonormal"]["bounded"])
    assert rows["monomial"]["condition_number"][-1] > 1e15
    assert not all(rows["monomial"]["bounded"])


def test_amplitudes_of_exact_coordinates():
    c1, c2, c3 = exact_coordinates(math.pi / 4, 3, 3)
    assert c1[0] == pytest.approx(50.0 / math.sqrt(2.0)) and c1[1] == 0.0
    assert c3.tolist() == pytest.approx([10 * math.cos(math.pi / 4), -10 * math.cos(math.pi / 4),
                                          10 * math.cos(math.pi / 4)])
