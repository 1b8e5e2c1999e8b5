"""``edt-sweep``: parameter sweeps and Monte Carlo campaigns of the core on Dask.

    edt-sweep SPEC.yaml --out DIR [--workers N | --scheduler ADDRESS] [--resume] [--retry-failed]
    edt-sweep rerun RUN_ID --out DIR [--params FILE]
    edt-sweep plot DIR

The first runs the campaign (docs/sweeps.md) and writes ``DIR/results``
(Parquet), ``DIR/plots``; ``rerun`` runs one recorded run again in this
process and compares its figures with the table's (exit 1 if any differs);
``--params`` writes that run's configuration as a params file, for edt-run or
the node; ``plot`` redraws the plots. Exit codes: 0 done (failed runs are
results, listed in the table), 1 rerun differs, 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from edt_dynamics.parameters import ParameterError

PROG = "edt-sweep"
NEEDS = "dask[distributed], pyarrow, pandas and zarr"


def _fail(message: str, code: int = 2) -> int:
    print(f"{PROG}: {message}", file=sys.stderr)
    return code


def campaign_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                epilog="Also: edt-sweep rerun RUN_ID --out DIR; edt-sweep plot DIR")
    p.add_argument("spec", help="campaign file (YAML, docs/sweeps.md)")
    p.add_argument("--out", required=True, help="campaign directory (results, plots)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local cluster: worker processes (default: the CPU count)")
    where.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://host:8786)")
    p.add_argument("--resume", action="store_true", help="run only the runs with no row in DIR")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: run the failed runs again too")
    p.add_argument("--no-plots", action="store_true", help="do not draw DIR/plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def rerun_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"{PROG} rerun", description="Run one recorded run again, in this process, "
                                "and compare its figures of merit with the recorded row.")
    p.add_argument("run_id", help="the run's id (the table's run_id column, e.g. r00007)")
    p.add_argument("--out", required=True, help="the campaign directory")
    p.add_argument("--params", help="also write the run's configuration as a params file (edt-run, edt-sim)")
    return p


def plot_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"{PROG} plot", description="Draw the plots of a campaign directory.")
    p.add_argument("out", help="the campaign directory")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
        import zarr  # noqa: F401
    except ImportError as err:
        return _fail(f"needs {NEEDS} ({err.name} is not installed): pip install 'edt-sim[sweep]'")
    if argv[:1] == ["rerun"]:
        return rerun(rerun_parser().parse_args(argv[1:]))
    if argv[:1] == ["plot"]:
        return plot(plot_parser().parse_args(argv[1:]).out)
    return campaign(campaign_parser().parse_args(argv))


def campaign(args: argparse.Namespace) -> int:
    from .campaign import open_client, prepare, run_campaign
    from .results import CampaignExists
    from .spec import load_spec

    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers = {args.workers} must be >= 1")
    if args.retry_failed and not args.resume:
        return _fail("--retry-failed needs --resume")
    try:
        spec = load_spec(args.spec)
        text = Path(args.spec).read_text()
    except (ParameterError, FileNotFoundError) as err:
        return _fail(f"{args.spec}: {err}" if isinstance(err, ParameterError) else str(err))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _fail(f"--out {out} is not a directory")
    try:
        plan = prepare(spec, out, resume=args.resume, retry_failed=args.retry_failed, spec_text=text)
    except CampaignExists as err:
        return _fail(str(err))
    if not plan.todo:
        print(f"{PROG}: {spec.name}: all {spec.size} runs already recorded in {out}: nothing to do")
        return 0
    try:
        client, cluster = open_client(args.scheduler, args.workers)
    except OSError as err:
        return _fail(f"cannot reach the Dask scheduler {args.scheduler}: {err}")
    try:
        workers = len(client.scheduler_info(n_workers=-1)["workers"])
        print(f"{PROG}: {spec.name}: {len(plan.todo)} of {spec.size} runs to do, {spec.duration:.1f} s each, on "
              f"{'the cluster at ' + args.scheduler if args.scheduler else 'a local cluster'} of {workers} "
              f"worker{'s' if workers != 1 else ''}; results in {out / 'results'}", flush=True)
        _stop_on_terminate()
        outcome = run_campaign(plan, client, progress=not args.quiet, local=cluster is not None)
    finally:
        stopped = _close(client, cluster)
    if stopped and not outcome.interrupted:  # the signal came while the cluster closed: every run is recorded
        outcome.interrupted = True
    return _report(spec, out, outcome, plots=not args.no_plots)


def _close(client, cluster) -> bool:
    """Close the client and the local cluster; True if a stop signal came meanwhile (the close is finished anyway).

    A stop signal raises KeyboardInterrupt (Ctrl-C, and SIGTERM/SIGHUP through :func:`_stop_on_terminate`);
    during the close it would leave a traceback and kill the process by the signal.
    """
    stopped = False
    for close in (client.close, *(() if cluster is None else (cluster.close,))):
        while True:
            try:
                close()
                break
            except KeyboardInterrupt:
                stopped = True  # close again: closing twice is harmless, and the workers must not be left
    return stopped


def _stop_on_terminate() -> None:
    """SIGTERM and SIGHUP stop the campaign as Ctrl-C does: the finished rows are flushed, the rest cancelled."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), interrupt)


