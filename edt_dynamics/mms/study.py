"""The FEM refinement study of paper Sec. III.A: errors (69), ratios and observed orders (73).

Each refinement level runs the manufactured problem of :func:`fem_solution`
for 2 pi s and scores u, v and w against the manufactured fields on one fixed
grid of points in s_bar and t, the same for every level (docs/model/paper-notes.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from .. import state as S
from ..parameters import SimulationConfig
from ..simulation import Simulation
from .manufactured import ManufacturedForcing, fem_solution

COMPONENTS = ("u", "v", "w")


@dataclass(frozen=True)
class ErrorGrid:
    """Fixed space-time grid of the error norm (69).

    Attributes
    ----------
    n_s : int
        Points in s_bar, uniformly spaced on [0, L] (ends included).
    n_t : int
        Times, uniformly spaced on (0, t_end] (t = 0 is the initial condition).
    t_end : float
        Final time (s); the paper runs 2 pi s.
    """

    n_s: int = 201
    n_t: int = 64
    t_end: float = 2.0 * math.pi

    def s(self, L: float) -> np.ndarray:
        return np.linspace(0.0, L, self.n_s)

    def t(self) -> np.ndarray:
        return np.linspace(0.0, self.t_end, self.n_t + 1)[1:]


def mms_config(base: SimulationConfig | None = None, num_elements: int = 8, quadrature: str = "gauss",
               points: int = 0, rtol: float = 1e-12, atol: float = 1e-12,
               integrator: str = "ida") -> SimulationConfig:
    """The MMS configuration: Table 1, e = 0.01 (docs/model/paper-notes.md), given discretisation and tolerances.

    The tension law is the paper's eq. (20) as written (no slack clipping), so
    that the manufactured forcing and the discrete model are the same law.
    """
    base = base or SimulationConfig().replace(orbit={"eccentricity": 0.01})
    return base.replace(
        tether={"slack": False},
        discretization={"num_elements": num_elements, "quadrature": quadrature, "quadrature_points": points},
        integrator={"rtol": rtol, "atol": atol, "method": integrator},
    )


@dataclass
class LevelResult:
    """One refinement level.

    Attributes
    ----------
    num_elements : int
    error : dict
        RMS error (69) of u, v, w (m).
    libration_error : dict
        Largest |alpha - alpha*|, |beta - beta*| on the grid times (rad).
    work : dict
        Integrator work counts and wall time (s).
    """

    num_elements: int
    error: dict
    libration_error: dict
    work: dict = field(default_factory=dict)


def rms_errors(solution, times: np.ndarray, s: np.ndarray, displacements: np.ndarray) -> dict:
    """Error (69): RMS of u, v, w against the manufactured fields over all points and times.

    The one definition of the error, used by the in-process study and by the
    offline scoring of logged runs.

    Parameters
    ----------
    solution : ManufacturedSolution
    times : (n_t,) array
        Sample times (s).
    s : (n_s,) array
        Arc-length points (m).
    displacements : (n_t, 3, n_s) array
        Numerical u, v, w at those times and points (m).

    Returns
    -------
    dict
        ``{"u": rms, "v": rms, "w": rms}`` (m).
    """
    return _rms(solution.displacement_history(times, s), displacements)


def _rms(exact: np.ndarray, displacements: np.ndarray) -> dict:
    n_t, _, n_s = exact.shape
    rms = np.sqrt(np.sum((np.asarray(displacements) - exact) ** 2, axis=(0, 2)) / (n_s * n_t))
    return dict(zip(COMPONENTS, rms.tolist(), strict=True))


@dataclass(frozen=True)
class GridReference:
    """The manufactured solution on the error grid: u*, v*, w* ``(n_t, 3, n_s)`` and alpha*, beta* ``(n_t, 2)``.

    The same for every level of a study (the solution depends on the
    configuration's tether and orbit, not on the mesh): sampled once.
    """

    displacements: np.ndarray
    libration: np.ndarray

    @classmethod
    def sample(cls, config: SimulationConfig, grid: ErrorGrid) -> GridReference:
        solution, times = fem_solution(config), grid.t()
        return cls(solution.displacement_history(times, grid.s(config.tether.length)),
                   np.array([solution.libration(t)[0][0:2] for t in times]))


def run_level(config: SimulationConfig, grid: ErrorGrid = ErrorGrid(),
              reference: GridReference | None = None) -> LevelResult:
    """Run one manufactured-solution problem and score it on ``grid`` (``reference``: its samples, if known)."""
    reference = reference or GridReference.sample(config, grid)
    solution = fem_solution(config)
    forcing = ManufacturedForcing(solution)
    sim = Simulation(config, forcing=forcing, y0=solution.initial_state)
    start = time.perf_counter()
    traj = sim.run(grid.t_end, 0.0, times=grid.t())
    wall = time.perf_counter() - start
    lay, tether = sim.model.layout, sim.model.tether
    s = grid.s(config.tether.length)
    numeric = tether.evaluate(s, traj.y[:, lay.q].T)[0:3].transpose(2, 0, 1)  # (n_t, 3, n_s), one product
    lib = np.max(np.abs(traj.y[:, S.LIBRATION] - reference.libration), axis=0, initial=0.0)
    work = dict(traj.work)
    work["wall_s"] = wall
    return LevelResult(
        num_elements=config.discretization.num_elements,
        error=_rms(reference.displacements, numeric),
        libration_error=dict(alpha=float(lib[0]), beta=float(lib[1])),
        work=work,
    )


def observed_orders(elements: list[int], errors: list[float]) -> tuple[list, list]:
    """Error ratios and observed orders p = ln(e1/e2) / ln(r), eq. (73); first entries None."""
    ratio, order = [None], [None]
    for k in range(1, len(elements)):
        rat = errors[k - 1] / errors[k]
        ratio.append(rat)
        order.append(math.log(rat) / math.log(elements[k] / elements[k - 1]))
    return ratio, order


def fem_study(elements: list[int], base: SimulationConfig | None = None, quadrature: str = "gauss",
              points: int = 0, rtol: float = 1e-12, atol: float = 1e-12, integrator: str = "ida",
              grid: ErrorGrid = ErrorGrid(), jobs: int = 1,
              progress: Callable[[LevelResult], None] | None = None) -> dict:
    """Run the refinement study and return the results as a JSON-ready dict.

    Parameters
    ----------
    elements : list of int
        Numbers of elements, increasing (the paper: 2, 4, 8, 16, 32).
    jobs : int
        Levels run at once, in threads (1 = one after the other). The levels
        are independent and their integration runs in compiled code without
        the GIL (IDA through ctypes, the compiled residual, solve and
        finite differences), so threads overlap them; the numbers are those
        of the serial study, bit for bit.
    progress : callable, optional
        Called with each finished level (in the order they finish).
    """
    elements = sorted(int(n) for n in elements)
    configs = [mms_config(base, n, quadrature, points, rtol, atol, integrator) for n in elements]
    start = time.perf_counter()
    reference = GridReference.sample(configs[0], grid)
    by_level: dict[int, LevelResult] = {}
    if jobs > 1:
        with ThreadPoolExecutor(max_workers=jobs) as pool:  # the finest levels first: they take longest
            futures = {pool.submit(run_level, configs[k], grid, reference): k for k in reversed(range(len(configs)))}
            for future in as_completed(futures):
                by_level[futures[future]] = res = future.result()
                if progress:
                    progress(res)
    else:
        for k, c in enumerate(configs):
            by_level[k] = res = run_level(c, grid, reference)
            if progress:
                progress(res)
    results = [by_level[k] for k in range(len(configs))]
    wall = time.perf_counter() - start
    out: dict = {"elements": elements}
    for comp in COMPONENTS:
        err = [r.error[comp] for r in results]
        ratio, order = observed_orders(elements, err)
        out[comp] = {"error": err, "ratio": ratio, "order": order}
    out["libration_error"] = [r.libration_error for r in results]
    out["work"] = [r.work for r in results]
    out["settings"] = {
        "rtol": rtol, "atol": atol, "integrator": integrator, "quadrature": quadrature,
        "quadrature_points": configs[0].discretization.points,
        "error_grid": {"n_s": grid.n_s, "n_t": grid.n_t, "t_end": grid.t_end,
                       "s": "uniform on [0, L], ends included", "t": "uniform on (0, t_end]"},
        "eccentricity": configs[0].orbit.eccentricity, "jobs": jobs,
        "wall_s": wall,
    }
    return out
