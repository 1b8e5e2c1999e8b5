"""``edt-analyze``: summary and figures of simulation-node logs, offline (no ROS needed).

    edt-analyze run.mcap --out results/run_analysis
    edt-analyze a.mcap b.mcap --out results/compare      # one sub-directory per log, plus comparison.png

For one log, ``DIR`` receives ``summary.json`` and the figures
``libration.png``, ``orbit_elements.png``, ``tension_heatmap.png``,
``tether_shapes.png`` and ``current.png``, and with the OML current or an
atmosphere (a ``~/environment`` topic) ``environment.png`` and, with the OML
current, ``current_profile.png``. For several, each log gets
``DIR/<log stem>/`` with the same files, and ``DIR`` gets ``index.json`` (one
entry per log: output directory or error) and ``comparison.png``.

A log that cannot be analysed gives one line on stderr saying why and what is
recoverable, and exit code 1 (the other logs are still analysed): missing,
not a regular file (directory, FIFO, socket, device: refused without opening
it for reading, so a FIFO never blocks), empty, shorter than the MCAP magic
and header, not MCAP, truncated (a killed run), damaged (a chunk whose CRC
does not match or that does not decompress: how many messages it held and
their log times, and how many messages on how many topics are recoverable),
no EDT topics. ``--recover`` rewrites a truncated or damaged log with
:func:`edt_ros.mcap_log.recover` (the one implementation: damaged chunks
skipped, the rest kept) into ``DIR/<stem>.recovered.mcap`` and analyses that;
a rerun replaces that file if it is a recovery of the same log (its
``recovery`` record names the log and its size), and never overwrites any
other file. Exit codes: 0 every log analysed, 1 at least one could not be,
2 bad command line.

The log is streamed (:mod:`.read`): peak memory is the full-rate scalar
columns (about 340 bytes a sample) plus at most
:data:`~.read.ANALYSIS_CLOUD_SAMPLES` tether-cloud samples.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from edt_dynamics.parameters import discretization_label

__all__ = ["analyze_log", "main"]

PROG = "edt-analyze"


def _error(message: str) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr, flush=True)


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _recovered_from(dst: Path, log: Path) -> bool:
    """Whether ``dst`` is an earlier ``--recover`` output of this same ``log`` (its ``recovery`` record says so)."""
    import os

    from mcap.reader import make_reader

    if not os.path.isfile(dst):
        return False
    try:
        with open(dst, "rb") as f:
            record = next((dict(m.metadata) for m in make_reader(f).iter_metadata() if m.name == "recovery"), None)
    except Exception:  # noqa: BLE001 - not a readable MCAP file: not ours
        return False
    if record is None:
        return False
    return (record.get("source_path") == os.path.realpath(log)
            and record.get("source_bytes") == str(os.path.getsize(log)))


def _recover_into(log: Path, out_dir: Path) -> tuple[Path, dict[str, int]]:
    """Rewrite a truncated or damaged ``log`` into ``out_dir/<stem>.recovered.mcap``; return it and the counts.

    An existing file there is replaced only if it is an earlier recovery of this same
    log (same path and size, from its ``recovery`` record): a rerun of the command.
    Anything else is never overwritten.
    """
    from edt_ros.mcap_log import recover

    from .read import LogError

    dst = out_dir / f"{log.stem}.recovered.mcap"
    again = dst.exists() and _recovered_from(dst, log)
    try:
        counts = recover(log, dst, overwrite=again)
    except FileExistsError:
        raise LogError(f"{log}: {dst} exists and is not a recovery of this log, so it is not overwritten; "
                       "remove it or choose another --out") from None
    except ValueError as exc:
        raise LogError(f"{log}: cannot be recovered ({exc})") from None
    return dst, counts


def analyze_log(log: str | Path, out_dir: str | Path, progress: bool | None = None,
                recover: bool = False) -> tuple[Any, dict[str, Any]]:
    """Read ``log``, write ``summary.json`` and the figures into ``out_dir``.

    The log is streamed with every k-th tether-cloud sample kept
    (:data:`~.read.ANALYSIS_CLOUD_SAMPLES`); the summary's figures come from every sample.

    Returns
    -------
    history : RunHistory
        The time histories read.
    summary : dict
        What ``summary.json`` holds.

    Raises
    ------
    LogError
        The log cannot be analysed (one-line reason).
    """
    from .read import ANALYSIS_CLOUD_SAMPLES, LogError, read_history
    from .segments import split_segments

    log, out_dir = Path(log), Path(out_dir)
    recovered: dict[str, Any] | None = None
    try:
        history = read_history(log, progress=progress, max_cloud_samples=ANALYSIS_CLOUD_SAMPLES)
    except LogError as exc:
        if not recover or not exc.recoverable:
            raise
        out_dir.mkdir(parents=True, exist_ok=True)
        dst, counts = _recover_into(log, out_dir)
        recovered = {"source": str(log), "file": str(dst), "messages": sum(counts.values()), "counts": counts}
        history = read_history(dst, progress=progress, max_cloud_samples=ANALYSIS_CLOUD_SAMPLES)
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = split_segments(history)
    if len(parts) > 1:  # one directory per segment: every figure's time axis runs forwards
        summaries = [_analyze_part(part, out_dir / f"segment_{part.segment.index}") for part in parts]
        summary = {"log": str(log), "segments": summaries}
        if recovered is not None:
            summary["recovered"] = recovered
        _write_json(out_dir / "summary.json", summary)
        return parts[-1], summary
    summary = _analyze_part(history, out_dir, recovered)
    if history.metadata.get("mms", {}).get("solution", "none") == "fem":
        from ..mms_score import score_log

        summary["mms"] = score_log(recovered["file"] if recovered else log)  # RMS errors of u, v, w (m)
    _write_json(out_dir / "summary.json", summary)
    return history, summary


def _analyze_part(history: Any, out_dir: Path, recovered: dict[str, Any] | None = None) -> dict[str, Any]:
    """Summary and figures of one history (a whole log or one of its segments) into ``out_dir``."""
    from .plots import write_plots
    from .segments import overlapping_resets
    from .summary import summarize

    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(history)
    if history.segment is not None:
        seg = history.segment
        summary["segment"] = {"index": seg.index, "log_time_start_ns": seg.start_ns, "reason": seg.reason,
                              "out": str(out_dir)}
    if recovered is not None:
        summary["recovered"] = recovered
        summary["recovered"]["reason"] = history.metadata.get("recovery", {}).get("reason", "")
    resets = overlapping_resets(history.metadata)
    if resets:  # the runs interleave in time: no figure rather than one that mixes them
        written, skipped = [], [f"{resets} reset(s) in a log written before segment records: the runs share "
                                "log times, so no figures are drawn and the summary mixes the runs"]
    else:
        written, skipped = write_plots(history, out_dir)
    summary["plots"] = written
    summary["warnings"] = summary.get("warnings", []) + skipped
    if history.segment is not None:
        _write_json(out_dir / "summary.json", summary)
    return summary


def _report(summary: dict[str, Any], out_dir: Path) -> str:
    """A few human-readable lines about one analysed log (a block per segment if it has several)."""
    if "segments" in summary:
        blocks = [f"{summary['log']}: {len(summary['segments'])} segments (the node was reset); each analysed alone"]
        for part in summary["segments"]:
            seg = part["segment"]
            blocks.append(f"segment {seg['index']} ({seg['reason']}, log time {seg['log_time_start_ns'] / 1e9:g} s "
                          f"+ sim time): " + _report(part, Path(seg["out"])))
        return "\n".join(blocks)
    sc = summary["scenario"]
    lines = [f"{summary['log']}: {discretization_label(sc['discretization'])}, i = {sc['current_A']} A, "
             f"{summary['duration_s']} s of sim time -> {out_dir}"]
    lib, ten, sma = summary["libration_amplitude_deg"], summary["tension"], summary["semi_major_axis"]
    cmd = summary["commands"]

    def g(x: Any, fmt: str = ".4g") -> str:
        return "n/a" if x is None else format(x, fmt)

    lines.append(f"  libration max |alpha| {g(lib['alpha'])} deg, |beta| {g(lib['beta'])} deg; "
                 f"tension {g(ten['min_N'])} .. {g(ten['max_N'])} N; da {g(sma['change_per_orbit_m'])} m/orbit; "
                 f"max transverse deflection {g(summary['max_transverse_deflection']['max_m'])} m")
    lines.append(f"  commands received {cmd['received']}, rejected {cmd['rejected']}, clamped {cmd['clamped']}, "
                 f"dropped {cmd['dropped']}, lost {cmd['lost']}; real-time factor {g(summary['real_time_factor'])}")
    rec = summary.get("recovered")
    if rec:
        lines.append(f"  recovered {rec['messages']} messages from {rec['source']} into {rec['file']}"
                     + (f": {rec['reason']}" if rec.get("reason") else ""))
    health = summary.get("health")
    lines.append("  physics checks: " + ("none in this log" if health is None else str(health["level"]).upper()))
    for w in summary.get("warnings", []):
        lines.append(f"  note: {w}")
    return "\n".join(lines)


def _unique_stems(logs: list[Path]) -> list[str]:
    stems: list[str] = []
    for k, log in enumerate(logs):
        stem = log.stem or f"log{k}"
        if stem in stems:
            stem = f"{stem}_{k}"
        stems.append(stem)
    return stems


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description="Summary (summary.json) and figures (PNG) of edt_sim MCAP logs, without ROS.")
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG.mcap", help="node log(s) (sim.log_path)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="output directory (created); with several logs one sub-directory per log")
    p.add_argument("--recover", action="store_true",
                   help="rewrite a truncated log (killed run) into DIR with edt_ros.mcap_log.recover and analyse that")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show a progress bar (default: on a terminal, for logs of 20000+ messages)")
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="never show a progress bar")
    p.add_argument("--debug", action="store_true", help="show the traceback of unexpected errors")
    return p


def _mms_convergence(logs: list, out: Path) -> None:
    """The refinement study of ``edt-mms fem``, computed from the MMS logs alone."""
    from edt_dynamics.cli.mms import format_table
    from edt_dynamics.mms.plots import plot_error, plot_order

    from ..mms_score import convergence_from_logs

    try:
        study = convergence_from_logs(logs)
    except ValueError as exc:
        _error(f"MMS convergence not computed: {exc}")
        return
    _write_json(out / "fem_convergence.json", study)
    plot_error(study, out / "fem_error.png")
    plot_order(study, out / "fem_order.png")
    print("FEM manufactured-solution errors from the logs (error (69) on the logged cloud points and times):")
    print(format_table(study))
    print(f"wrote {out / 'fem_convergence.json'}, {out / 'fem_error.png'}, {out / 'fem_order.png'}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``edt-analyze``; returns the exit code (0 ok, 1 a log could not be analysed, 2 usage)."""
    args = _parser().parse_args(argv)
    from .read import LogError

    logs: list[Path] = args.logs
    several = len(logs) > 1
    stems = _unique_stems(logs)
    ok: list[tuple[Any, str]] = []
    index: list[dict[str, Any]] = []
    failed = 0
    for log, stem in zip(logs, stems, strict=True):
        out_dir = args.out / stem if several else args.out
        try:
            history, summary = analyze_log(log, out_dir, progress=args.progress, recover=args.recover)
        except LogError as exc:
            _error(str(exc))
            index.append({"log": str(log), "error": str(exc)})
            failed += 1
            continue
        except OSError as exc:  # e.g. the output directory cannot be written
            _error(f"{log}: {exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}")
            index.append({"log": str(log), "error": str(exc)})
            failed += 1
            continue
        except Exception as exc:
            if args.debug:
                raise
            _error(f"{log}: unexpected failure while analysing it ({type(exc).__name__}: {exc}); "
                   "rerun with --debug for the traceback")
            index.append({"log": str(log), "error": f"{type(exc).__name__}: {exc}"})
            failed += 1
            continue
        print(_report(summary, out_dir), flush=True)
        ok.append((history, stem))
        index.append({"log": str(log), "out": str(out_dir), "summary": str(out_dir / "summary.json")})
    if several:
        args.out.mkdir(parents=True, exist_ok=True)
        if len(ok) >= 2:
            from .plots import plot_comparison

            plot_comparison([h for h, _ in ok], [s for _, s in ok], args.out / "comparison.png")
        _write_json(args.out / "index.json", {"runs": index})
        mms_logs = [h.path for h, _ in ok if h.metadata.get("mms", {}).get("solution", "none") == "fem"]
        if len(mms_logs) >= 2:
            _mms_convergence(mms_logs, args.out)
    return 1 if failed else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