def _report(spec, out: Path, outcome, plots: bool) -> int:
    c = outcome.counts
    if outcome.done:
        rate = outcome.done / outcome.wall_s * 3600 if outcome.wall_s > 0 else math.nan
        print(f"{PROG}: {spec.name}: {outcome.done} runs in {outcome.wall_s:.1f} s ({rate:.0f} runs/h): "
              f"{c.get('ok', 0)} ok, {c.get('failed', 0)} failed, {c.get('invalid', 0)} invalid"
              + (f"; {outcome.skipped} already recorded" if outcome.skipped else ""))
    if outcome.physics:
        shown = ", ".join(outcome.physics[:10]) + (" ..." if len(outcome.physics) > 10 else "")
        print(f"{PROG}: WARNING: {len(outcome.physics)} runs left physics (health: error): {shown}; see the "
              "table's health and health_first columns", file=sys.stderr)
    if outcome.interrupted:
        print(f"{PROG}: interrupted: the finished runs are in {out / 'results'}; run again with --resume for the "
              "rest", file=sys.stderr)
        return 130
    if plots and outcome.done:
        return plot(out)
    return 0


def plot(out: str | Path) -> int:
    from .plots import plot_campaign
    from .results import load_manifest, read_results

    try:
        spec, table = load_manifest(out), read_results(out)
    except FileNotFoundError as err:
        return _fail(str(err))
    paths = plot_campaign(spec, table, Path(out) / "plots")
    print(f"{PROG}: plots: " + ", ".join(str(p) for p in paths))
    return 0


def rerun(args: argparse.Namespace) -> int:
    from edt_dynamics.config import dump_config

    from .results import load_manifest, read_results
    from .run import execute

    try:
        spec, table = load_manifest(args.out), read_results(args.out)
    except FileNotFoundError as err:
        return _fail(str(err))
    rows = table[table["run_id"] == args.run_id]
    if rows.empty:
        return _fail(f"{args.run_id} is not in {args.out}: run ids are r00000 to r{spec.size - 1:05d}"
                     if spec.size else f"{args.out} has no runs")
    recorded = rows.iloc[0].to_dict()
    run = spec.run(int(recorded["index"]))
    if args.params:
        try:
            Path(args.params).write_text(dump_config(run.config()))
            print(f"{PROG}: wrote {args.params} (the configuration of {run.run_id})")
        except ParameterError as err:
            print(f"{PROG}: {run.run_id} has no valid configuration: {err}", file=sys.stderr)
    row = execute(run)
    return _compare(recorded, row)


#: Columns that differ between two executions of the same run by their nature.
UNREPEATABLE = ("worker", "core_s", "wall_s")


def _compare(recorded: dict, row: dict) -> int:
    differ = []
    print(f"{'column':<24} {'recorded':>24} {'rerun':>24}")
    for name, value in row.items():
        if name in UNREPEATABLE:
            continue
        old = recorded.get(name)
        same = _same(old, value)
        if not same:
            differ.append(name)
        print(f"{name:<24} {_show(old):>24} {_show(value):>24}{'' if same else '   DIFFERS'}")
    if differ:
        return _fail(f"{row['run_id']}: {len(differ)} figures differ from the recorded row: {', '.join(differ)}", 1)
    print(f"{PROG}: {row['run_id']}: every figure equals the recorded row (bit for bit)")
    return 0


def _same(a, b) -> bool:
    if isinstance(b, list) or hasattr(a, "tolist"):
        a = list(a.tolist() if hasattr(a, "tolist") else a)
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(b, float) and isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _show(value) -> str:
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, list):
        return "[" + ", ".join(f"{v:.6g}" for v in value[:3]) + (", ...]" if len(value) > 3 else "]")
    if isinstance(value, float):
        return f"{value:.10g}"
    text = str(value)
    return text if len(text) <= 24 else text[:21] + "..."


if __name__ == "__main__":
    sys.exit(main())
