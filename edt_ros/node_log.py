"""The simulation node's MCAP log: where it goes, what its metadata records say (no rclpy).

The file is created before the model is built, so a bad path fails early;
it is never overwritten (``FileExistsError``). Records: ``edt_sim`` (version,
node name), ``config`` (the configuration as a parameter file),
``node_settings``, ``mms``; ``segment_<k>`` at the start and at each reset
(:mod:`edt_ros.analyze.segments`); the node adds ``health`` at the end.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from edt_dynamics.config import dump_config

from . import __version__
from .mcap_log import McapLog


def _utc_now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def open_node_log(node_name: str, config, settings) -> tuple[McapLog, str]:
    """Create the log (``settings.log_path``, or ``results/edt_sim_<UTC time>.mcap``); return it and its path."""
    path = Path(settings.log_path) if settings.log_path else Path("results") / (
        "edt_sim_" + _utc_now().strftime("%Y%m%dT%H%M%SZ") + ".mcap")
    path.parent.mkdir(parents=True, exist_ok=True)
    log = McapLog(path, metadata={
        "edt_sim": {"version": __version__, "node": node_name},
        "config": {"yaml": dump_config(config)},
        "node_settings": {k: str(v) for k, v in vars(settings).items()},
        "mms": {"solution": settings.mms},
    })
    return log, str(path)


def write_segment_record(log: McapLog, runner, reason: str) -> None:
    """A ``segment_<k>`` record for the runner's current segment: where its log time starts, and why."""
    log.add_metadata(f"segment_{runner.resets}", {
        "index": str(runner.resets), "log_time_start_ns": str(runner.segment_start_ns), "reason": reason,
        "wall_time_utc": _utc_now().isoformat(timespec="seconds")})
