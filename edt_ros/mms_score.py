"""Score manufactured-solution runs from their MCAP logs alone (no ROS needed).

A node run with ``sim.mms: fem`` logs the tether cloud (u, v, w at the cloud
points) at every step and the full configuration. From those, the error (69)
is computed with the same function as the in-process study
(:func:`edt_dynamics.mms.study.rms_errors`); with the settings of
``config/mms_fem.yaml`` (cloud on the 201-point grid, 64 steps over 2 pi s)
the grid is the study's, so the numbers agree with ``edt-mms fem``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from edt_dynamics.config import load_config
from edt_dynamics.mms import SOLUTIONS
from edt_dynamics.mms.study import COMPONENTS, observed_orders, rms_errors

from .topics import topic_names

CLOUD_TOPIC = topic_names()["cloud"]
_FIELDS = ("x", "y", "z", "s", "u", "v", "w", "tension", "strain")


def log_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of a log (name -> string map)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def log_config(meta: dict):
    """The :class:`SimulationConfig` stored in a log's ``config`` metadata record."""
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "config.yaml"
        f.write_text(meta["config"]["yaml"])
        return load_config(f)


def _cloud_fields(msg) -> np.ndarray:
    """(n, 9) float64 array of the cloud's fields, decoded from the raw point bytes."""
    data = np.frombuffer(bytes(msg.data), dtype="<f8")
    return data.reshape(msg.width, len(_FIELDS))


def score_log(path: str | Path) -> dict:
    """RMS errors of u, v, w of an MMS log against the manufactured solution.

    Returns
    -------
    dict
        ``num_elements``, ``error`` ({u, v, w} in m), ``samples`` (times used,
        t = 0 excluded as in the study), ``points`` per sample.

    Raises
    ------
    ValueError
        The log is not an MMS run (``sim.mms`` was "none") or has no tether cloud.
    """
    from .mcap_log import read_log

    meta = log_metadata(path)
    name = meta.get("mms", {}).get("solution", "none")
    if name not in SOLUTIONS:
        raise ValueError(f"{path} is not a manufactured-solution run (start the node with sim.mms: fem or amm)")
    config = log_config(meta)
    clouds = read_log(path).get(CLOUD_TOPIC, [])
    samples = [(t_ns * 1e-9, _cloud_fields(msg)) for t_ns, msg in clouds if t_ns > 0]
    if not samples:
        raise ValueError(f"{path} has no tether cloud samples after t = 0")
    times = np.array([t for t, _ in samples])
    s = samples[0][1][:, 3]
    displacements = np.array([f[:, 4:7].T for _, f in samples])  # (n_t, 3, n_s)
    error = rms_errors(SOLUTIONS[name](config), times, s, displacements)
    return {"solution": name, "num_elements": config.discretization.num_elements, "error": error,
            "samples": int(times.size), "points": int(s.size)}


def convergence_from_logs(paths: list[str | Path]) -> dict:
    """The refinement table of several MMS logs (sorted by N_e), in the layout of ``edt-mms fem``."""
    scored = sorted(((score_log(p), str(p)) for p in paths), key=lambda r: r[0]["num_elements"])
    scores = [r for r, _ in scored]
    elements = [r["num_elements"] for r in scores]
    if len(set(elements)) != len(elements):
        raise ValueError(f"two logs have the same number of elements: {elements}")
    out: dict = {"elements": elements, "logs": [p for _, p in scored]}
    for c in COMPONENTS:
        err = [r["error"][c] for r in scores]
        ratio, order = observed_orders(elements, err)
        out[c] = {"error": err, "ratio": ratio, "order": order}
    config = log_config(log_metadata(scored[0][1]))
    out["settings"] = {"source": "MCAP logs", "samples": [r["samples"] for r in scores],
                       "points": [r["points"] for r in scores], "rtol": config.integrator.rtol,
                       "atol": config.integrator.atol, "integrator": config.integrator.method,
                       "quadrature": config.discretization.quadrature,
                       "quadrature_points": config.discretization.points}
    return out
