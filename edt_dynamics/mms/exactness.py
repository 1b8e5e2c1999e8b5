"""The AMM exactness study of paper Sec. III.B (Fig. 4).

With N_T, N_L >= 3 the manufactured solution (82)-(84) lies in the span of
the assumed modes, so the discrete solution *is* the manufactured one and its
generalised coordinates are (85)-(90). What remains is the error of the
numerical quadrature of the right-hand-side integrals (36), (37), (42), which
falls as the number of quadrature points grows, down to a floor set by the
integrator tolerance and round-off.

Errors are the largest absolute difference, over the output times and the
coordinates of one component, between the computed coordinates and (85)-(90);
longitudinal coordinates of the orthonormal basis are first re-expressed on
the paper's monomials (:func:`edt_dynamics.tether.amm.to_monomial`), so both
bases are scored in the paper's coordinates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ..parameters import SimulationConfig
from ..simulation import Simulation
from ..tether.amm import to_monomial
from .manufactured import ManufacturedForcing, amm_solution
from .study import COMPONENTS, ErrorGrid, mms_config

#: The manufactured solution's constants A1, A2, A3 (m) (Sec. III.B).
AMPLITUDES = (50.0, 25.0, 10.0)
_GRID = ErrorGrid()  # 64 output times over 2 pi s; the s points are unused here


def exact_coordinates(t: float, n_t: int, n_l: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coordinates (85)-(90) at time t in the paper's bases: ``(C_1, C_2, C_3)`` (m).

    Modes beyond the third are zero; ``n_t, n_l >= 3``.
    """
    A1, A2, A3 = AMPLITUDES
    c1, c2, c3 = np.zeros(n_t), np.zeros(n_t), np.zeros(n_l)
    c1[0] = c1[2] = A1 * math.sin(2.0 * t) / math.sqrt(2.0)  # (85); C_12 = 0 (86)
    c2[0] = c2[1] = A2 * math.sin(t) / math.sqrt(2.0)  # (87); C_23 = 0 (88)
    c3[0] = c3[2] = A3 * math.cos(t)  # (89)
    c3[1] = -A3 * math.cos(t)  # (90)
    return c1, c2, c3


def amm_mms_config(points: int, n_t: int = 3, n_l: int = 3, basis: str = "monomial", quadrature: str = "simpson",
                   rtol: float = 1e-12, atol: float = 1e-12, base: SimulationConfig | None = None) -> SimulationConfig:
    """The MMS configuration of :func:`mms_config` with the AMM and ``points`` quadrature points."""
    return mms_config(base, quadrature=quadrature, points=points, rtol=rtol, atol=atol).replace(
        discretization={"method": "amm", "transverse_modes": n_t, "longitudinal_modes": n_l,
                        "longitudinal_basis": basis})


def run_exactness(config: SimulationConfig, grid: ErrorGrid = _GRID) -> dict:
    """Run the AMM manufactured problem once and return errors per component and work counts."""
    d = config.discretization
    n_t, n_l = d.transverse_modes, d.longitudinal_modes
    if min(n_t, n_l) < 3:
        raise ValueError(f"the exactness study needs N_T, N_L >= 3 (got {n_t}, {n_l}): eqs. (85)-(90)")
    solution = amm_solution(config)
    sim = Simulation(config, forcing=ManufacturedForcing(solution), y0=solution.initial_state)
    start = time.perf_counter()
    traj = sim.run(grid.t_end, 0.0, times=grid.t())
    wall = time.perf_counter() - start
    q = traj.y[:, sim.model.layout.q]
    numeric = (q[:, :n_t], q[:, n_t:2 * n_t], to_monomial(d.longitudinal_basis, q[:, 2 * n_t:]))
    error = np.zeros(3)
    for k, tk in enumerate(traj.t):
        exact = exact_coordinates(tk, n_t, n_l)
        error = np.maximum(error, [np.abs(numeric[c][k] - exact[c]).max() for c in range(3)])
    amplitude = np.array([AMPLITUDES[0] / math.sqrt(2.0), AMPLITUDES[1] / math.sqrt(2.0), AMPLITUDES[2]])
    work = dict(traj.work)
    work["wall_s"] = wall
    return {"error": dict(zip(COMPONENTS, error.tolist(), strict=True)),
            "relative": dict(zip(COMPONENTS, (error / amplitude).tolist(), strict=True)), "work": work}


def amm_exactness(points: list[int], n_t: int = 3, n_l: int = 3, basis: str = "monomial",
                  quadrature: str = "simpson", rtol: float = 1e-12, atol: float = 1e-12,
                  grid: ErrorGrid = _GRID, progress: Callable[[int, dict], None] | None = None) -> dict:
    """The study over numbers of quadrature points, as a JSON-ready dict.

    Returns
    -------
    dict
        ``points``; for each of ``u``, ``v``, ``w``: ``error`` (m) and
        ``relative`` (to the coordinate amplitudes A1/sqrt 2, A2/sqrt 2, A3);
        ``work`` per run; ``settings``.
    """
    points = sorted(int(p) for p in points)
    start = time.perf_counter()
    runs = []
    for p in points:
        res = run_exactness(amm_mms_config(p, n_t, n_l, basis, quadrature, rtol, atol), grid)
        runs.append(res)
        if progress:
            progress(p, res)
    out: dict = {"points": points}
    for comp in COMPONENTS:
        out[comp] = {"error": [r["error"][comp] for r in runs], "relative": [r["relative"][comp] for r in runs]}
    out["work"] = [r["work"] for r in runs]
    out["settings"] = {
        "transverse_modes": n_t, "longitudinal_modes": n_l, "longitudinal_basis": basis,
        "quadrature": quadrature, "rtol": rtol, "atol": atol, "t_end": grid.t_end, "output_times": grid.n_t,
        "error": "max over output times and coordinates of |C - C*|, eqs. (85)-(90)",
        "wall_s": time.perf_counter() - start,
    }
    return out
