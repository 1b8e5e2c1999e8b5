"""The two IDA paths (scikit-sundae's public API and the direct binding): same interface, same answers, the guard.

Tests taking ``path`` run once per path (``EDT_IDA_PATH`` set for the test), so CI runs both
whatever the environment forces for the rest of the suite.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys

import numpy as np
import pytest

from edt_dynamics import ida_public, integrate
from edt_dynamics import sundials as D
from edt_dynamics.integrate import IDAIntegrator, IntegrationError, ida_path
from edt_dynamics.mms.manufactured import ManufacturedForcing, fem_solution
from edt_dynamics.mms.study import fem_study, mms_config
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation

SMALL = SimulationConfig().replace(discretization={"num_elements": 4})


@pytest.fixture(params=["direct", "public"])
def path(request, monkeypatch):
    monkeypatch.setenv("EDT_IDA_PATH", request.param)
    return request.param


def test_the_direct_path_is_available_on_the_ci_platform():
    """CI runs on the validated platform: if the guard refused the fast path here, only one path would be tested."""
    assert D.direct_path_problem() is None
    assert ida_path("auto") == "direct"


def test_each_path_counts_its_work_across_restarts(path):
    sim = Simulation(SMALL)
    assert isinstance(sim.integrator, IDAIntegrator) and sim.integrator.path == path
    sim.advance(10.0)
    first = sim.integrator.work.nsteps
    sim.set_current(0.3)
    sim.advance(20.0)
    work = sim.integrator.work
    assert work.nrestarts == 2 and work.nsteps > first > 10
    assert work.nfev >= work.nsteps and work.njev >= 1


def test_the_step_count_does_not_depend_on_the_output_times(path):
    """IDA's steps are the same whether asked for one output or sixty; so must the count be
    (the public path counts its onestep calls: a call that only returns IDA's time must not count)."""
    once = Simulation(SMALL)
    once.advance(60.0)
    often = Simulation(SMALL)
    for t in np.arange(1.0, 61.0):
        often.advance(float(t))
    assert often.integrator.work.nsteps == once.integrator.work.nsteps
    np.testing.assert_allclose(often.y, once.y, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("linsolver", ida_public.LINEAR_SOLVERS)
def test_the_public_step_count_is_the_number_of_ida_steps(monkeypatch, linsolver):
    """Either public linear solver repeats the direct path's Newton iterations (GMRES through the solution
    scaling of PublicIDASolver._jtimes) up to rounding: on this run the steps the public path counts are
    the steps IDA counted on the direct path (IDAGetNumSteps)."""
    monkeypatch.setattr(ida_public, "DEFAULT_LINEAR_SOLVER", linsolver)
    counts, states = {}, {}
    for p in ("direct", "public"):
        monkeypatch.setenv("EDT_IDA_PATH", p)
        sim = Simulation(SMALL)
        for t in np.arange(0.5, 30.5, 0.5):
            sim.advance(float(t))
        counts[p], states[p] = sim.integrator.work.nsteps, sim.y
    assert counts["public"] == counts["direct"] > 100
    np.testing.assert_allclose(states["public"], states["direct"], rtol=1e-7, atol=1e-9)


def test_the_public_counters_are_idas(monkeypatch):
    monkeypatch.setenv("EDT_IDA_PATH", "public")
    sim = Simulation(SMALL)
    sim.advance(20.0)
    integ = sim.integrator
    ida_residuals = integ._solver.counter("NumResEvals")
    # IDA's residual calls are among all residual calls, which add the Jacobian's differences
    fd = integ.work.njev * (integ.jacobian.n_colours + integ.jacobian.YP_COLUMNS.size)
    assert integ.work.nsteps <= ida_residuals <= integ.work.nfev - fd


def test_a_failure_names_the_time_and_the_flag_in_one_line(path, monkeypatch, capfd):
    monkeypatch.setattr(IDAIntegrator, "MAX_NUM_STEPS", 5)
    sim = Simulation(SMALL)
    with pytest.raises(IntegrationError, match=r"^IDA failed at t = [0-9.e+-]+ s: .+ \(IDA_TOO_MUCH_WORK\)$") as err:
        sim.advance(100.0)
    assert "\n" not in str(err.value)
    assert capfd.readouterr().out == ""  # nothing printed besides the error


def test_a_singular_newton_matrix_is_a_recoverable_failure(path, monkeypatch):
    """The first factorisation reports a singular matrix: IDA cuts the step and sets up again (on the public
    path through a NaN preconditioner solve, IDAPrecond's setup having no return value)."""
    from edt_dynamics.newton_matrix import NewtonMatrix

    factor, calls = NewtonMatrix.factor, []

    def singular_once(self, J, cj):
        calls.append(cj)
        return 1 if len(calls) == 1 else factor(self, J, cj)

    reference = Simulation(SMALL).advance(5.0)
    monkeypatch.setattr(NewtonMatrix, "factor", singular_once)
    sim = Simulation(SMALL)
    y = sim.advance(5.0)
    assert len(calls) >= 2
    np.testing.assert_allclose(y, reference, rtol=1e-6, atol=1e-6)


def test_the_step_budget_stops_either_path(path):
    sim = Simulation(SMALL)
    sim.integrator.step_budget = 25
    with pytest.raises(IntegrationError, match="step budget of 25 steps exhausted"):
        sim.advance(100.0)
    assert sim.integrator.work.nsteps == 25


def test_an_error_in_a_python_callback_reaches_the_caller(path):
    class Failing(ManufacturedForcing):
        def __call__(self, t, model, y):
            if t > 0.05:
                raise FloatingPointError("forcing failed on purpose")
            return super().__call__(t, model, y)

    cfg = mms_config(num_elements=2)
    solution = fem_solution(cfg)
    sim = Simulation(cfg, forcing=Failing(solution), y0=solution.initial_state)
    with pytest.raises(FloatingPointError, match="on purpose"):
        sim.advance(1.0)


def _run(path: str, rtol: float, duration: float) -> np.ndarray:
    cfg = SimulationConfig().replace(discretization={"num_elements": 10}, integrator={"rtol": rtol, "atol": rtol})
    sim = Simulation(cfg)
    sim.integrator = IDAIntegrator(sim.model, rtol, rtol, path=path)
    sim.integrator.restart(0.0, sim.y)
    return sim.run(duration, 100.0).y


def _agreement(duration: float) -> dict:
    """Errors of each path at rtol = atol = 1e-8 against a run at 1e-11, and their difference, weighted as IDA
    weights an error (rtol |y| + atol): the largest over the samples and the states."""
    tight = _run("direct", 1e-11, duration)
    runs = {p: _run(p, 1e-8, duration) for p in ("direct", "public")}
    weight = 1e-8 * np.abs(tight) + 1e-8
    out = {p: float(np.max(np.abs(y - tight) / weight)) for p, y in runs.items()}
    out["difference"] = float(np.max(np.abs(runs["public"] - runs["direct"]) / weight))
    return out


def _check_agreement(e: dict) -> None:
    assert 1.0 < e["direct"] < 1e4, e  # a real, tolerance-sized global error: what follows means something
    assert e["public"] < 3.0 * e["direct"], e  # as accurate as the direct path, give or take
    assert e["difference"] < e["direct"], e  # and apart by less than the direct path's own error


def test_the_paths_agree_on_a_physical_run_to_the_integrators_accuracy():
    """1,000 s of the default scenario at N_e = 10 (measured, direct and public: global errors of 983 and
    1201 tolerance units, the paths 218 apart; over one orbit 5371 and 6976, 1605 apart)."""
    _check_agreement(_agreement(1000.0))


def test_the_paths_agree_on_the_fem_mms_table(monkeypatch):
    """The FEM MMS study (eq. 73 orders) on each path: the same steps at every level, errors to 1e-6
    relative and orders to 1e-6 (measured: 1.3e-9 and 3e-9, rounding at rtol = 1e-12)."""
    tables = {}
    for p in ("direct", "public"):
        monkeypatch.setenv("EDT_IDA_PATH", p)
        tables[p] = fem_study([2, 4, 8, 16, 32])
    for c in "uvw":
        np.testing.assert_allclose(tables["public"][c]["error"], tables["direct"][c]["error"], rtol=1e-6, atol=0)
        np.testing.assert_allclose(tables["public"][c]["order"][1:], tables["direct"][c]["order"][1:], rtol=0,
                                   atol=1e-6)
    assert [w["nsteps"] for w in tables["public"]["work"]] == [w["nsteps"] for w in tables["direct"]["work"]]
    assert min(tables["public"]["u"]["order"][1:]) > 3.9  # the table is the fourth-order one, not a broken one


@pytest.mark.slow
def test_the_paths_agree_over_one_orbit():
    _check_agreement(_agreement(5553.6))


def test_scikit_sundae_still_aborts_when_an_unfactored_superlu_solver_is_freed():
    """Why SuperLU_MT, the faster public solver, is not the default (edt_dynamics.ida_public). When this
    starts to fail, scikit-sundae or SUNDIALS has fixed it: make "sparse" the default."""
    code = ("import numpy as np, scipy.sparse as sp, sksundae.ida as I\n"
            "def res(t, y, yp, r): r[:] = yp + y\n"
            "def jac(t, y, yp, r, cj, JJ): JJ[:] = 1.0 + cj\n"
            "s = I.IDA(res, linsolver='sparse', sparsity=sp.eye(3, format='csc'), jacfn=jac)\n"
            "s.init_step(0.0, np.ones(3), -np.ones(3))\n"
            "del s\n"
            "print('freed')\n")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "freed" not in out.stdout


# --------------------------------------------------------------------------- the guard
def _problem() -> str | None:
    return D.direct_path_problem.__wrapped__()  # uncached: the checks again, with the test's changes


@pytest.mark.parametrize(("name", "value", "says"), [
    ("VALIDATED_SCIKIT_SUNDAE", "0.9.9", "scikit-sundae 1.2.0 is not the validated 0.9.9"),
    ("VALIDATED_SUNDIALS", "7.4.0", "are 7.9.0, not the validated 7.4.0"),
    ("VALIDATED_PLATFORMS", (("plan9", "mips"),), "validated on"),
    ("INDEX_BYTES", 8, "32-bit indices, the binding assumes 64"),
    ("_OPS_SLOTS", dict(GetType=0, GetID=1, Initialize=7, Setup=8, Solve=10, Free=15), "no Solve in slot 10"),
])
def test_the_guard_refuses_what_was_not_validated(monkeypatch, name, value, says):
    assert _problem() is None
    monkeypatch.setattr(D, name, value)
    assert says in _problem()


def test_the_self_test_catches_a_wrong_answer(monkeypatch):
    class Perturbed(D.IDASolver):
        def reinit(self, t0, y0, yp0):
            super().reinit(t0, y0 * (1 + 1e-5), yp0)

    monkeypatch.setattr(D, "IDASolver", Perturbed)
    assert "solved wrongly" in D._self_test()


def test_the_library_reports_its_own_facts():
    """What the guard reads from the library is what scikit-sundae says of its build (sksundae's public
    SUNDIALS_VERSION; its sunindextype is the int32 of the wheel's c_config.pxi)."""
    import sksundae

    L = D.lib()
    assert (L.version, L.index_bytes) == (sksundae.SUNDIALS_VERSION, 4) == ("7.9.0", 4)
    assert sksundae.__version__ == D.VALIDATED_SCIKIT_SUNDAE


def test_auto_falls_back_to_the_public_path_with_one_line(monkeypatch, caplog):
    monkeypatch.setattr(integrate, "_direct_path_problem", lambda: "a reason made up by the test")
    monkeypatch.delenv("EDT_IDA_PATH", raising=False)
    with caplog.at_level(logging.WARNING, logger="edt_dynamics.integrate"):
        sim = Simulation(SMALL)
        Simulation(SMALL)  # once per process, not once per integrator
    assert sim.integrator.path == "public"
    notices = [r.getMessage() for r in caplog.records]
    assert len(notices) == 1 and "\n" not in notices[0] and "a reason made up by the test" in notices[0]


def test_forcing_the_direct_path_where_its_guard_fails_is_an_error(monkeypatch):
    monkeypatch.setattr(integrate, "_direct_path_problem", lambda: "it is not validated here")
    with pytest.raises(IntegrationError, match="^the direct IDA path was requested .* but it is not validated here$"):
        ida_path("direct")
    assert ida_path("public") == "public"


def test_a_bad_path_name_is_refused(monkeypatch):
    monkeypatch.setenv("EDT_IDA_PATH", "fastest")
    with pytest.raises(ValueError, match="EDT_IDA_PATH must be one of auto, public, direct, not 'fastest'"):
        Simulation(SMALL)


def test_without_the_direct_binding_the_core_runs_on_the_public_path():
    """As on macOS or Windows: the binding cannot load; the core still runs, with one line on stderr."""
    code = ("import sys; sys.modules['edt_dynamics.sundials'] = None\n"
            "from edt_dynamics.parameters import SimulationConfig\n"
            "from edt_dynamics.simulation import Simulation\n"
            "sim = Simulation(SimulationConfig().replace(discretization={'num_elements': 2}))\n"
            "sim.advance(5.0)\n"
            "print(sim.integrator.path, sim.integrator.work.nsteps > 0)\n")
    env = {k: v for k, v in os.environ.items() if k != "EDT_IDA_PATH"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["public", "True"]
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "public API" in lines[0] and "Traceback" not in out.stderr
