"""Cross-check of the two tether discretisations on one physical scenario (no MMS forcing).

The FEM and the AMM discretise the same PDE (17), so as both are refined they
must converge to the same tip displacement w(L, t) and libration angles. The
tolerance is set by each method's own convergence: the difference between two
refinement levels estimates the finer level's discretisation error (for the
AMM's sine modes the end slope u'(L), which drives the libration through the
tip tension, converges only as 1/N_T, so its estimate is the full difference;
the FEM's converges much faster). The check passes if the FEM-AMM difference
is within a safety factor of the sum of those estimates, and fails if the AMM
converged to something else (a wrong boundary term, mass row or test scaling).
"""

from __future__ import annotations

import numpy as np

from ..parameters import SimulationConfig
from ..simulation import Simulation

QUANTITIES = ("alpha", "beta", "w_L")


def histories(config: SimulationConfig, sample: float) -> np.ndarray:
    """``(n, 3)`` samples of alpha (rad), beta (rad) and w(L) (m) every ``sample`` s."""
    sim = Simulation(config)
    traj = sim.run(config.scenario.duration, sample)
    model = sim.model
    return np.column_stack([traj.y[:, 20], traj.y[:, 21], traj.y[:, model.layout.q] @ model.tether.tip])


def cross_check(base: SimulationConfig, elements: tuple[int, int], amm_modes: tuple[tuple[int, int], tuple[int, int]],
                sample: float = 5.0, safety: float = 2.0) -> dict:
    """Run FEM at two element counts and AMM (``base``'s longitudinal basis) at two ``(N_T, N_L)``.

    Returns
    -------
    dict
        Per quantity: ``difference`` (max over samples of |FEM_fine - AMM_fine|),
        ``fem_estimate``, ``amm_estimate`` (max |coarse - fine| of each method),
        ``tolerance`` = safety * (sum of estimates), ``ok``; and ``amplitude``
        (max |FEM_fine|).
    """
    fem = [histories(base.replace(discretization={"method": "fem", "num_elements": n}), sample) for n in elements]
    amm = [histories(base.replace(discretization={"method": "amm", "transverse_modes": nt, "longitudinal_modes": nl}),
                     sample) for nt, nl in amm_modes]
    out = {}
    for k, name in enumerate(QUANTITIES):
        diff = float(np.abs(fem[1][:, k] - amm[1][:, k]).max())
        est_f = float(np.abs(fem[0][:, k] - fem[1][:, k]).max())
        est_a = float(np.abs(amm[0][:, k] - amm[1][:, k]).max())
        tol = safety * (est_f + est_a)
        out[name] = dict(difference=diff, fem_estimate=est_f, amm_estimate=est_a, tolerance=tol, ok=diff <= tol,
                         amplitude=float(np.abs(fem[1][:, k]).max()))
    return out
