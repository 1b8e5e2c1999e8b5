"""Per-run trajectories of a campaign in a Zarr store (off by default: ``trajectories: true`` in the campaign).

``DIR/trajectories.zarr/<run_id>/`` holds ``t`` (n,) s, ``y`` (n, N) states in
the layout of :mod:`edt_dynamics.state` (names in the group's ``names``
attribute) and ``current`` (n,) A, chunked along time (``CHUNK`` samples), so
a user reads one run, or a window of many, without reading the rest::

    import zarr
    run = zarr.open_group("DIR/trajectories.zarr", mode="r")["r00007"]
    t, alpha = run["t"][:], run["y"][:, 20]

Each worker writes its own runs' groups (a re-run after a worker died
overwrites the half-written group). On a multi-machine cluster the store
must be on a file system every worker sees.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import zarr

STORE = "trajectories.zarr"
#: Samples per chunk along time (a chunk of y is CHUNK x N doubles).
CHUNK = 1024


def create_store(out: Path) -> str:
    """Create the root group (before any worker writes into it); returns its path."""
    path = Path(out) / STORE
    zarr.open_group(str(path), mode="a")
    return str(path)


def write_run(store: str, run_id: str, samples, model) -> None:
    """Write one run's samples (``samples.t``, ``.y``, ``.current``: a :class:`~edt_sweep.merit.Figures`) as ``run_id``."""
    group = zarr.open_group(store, mode="a").create_group(run_id, overwrite=True)
    t, y, current = np.array(samples.t), np.array(samples.y), np.array(samples.current)
    n = max(1, min(CHUNK, len(t)))
    group.create_array("t", data=t, chunks=(n,))
    group.create_array("y", data=y.reshape(len(t), -1), chunks=(n, y.shape[1] if y.ndim == 2 else 1))
    group.create_array("current", data=current, chunks=(n,))
    group.attrs["names"] = list(model.layout.names(model.tether.labels))
