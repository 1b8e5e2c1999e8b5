"""``edt-mms``: the paper's code-verification studies from the command line.

    edt-mms fem --elements 2 4 8 16 32 --out results/mms
    edt-mms amm --points 11 21 41 81 161 --out results/mms
    edt-mms amm-conditioning --modes 2 4 6 8 10 12 --out results/mms

``fem`` prints a table like the paper's Table 2, writes ``fem_convergence.json``
and the figures ``fem_error.png`` (Fig. 2) and ``fem_order.png`` (Fig. 3).
``amm`` runs the AMM exactness study (Sec. III.B) and writes
``amm_exactness.json`` and ``amm_exactness.png`` (Fig. 4). ``amm-conditioning``
runs the conditioning study of Sec. IV for both longitudinal bases and writes
``amm_conditioning.json`` and ``amm_conditioning.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from tqdm import tqdm

from ..config import load_config
from ..parameters import ParameterError, SimulationConfig
from ..tether.quadrature import RULES


def format_table(study: dict) -> str:
    """The paper's Table 2 layout: N_e, then error, ratio and observed order of u, v, w."""
    head = f"{'N_e':>5} | " + " | ".join(f"{c + ' error':>11} {'ratio':>7} {'order':>6}" for c in "uvw")
    lines = [head, "-" * len(head)]
    for k, n in enumerate(study["elements"]):
        cells = []
        for c in "uvw":
            e, r, p = study[c]["error"][k], study[c]["ratio"][k], study[c]["order"][k]
            cells.append(f"{e:11.4e} {'—' if r is None else f'{r:7.2f}':>7} {'—' if p is None else f'{p:6.3f}':>6}")
        lines.append(f"{n:>5} | " + " | ".join(cells))
    return "\n".join(lines)


def _fem(args: argparse.Namespace) -> int:
    from ..mms.plots import plot_error, plot_order
    from ..mms.study import ErrorGrid, fem_study

    base = _base(args).replace(orbit={"eccentricity": args.eccentricity})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(args.elements), desc="FEM MMS", unit="level", disable=args.quiet)

    def progress(level):
        bar.set_postfix(N_e=level.num_elements, u=f"{level.error['u']:.2e}", steps=level.work["nsteps"])
        bar.update()

    study = fem_study(
        args.elements, base=base, quadrature=args.quadrature, points=args.points, rtol=args.rtol,
        atol=args.atol, integrator=args.integrator, grid=ErrorGrid(n_s=args.grid_s, n_t=args.grid_t),
        jobs=args.jobs or os.cpu_count() or 1, progress=progress,
    )
    bar.close()
    (out / "fem_convergence.json").write_text(json.dumps(study, indent=2))
    plot_error(study, out / "fem_error.png")
    plot_order(study, out / "fem_order.png")
    s = study["settings"]
    print(f"FEM manufactured-solution study (paper Sec. III.A): quadrature {s['quadrature']}-"
          f"{s['quadrature_points']}, {s['integrator']} rtol={s['rtol']:g} atol={s['atol']:g}, "
          f"error grid {args.grid_s} x {args.grid_t} over 2 pi s")
    print(format_table(study))
    steps = sum(w["nsteps"] for w in study["work"])
    nfev = sum(w["nfev"] for w in study["work"])
    print(f"wall time {s['wall_s']:.2f} s; {steps} steps, {nfev} residual evaluations in all")
    print(f"wrote {out / 'fem_convergence.json'}, {out / 'fem_error.png'}, {out / 'fem_order.png'}")
    return 0


def _save(study: dict, out: Path, name: str, plot) -> tuple[Path, Path]:
    """Write ``out/name.json`` and the figure ``out/name.png``."""
    paths = out / f"{name}.json", out / f"{name}.png"
    paths[0].write_text(json.dumps(study, indent=2))
    plot(study, paths[1])
    return paths


