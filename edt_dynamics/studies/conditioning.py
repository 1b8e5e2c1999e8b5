"""The AMM conditioning study of paper Sec. IV.

As the number of longitudinal modes N_L grows, the monomials ``(s/L)^j`` of
eq. (45) become nearly parallel, the longitudinal mass matrix (rows (41) and
(40)) nearly singular, and integration "practically useless". For each N_L
and each longitudinal basis this study reports the 2-norm condition number of
that matrix (as the model assembles it) and of the plain Gram matrix (41),
and runs one fixed, short physical scenario (the default scenario, no MMS
forcing) under a work budget, recording wall time, work counts and whether
the run stayed bounded: it finished, within the budget, with finite
displacements smaller than the tether length.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..integrate import IntegrationError
from ..parameters import SimulationConfig
from ..simulation import Simulation
from ..tether.amm import BASES, longitudinal_matrices

#: Condition numbers above this are beyond what double precision resolves (about 1 / eps).
UNRESOLVED_CONDITION = 1.0 / np.finfo(float).eps


def condition_numbers(length: float, n_longitudinal: int, basis: str) -> tuple[float, float]:
    """2-norm condition numbers of the assembled longitudinal block and of the Gram matrix (41)."""
    assembled, gram = longitudinal_matrices(length, n_longitudinal, basis)
    return float(np.linalg.cond(assembled)), float(np.linalg.cond(gram))


def _config(base: SimulationConfig, n_t: int, n_l: int, basis: str, duration: float) -> SimulationConfig:
    return base.replace(
        discretization={"method": "amm", "transverse_modes": n_t, "longitudinal_modes": n_l,
                        "longitudinal_basis": basis},
        scenario={"duration": duration})


def physical_run(config: SimulationConfig, max_steps: int, max_wall_s: float, sample: float = 1.0) -> dict:
    """Run ``config`` for ``scenario.duration`` s under a work budget; report what happened.

    Returns
    -------
    dict
        ``bounded`` (bool), ``reason`` (why not, or ``""``), ``t_reached`` (s),
        ``max_displacement`` (m, largest |u|, |v|, |w| at the quadrature points
        over the samples), ``wall_s`` and the integrator's work counts.
    """
    start = time.perf_counter()
    reason, t_reached, biggest = "", 0.0, 0.0
    sim = None
    try:
        sim = Simulation(config)
        sim.integrator.step_budget = max_steps
        sim.integrator.wall_deadline = start + max_wall_s
        model = sim.model
        bound = config.tether.length
        for t in np.arange(sample, config.scenario.duration + 0.5 * sample, sample):
            y = sim.advance(float(t))
            t_reached = float(t)
            fields = model.tether.basis @ y[model.layout.q]
            biggest = max(biggest, float(np.max(np.abs(fields[: 3 * model.tether.n_points]))))
            if not np.all(np.isfinite(y)) or biggest > bound:
                reason = f"displacement {biggest:.3g} m exceeds the tether length"
                break
    except (IntegrationError, RuntimeError, ValueError, np.linalg.LinAlgError) as err:
        reason = f"{type(err).__name__}: {err}"
    work = sim.integrator.work.as_dict() if sim is not None else {}
    work.pop("wall_s", None)
    return dict(bounded=not reason, reason=reason, t_reached=t_reached, max_displacement=biggest,
                wall_s=time.perf_counter() - start, **work)


def conditioning_study(modes: list[int], bases: tuple[str, ...] = BASES, transverse_modes: int = 3,
                       duration: float = 60.0, base: SimulationConfig | None = None, max_steps: int = 20_000,
                       max_wall_s: float = 60.0,
                       progress: Callable[[str, int, dict], None] | None = None) -> dict:
    """The study, as a JSON-ready dict.

    Returns
    -------
    dict
        ``modes``; ``bases``; per basis (top-level keys ``condition_number``,
        ``condition_number_gram``, ``wall_s``, ``bounded`` hold lists over
        ``modes`` for the first basis, and ``by_basis[name]`` the same for
        every basis); ``runs`` with the full record of each run; ``settings``.
    """
    base = base or SimulationConfig()
    modes = sorted(int(n) for n in modes)
    by_basis: dict = {}
    for name in bases:
        rows = []
        for n_l in modes:
            kappa, kappa_gram = condition_numbers(base.tether.length, n_l, name)
            run = physical_run(_config(base, transverse_modes, n_l, name, duration), max_steps, max_wall_s)
            row = dict(n_l=n_l, condition_number=kappa, condition_number_gram=kappa_gram, **run)
            rows.append(row)
            if progress:
                progress(name, n_l, row)
        by_basis[name] = {key: [r[key] for r in rows] for key in rows[0]}
    first = by_basis[bases[0]]
    return {
        "modes": modes, "bases": list(bases),
        **{key: first[key] for key in ("condition_number", "condition_number_gram", "wall_s", "bounded")},
        "by_basis": by_basis,
        "settings": {
            "scenario": "default (Table 1), no MMS forcing", "duration_s": duration,
            "transverse_modes": transverse_modes, "quadrature": base.discretization.quadrature,
            "quadrature_points": _config(base, transverse_modes, 2, bases[0], duration).discretization.points,
            "rtol": base.integrator.rtol, "atol": base.integrator.atol, "max_steps": max_steps,
            "max_wall_s": max_wall_s,
            "condition_number": "2-norm, of the longitudinal block as assembled: (1/L) int N_3i N_3j ds rows "
                                "(41) and the boundary row (40) scaled to unit norm; values above "
                                f"{UNRESOLVED_CONDITION:.1e} are not resolved in double precision",
        },
    }
