"""Energy of the conservative system over many orbits: the drift must fall with the integrator tolerance.

With i = 0, c = 0 and the field off, the consistent end coupling conserves
the discrete system's energy exactly (docs/model/end-coupling.md, eq. C9),
so what drifts is the integrator's error, and it falls with rtol. With the
paper's pointwise coupling it does not: the momentum defect does work.

    python -m edt_dynamics.studies.energy --orbits 10 --elements 4 10 32 --amm 8 6 \
        --rtol 1e-8 1e-10 1e-12 --out results/energy

prints the Markdown table of the README (largest |E(t) - E(0)| over the run,
sampled every ``--sample`` s) and writes ``energy.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ..diagnostics import total_energy
from ..integrate import IntegrationError
from ..orbit import orbital_period
from ..parameters import SimulationConfig, discretization_label
from ..simulation import Simulation


def conservative(base: SimulationConfig, rtol: float, coupling: str = "consistent") -> SimulationConfig:
    """``base`` with i = 0, c = 0, the field off, rtol = atol = ``rtol`` and the given end coupling."""
    return base.replace(scenario={"current": 0.0}, tether={"damping": 0.0}, environment={"magnetic_field": False},
                        integrator={"rtol": rtol, "atol": rtol}, model={"end_coupling": coupling})


def energy_drift(config: SimulationConfig, orbits: float, sample: float = 500.0) -> dict:
    """Largest |E - E0| (J) over ``orbits`` orbits, the final E - E0, |E0|, wall time and work, or the failure."""
    period = orbital_period(config.orbit.semi_major_axis, config.environment.mu)
    start = time.perf_counter()
    sim = Simulation(config)
    E0 = total_energy(sim.model, sim.y)["total"]
    worst, last, failed = 0.0, 0.0, None
    try:
        for t in np.arange(sample, orbits * period + 0.5 * sample, sample):
            last = total_energy(sim.model, sim.advance(float(min(t, orbits * period))))["total"] - E0
            worst = max(worst, abs(last))
    except IntegrationError as err:
        failed = str(err)
    return {"label": discretization_label(config.to_dict()["discretization"]), "rtol": config.integrator.rtol,
            "coupling": config.model.end_coupling, "max_abs_dE": worst, "final_dE": last, "E0": E0,
            "t_end": sim.t, "wall_s": time.perf_counter() - start, "steps": sim.integrator.work.nsteps,
            "failed": failed}


def table(rows: list[dict]) -> str:
    """Markdown: one row per discretisation and coupling, one column per tolerance."""
    tols = sorted({r["rtol"] for r in rows}, reverse=True)
    keys = list(dict.fromkeys((r["label"], r["coupling"]) for r in rows))
    head = "| discretisation | coupling | " + " | ".join(f"max \\|ΔE\\| at rtol {t:g} (J)" for t in tols) + " |"
    lines = [head, "|---|---|" + "---:|" * len(tols)]
    for label, coupling in keys:
        cells = []
        for tol in tols:
            r = next((r for r in rows if (r["label"], r["coupling"], r["rtol"]) == (label, coupling, tol)), None)
            cells.append("—" if r is None else (f"failed at {r['t_end']:.0f} s" if r["failed"]
                                                else f"{r['max_abs_dE']:.3g}"))
        lines.append(f"| {label} | {coupling} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--orbits", type=float, default=10.0)
    parser.add_argument("--elements", type=int, nargs="*", default=[4, 10, 32])
    parser.add_argument("--amm", type=int, nargs=2, metavar=("N_T", "N_L"), action="append", default=None)
    parser.add_argument("--rtol", type=float, nargs="+", default=[1e-8, 1e-10, 1e-12])
    parser.add_argument("--coupling", nargs="+", default=["consistent"], choices=("consistent", "paper"))
    parser.add_argument("--sample", type=float, default=500.0)
    parser.add_argument("--out", type=Path, default=Path("results/energy"))
    args = parser.parse_args(argv)
    base = SimulationConfig()
    discs = [{"method": "fem", "num_elements": n} for n in args.elements]
    discs += [{"method": "amm", "transverse_modes": t, "longitudinal_modes": m} for t, m in (args.amm or [])]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for disc in discs:
        for coupling in args.coupling:
            for tol in args.rtol:
                row = energy_drift(conservative(base.replace(discretization=disc), tol, coupling), args.orbits,
                                   args.sample)
                rows.append(row)
                print(f"{row['label']} {coupling} rtol {tol:g}: max |dE| {row['max_abs_dE']:.4g} J, final "
                      f"{row['final_dE']:.4g} J, {row['steps']} steps, {row['wall_s']:.1f} s"
                      + (f", FAILED: {row['failed']}" if row["failed"] else ""), flush=True)
                (args.out / "energy.json").write_text(json.dumps(rows, indent=1))
    text = table(rows)
    (args.out / "energy.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