def _progress_bar(args: argparse.Namespace, total: int, desc: str, unit: str) -> tuple[Path, tqdm]:
    """The output directory (created) and a progress bar."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out, tqdm(total=total, desc=desc, unit=unit, disable=args.quiet)


def _base(args: argparse.Namespace) -> SimulationConfig:
    return load_config(args.config) if args.config else SimulationConfig()


def format_exactness(study: dict) -> str:
    """Points, then the absolute and relative coordinate errors of u, v, w."""
    head = f"{'points':>6} | " + " | ".join(f"{c + ' error (m)':>12} {'relative':>9}" for c in "uvw") + " | steps"
    lines = [head, "-" * len(head)]
    for k, n in enumerate(study["points"]):
        cells = [f"{study[c]['error'][k]:12.4e} {study[c]['relative'][k]:9.2e}" for c in "uvw"]
        lines.append(f"{n:>6} | " + " | ".join(cells) + f" | {study['work'][k]['nsteps']}")
    return "\n".join(lines)


def _amm(args: argparse.Namespace) -> int:
    from ..mms.exactness import amm_exactness
    from ..mms.study import ErrorGrid
    from ..studies.plots import plot_exactness

    out, bar = _progress_bar(args, len(args.points), "AMM MMS", "run")

    def progress(points, res):
        bar.set_postfix(points=points, w=f"{res['relative']['w']:.2e}", steps=res["work"]["nsteps"])
        bar.update()

    study = amm_exactness(args.points, args.transverse_modes, args.longitudinal_modes, args.basis, args.quadrature,
                          args.rtol, args.atol, ErrorGrid(n_t=args.grid_t), progress=progress)
    bar.close()
    paths = _save(study, out, "amm_exactness", plot_exactness)
    s = study["settings"]
    print(f"AMM manufactured-solution exactness study (paper Sec. III.B): N_T={s['transverse_modes']}, "
          f"N_L={s['longitudinal_modes']}, {s['longitudinal_basis']} basis, {s['quadrature']} over the tether, "
          f"IDA rtol={s['rtol']:g} atol={s['atol']:g}, {args.grid_t} output times over 2 pi s")
    print(format_exactness(study))
    print("error: max over output times and coordinates of |C - C*| against eqs. (85)-(90); "
          "relative to A1/sqrt 2, A2/sqrt 2, A3")
    print(f"wall time {s['wall_s']:.2f} s; wrote {paths[0]}, {paths[1]}")
    return 0


def format_conditioning(study: dict) -> str:
    """One line per N_L: condition number, wall time, steps and boundedness for each basis."""
    bases = study["bases"]
    head = f"{'N_L':>4} | " + " | ".join(f"{b:^44}" for b in bases)
    sub = f"{'':>4} | " + " | ".join(f"{'cond':>9} {'wall s':>7} {'steps':>6} {'f-evals':>7} {'bounded':>9}"
                                      for _ in bases)
    lines = [head, sub, "-" * len(sub)]
    for k, n in enumerate(study["modes"]):
        cells = []
        for b in bases:
            r = study["by_basis"][b]
            cells.append(f"{r['condition_number'][k]:9.2e} {r['wall_s'][k]:7.2f} {r.get('nsteps', [0] * 99)[k]:>6} "
                         f"{r.get('nfev', [0] * 99)[k]:>7} {'yes' if r['bounded'][k] else 'NO':>9}")
        lines.append(f"{n:>4} | " + " | ".join(cells))
    return "\n".join(lines)


def _amm_conditioning(args: argparse.Namespace) -> int:
    from ..studies.conditioning import conditioning_study
    from ..studies.plots import plot_conditioning
    from ..tether.amm import BASES

    out, bar = _progress_bar(args, len(args.modes) * len(BASES), "AMM conditioning", "run")

    def progress(basis, n_l, row):
        bar.set_postfix(basis=basis, N_L=n_l, wall=f"{row['wall_s']:.1f}s")
        bar.update()

    study = conditioning_study(args.modes, BASES, args.transverse_modes, args.duration, _base(args),
                               args.max_steps, args.max_wall, progress=progress)
    bar.close()
    paths = _save(study, out, "amm_conditioning", plot_conditioning)
    s = study["settings"]
    print(f"AMM conditioning study (paper Sec. IV): default scenario for {s['duration_s']:g} s, N_T="
          f"{s['transverse_modes']}, {s['quadrature']}-{s['quadrature_points']}, rtol={s['rtol']:g}; budget "
          f"{s['max_steps']} steps / {s['max_wall_s']:g} s per run")
    print(format_conditioning(study))
    for b in study["bases"]:
        for n, why in zip(study["modes"], study["by_basis"][b]["reason"], strict=True):
            if why:
                print(f"  {b} N_L={n}: {why}")
    print(f"cond: {s['condition_number']}")
    print(f"wrote {paths[0]}, {paths[1]}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="edt-mms", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="study", required=True)
    fem = sub.add_parser("fem", help="FEM element-refinement study (Table 2, Figs. 2-3)")
    fem.add_argument("--elements", type=int, nargs="+", default=[2, 4, 8, 16, 32],
                     help="numbers of elements, e.g. 2 4 8 16 32")
    fem.add_argument("--out", default="results/mms", help="output directory")
    fem.add_argument("--config", help="ROS parameter file for the base scenario (default: Table 1)")
    fem.add_argument("--quadrature", default="gauss", choices=sorted(RULES))
    fem.add_argument("--points", type=int, default=0, help="points per element (0 = rule default)")
    fem.add_argument("--rtol", type=float, default=1e-12)
    fem.add_argument("--atol", type=float, default=1e-12)
    fem.add_argument("--integrator", default="ida", choices=["ida", "scipy-bdf", "scipy-radau"])
    fem.add_argument("--eccentricity", type=float, default=0.01, help="orbit e for the MMS runs")
    fem.add_argument("--grid-s", type=int, default=201, help="error grid points in s")
    fem.add_argument("--grid-t", type=int, default=64, help="error grid times")
    fem.add_argument("--jobs", type=int, default=None,
                     help="levels run at once, in threads (default: one per core; the numbers are the serial ones)")
    fem.add_argument("--quiet", action="store_true", help="no progress bar")
    fem.set_defaults(func=_fem)

    amm = sub.add_parser("amm", help="AMM exactness study (Sec. III.B, Fig. 4)")
    amm.add_argument("--points", type=int, nargs="+", default=[11, 21, 41, 81, 161, 321, 641, 1281],
                     help="quadrature points over the tether (simpson: odd)")
    amm.add_argument("--transverse-modes", type=int, default=3, help="N_T (>= 3)")
    amm.add_argument("--longitudinal-modes", type=int, default=3, help="N_L (>= 3)")
    amm.add_argument("--basis", default="monomial", choices=["monomial", "orthonormal"],
                     help="longitudinal basis (the paper: monomial)")
    amm.add_argument("--quadrature", default="simpson", choices=sorted(RULES))
    amm.add_argument("--rtol", type=float, default=1e-12)
    amm.add_argument("--atol", type=float, default=1e-12)
    amm.add_argument("--grid-t", type=int, default=64, help="output times over 2 pi s")
    amm.add_argument("--out", default="results/mms", help="output directory")
    amm.add_argument("--quiet", action="store_true", help="no progress bar")
    amm.set_defaults(func=_amm)

    cond = sub.add_parser("amm-conditioning", help="AMM conditioning study, monomial vs orthonormal (Sec. IV)")
    cond.add_argument("--modes", type=int, nargs="+", default=[2, 4, 6, 8, 10, 12], help="numbers N_L")
    cond.add_argument("--transverse-modes", type=int, default=3, help="N_T")
    cond.add_argument("--duration", type=float, default=60.0, help="sim seconds of each run")
    cond.add_argument("--max-steps", type=int, default=20_000, help="step budget per run")
    cond.add_argument("--max-wall", type=float, default=60.0, help="wall-time budget per run (s)")
    cond.add_argument("--config", help="ROS parameter file for the scenario (default: Table 1)")
    cond.add_argument("--out", default="results/mms", help="output directory")
    cond.add_argument("--quiet", action="store_true", help="no progress bar")
    cond.set_defaults(func=_amm_conditioning)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for name in ("elements", "points", "modes"):
        values = getattr(args, name, None)
        if isinstance(values, list) and (any(n < 1 for n in values) or len(set(values)) != len(values)):
            print(f"edt-mms: --{name} must be distinct positive integers", file=sys.stderr)
            return 2
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        print(f"edt-mms: --jobs must be an integer >= 1 (got {args.jobs})", file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except (ParameterError, ValueError) as err:
        print(f"edt-mms: invalid parameter: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
