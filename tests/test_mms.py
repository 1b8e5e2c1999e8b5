"""FEM manufactured-solution refinement (paper Sec. III.A) in small form.

The bounds are chosen so that a wrong forcing term or a wrong mass matrix
breaks them: the sabotage tests below show that they do.
"""

import dataclasses

import numpy as np
import pytest

from edt_dynamics.mms import study
from edt_dynamics.mms.manufactured import ManufacturedForcing, fem_solution

GRID = study.ErrorGrid(n_s=81, n_t=16)


def refinement(elements, **kw):
    return study.fem_study(elements, rtol=1e-11, atol=1e-11, grid=GRID, **kw)


@pytest.fixture(scope="module")
def short_study():
    return refinement([2, 4, 8])


def test_observed_orders_rise_toward_four(short_study):
    for c in "uvw":
        err = short_study[c]["error"]
        assert err[0] > err[1] > err[2], f"{c} errors must fall: {err}"
        order = short_study[c]["order"]
        assert order[0] is None
        assert 3.7 < order[2] < 4.4, f"{c}: observed order {order[2]:.3f} at 8 elements"


def test_work_counts_are_bounded(short_study):
    """Jacobian reuse: a handful of Jacobians and about one residual per step (no wall-time assert)."""
    for w in short_study["work"]:
        assert w["njev"] <= 10
        assert w["nfev"] < 1.3 * w["nsteps"] + 200
        assert w["nsteps"] < 3000


def test_libration_follows_the_manufactured_angles(short_study):
    lib = short_study["libration_error"]
    assert lib[-1]["alpha"] < 1e-6 and lib[-1]["beta"] < 1e-6
    assert lib[-1]["alpha"] < lib[0]["alpha"]


def test_initial_state_is_on_the_manufactured_solution():
    cfg = study.mms_config(num_elements=4)
    sol = fem_solution(cfg)
    from edt_dynamics.model import EDTModel

    model = EDTModel(cfg, ManufacturedForcing(sol))
    y0 = sol.initial_state(model)
    s = np.linspace(0, cfg.tether.length, 9)  # the nodes: interpolation is exact there
    np.testing.assert_allclose(model.tether.evaluate(s, y0[model.layout.q])[0:3], sol.displacements(0.0, s),
                               atol=1e-12)
    assert y0[20] == pytest.approx(2 * np.pi / 180) and y0[21] == pytest.approx(np.pi / 180)


class _ScaledForcing(ManufacturedForcing):
    """A forcing 2 % off: what a wrong coefficient in f_T would do."""

    def __call__(self, t, model, y):
        f_T, f_L = super().__call__(t, model, y)
        return 1.02 * f_T, f_L


def test_a_wrong_forcing_term_breaks_the_orders(monkeypatch):
    monkeypatch.setattr(study, "ManufacturedForcing", _ScaledForcing)
    bad = refinement([2, 4, 8])
    assert min(bad[c]["order"][2] for c in "uvw") < 2.0


def test_a_wrong_mass_matrix_breaks_the_orders(monkeypatch):
    from edt_dynamics.tether import fem

    original = fem._mass_matrix

    def wrong_mass(mesh):
        M = original(mesh).tolil()
        M[1, 1] *= 1.05  # one wrong entry
        return M.tocsc()

    monkeypatch.setattr(fem, "_mass_matrix", wrong_mass)
    bad = refinement([2, 4, 8])
    assert min(bad[c]["order"][2] for c in "uvw") < 2.0


def test_simpson_101_and_gauss_give_the_same_errors():
    """The paper's Simpson-101 reference and Gauss-5 agree to at least 3 significant digits."""
    gauss = refinement([2, 4], quadrature="gauss")
    simpson = refinement([2, 4], quadrature="simpson")
    assert simpson["settings"]["quadrature_points"] == 101
    for c in "uvw":
        np.testing.assert_allclose(simpson[c]["error"], gauss[c]["error"], rtol=5e-4)


def test_study_json_layout():
    res = refinement([2, 4])
    assert res["elements"] == [2, 4]
    for c in "uvw":
        assert set(res[c]) == {"error", "ratio", "order"}
        assert res[c]["ratio"][0] is None and res[c]["order"][0] is None
    s = res["settings"]
    assert {"rtol", "atol", "quadrature", "quadrature_points", "error_grid", "wall_s"} <= set(s)
    assert dataclasses.asdict(GRID)["n_s"] == s["error_grid"]["n_s"]


def test_levels_in_threads_give_the_serial_study(short_study):
    """Each level is an independent run: two threads give the serial numbers, reported once per level."""
    seen = []
    threaded = refinement([2, 4, 8], jobs=2, progress=lambda level: seen.append(level.num_elements))
    assert sorted(seen) == [2, 4, 8]
    for c in "uvw":
        assert threaded[c]["error"] == short_study[c]["error"]
    assert [w["nsteps"] for w in threaded["work"]] == [w["nsteps"] for w in short_study["work"]]
    assert threaded["settings"]["jobs"] == 2


@pytest.mark.slow
def test_full_paper_study_orders_at_32_elements():
    res = study.fem_study([2, 4, 8, 16, 32])
    for c in "uvw":
        assert all(a > b for a, b in zip(res[c]["error"], res[c]["error"][1:], strict=False))
        assert 3.8 < res[c]["order"][-1] < 4.2
