"""``edt-mms``: the paper's code-verification studies from the command line.

    edt-mms fem --elements 2 4 8 16 32 --out results/mms

prints a table like the paper's Table 2, writes ``fem_convergence.json`` and
the figures ``fem_error.png`` (Fig. 2) and ``fem_order.png`` (Fig. 3).
"""

from __future__ import annotations

import argparse
import json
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

    base = load_config(args.config) if args.config else SimulationConfig()
    base = base.replace(orbit={"eccentricity": args.eccentricity})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(args.elements), desc="FEM MMS", unit="level", disable=args.quiet)

    def progress(level):
        bar.set_postfix(N_e=level.num_elements, u=f"{level.error['u']:.2e}", steps=level.work["nsteps"])
        bar.update()

    study = fem_study(
        args.elements, base=base, quadrature=args.quadrature, points=args.points, rtol=args.rtol,
        atol=args.atol, integrator=args.integrator, grid=ErrorGrid(n_s=args.grid_s, n_t=args.grid_t),
        jobs=args.jobs, progress=progress,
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
    fem.add_argument("--jobs", type=int, default=1, help="levels run in parallel processes")
    fem.add_argument("--quiet", action="store_true", help="no progress bar")
    fem.set_defaults(func=_fem)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "elements", None) is not None:
        if any(n < 1 for n in args.elements) or len(set(args.elements)) != len(args.elements):
            print("edt-mms: --elements must be distinct positive integers", file=sys.stderr)
            return 2
    try:
        return args.func(args)
    except ParameterError as err:
        print(f"edt-mms: invalid parameter: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
