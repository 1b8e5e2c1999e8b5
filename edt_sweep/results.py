"""A campaign's directory: its manifest, and its results table in Parquet, written as runs finish.

Layout of ``DIR`` (``edt-sweep SPEC --out DIR``)::

    campaign.json          the validated campaign (base configuration included) and its digest
    spec.yaml              the campaign file as given
    results/part-*.parquet the results table, one row per run, a part per flush
    plots/*.png            the figures of merit against the swept parameters
    trajectories.zarr/     per-run samples (only with trajectories: true)

Why Parquet: a typed, compressed, columnar table that pandas
(``pd.read_parquet(DIR / "results")``), polars
(``pl.read_parquet(DIR / "results/*.parquet")``), pyarrow and DuckDB read
directly, a directory of parts reading as one table. Each flush writes a new
part (to a temporary name, then renamed, so a part is whole or absent): a
campaign stopped at any moment keeps every row flushed, at most
:attr:`ResultStore.flush_seconds` of work is lost to a kill -9 of the client,
and ``--resume`` runs only the runs with no row. At the end the parts are
compacted into one; a row is keyed by ``run_id`` and, should a run appear
twice (``--retry-failed``, or a crash during the compaction),
:func:`read_results` keeps the last.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .merit import FIGURES
from .spec import CampaignSpec

MANIFEST = "campaign.json"
RESULTS = "results"
FORMAT = 1
_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "string": pa.string(), "bool": pa.bool_(),
          "list<float64>": pa.list_(pa.float64())}


class CampaignExists(Exception):
    """``--out`` already holds a campaign (and ``--resume`` was not given), or a different one."""


def schema(spec: CampaignSpec) -> pa.Schema:
    """Columns: identity and status, the swept values (one column per axis), the figures of merit, timings."""
    fields = [("run_id", "string"), ("index", "int64"), ("status", "string"), ("error", "string"),
              ("worker", "string")]
    fields += [(key, _axis_type(spec, key)) for key in spec.axes]
    fields += list(FIGURES) + [("core_s", "float64"), ("wall_s", "float64")]
    return pa.schema([(name, _TYPES[kind]) for name, kind in fields])


def _axis_type(spec: CampaignSpec, key: str) -> str:
    if key in spec.grid:
        values = spec.grid[key]
        if all(isinstance(v, bool) for v in values):
            return "bool"
        if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            return "int64"
        if all(isinstance(v, str) for v in values):
            return "string"
    return "float64"


class ResultStore:
    """The results table of one campaign directory (see the module docstring)."""

    flush_seconds = 5.0
    flush_rows = 200

    def __init__(self, out: str | Path, spec: CampaignSpec):
        self.out, self.spec = Path(out), spec
        self.dir = self.out / RESULTS
        self.schema = schema(spec)
        self._rows: list[dict] = []
        self._last_flush = time.monotonic()

    # -- opening -------------------------------------------------------------------------------------------
    def open(self, resume: bool) -> set[str]:
        """Check the directory for this campaign (nothing is written); returns the run ids already recorded.

        Raises
        ------
        CampaignExists
            ``DIR`` holds a campaign and ``resume`` is false, or holds a different campaign.
        """
        manifest = self.out / MANIFEST
        if not manifest.exists():
            return set()
        data = json.loads(manifest.read_text())
        if data.get("digest") != self.spec.digest():
            raise CampaignExists(f"{self.out} holds a different campaign ({data.get('name')!r}, digest "
                                 f"{data.get('digest')}; this one is {self.spec.digest()}): use a new --out")
        done = recorded(self.out)
        if not resume:
            raise CampaignExists(f"{self.out} already holds this campaign ({len(done)} of {self.spec.size} "
                                 "runs recorded): --resume to run the rest, or a new --out")
        return done

    def create(self, spec_text: str | None = None) -> None:
        """Write the manifest (and the campaign file as given) if the directory has none yet."""
        manifest = self.out / MANIFEST
        self.dir.mkdir(parents=True, exist_ok=True)
        if manifest.exists():
            return
        if spec_text is not None:
            (self.out / "spec.yaml").write_text(spec_text)
        _write_atomic(manifest, json.dumps({"format": FORMAT, "name": self.spec.name, "digest": self.spec.digest(),
                                            "runs": self.spec.size, "axes": self.spec.axes,
                                            "spec": self.spec.to_json()}, indent=1, default=str).encode())

    # -- writing -------------------------------------------------------------------------------------------
    def add(self, row: dict) -> None:
        """Take a finished run's row; flush when enough rows or time have gathered."""
        self._rows.append(row)
        if len(self._rows) >= self.flush_rows or time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the gathered rows as a new part (whole or absent)."""
        self._last_flush = time.monotonic()
        if not self._rows:
            return
        table = pa.Table.from_pylist([self._typed(r) for r in self._rows], schema=self.schema)
        self._rows = []
        number = 1 + max((int(p.stem.split("-")[1]) for p in self.dir.glob("part-*.parquet")), default=-1)
        path = self.dir / f"part-{number:05d}.parquet"
        tmp = path.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)

    def compact(self) -> None:
        """Replace the parts by one, sorted by index (the new part is written before the old ones go)."""
        self.flush()
        parts = sorted(self.dir.glob("part-*.parquet"))
        if not parts:
            return
        table = _dedup(pq.read_table(parts, schema=self.schema))
        number = int(parts[-1].stem.split("-")[1]) + 1
        path = self.dir / f"part-{number:05d}.parquet"
        tmp = path.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        for part in parts:
            part.unlink()

    def _typed(self, row: dict) -> dict:
        out = {}
        for f in self.schema:
            value = row.get(f.name)
            if value is None and pa.types.is_floating(f.type):
                value = math.nan
            out[f.name] = value
        return out


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _dedup(table: pa.Table) -> pa.Table:
    """One row per run id, the last written; sorted by index."""
    ids = table.column("run_id").to_pylist()
    last = {rid: k for k, rid in enumerate(ids)}
    keep = sorted(last.values(), key=lambda k: table.column("index")[k].as_py())
    return table.take(pa.array(keep, type=pa.int64()))


def read_table(out: str | Path) -> pa.Table:
    """The results table of a campaign directory (one row per run, by index)."""
    parts = sorted((Path(out) / RESULTS).glob("part-*.parquet"))
    if not parts:
        raise FileNotFoundError(f"{out}: no results (no {RESULTS}/part-*.parquet)")
    return _dedup(pq.read_table(parts))


def read_results(out: str | Path):
    """The results table as a pandas DataFrame (one row per run, by index)."""
    return read_table(out).to_pandas()


def recorded(out: str | Path) -> set[str]:
    """Run ids with a row in ``out``."""
    parts = sorted((Path(out) / RESULTS).glob("part-*.parquet"))
    if not parts:
        return set()
    return set(pq.read_table(parts, columns=["run_id"]).column("run_id").to_pylist())


def failed_ids(out: str | Path) -> set[str]:
    """Run ids whose last row is not ``ok``."""
    try:
        table = read_table(out)
    except FileNotFoundError:
        return set()
    return {rid for rid, st in zip(table.column("run_id").to_pylist(), table.column("status").to_pylist(), strict=True)
            if st != "ok"}


def load_manifest(out: str | Path) -> CampaignSpec:
    """The campaign recorded in ``out`` (for ``rerun`` and ``plot``)."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{out}: not a campaign directory (no {MANIFEST})")
    data = json.loads(path.read_text())
    return CampaignSpec.from_json(data["spec"])
