"""Plots of a campaign's results: figures of merit against each swept parameter, 2-D maps, histograms.

- ``vs_<axis>.png`` for every axis: each figure of merit against the axis's
  value (a line per value of the next grid axis for a grid, points for a
  random axis); failed and invalid runs as red crosses along the bottom.
- ``map_<a>__<b>.png`` when the campaign has two grid axes or more: each
  figure over the first two (the mean over the other axes and draws).
- ``histograms.png`` when it has random axes: the drawn values and the
  figures of merit, as histograms.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: (column, label, scale): the figures drawn, in panel order.
MERITS = (
    ("alpha_max_abs_deg", "max |alpha| (deg)", 1.0),
    ("beta_max_abs_deg", "max |beta| (deg)", 1.0),
    ("da_per_orbit_mean_m", "delta a per orbit (km)", 1e-3),
    ("tension_min_N", "min tension (N)", 1.0),
    ("tension_max_N", "max tension (N)", 1.0),
    ("transverse_max_m", "max transverse deflection (m)", 1.0),
    ("slack_time_s", "slack time (s)", 1.0),
    ("core_s", "core time per run (s)", 1.0),
)


def _file_name(key: str) -> str:
    return key.replace(".", "_")


def _panels(title: str):
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5), constrained_layout=True)
    fig.suptitle(title)
    return fig, axes.ravel()


def plot_campaign(spec, table, out: Path) -> list[Path]:
    """Draw every plot of the campaign ``spec`` from its results ``table`` (pandas) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [_against(spec, table, key, out) for key in spec.axes]
    grid = list(spec.grid)
    if len(grid) >= 2:
        paths.append(_map(spec, table, grid[0], grid[1], out))
    if spec.random:
        paths.append(_histograms(spec, table, out))
    return paths


def _against(spec, table, key: str, out: Path) -> Path:
    ok, bad = table[table["status"] == "ok"], table[table["status"] != "ok"]
    others = [k for k in spec.grid if k != key]
    group = others[0] if key in spec.grid and others else None
    fig, axes = _panels(f"{spec.name}: figures of merit against {key} ({len(ok)} ok, {len(bad)} failed or invalid)")
    for ax, (col, label, scale) in zip(axes, MERITS, strict=False):
        if group is None:
            style = "o-" if key in spec.grid else "."
            frame = ok.sort_values(key)
            if key in spec.grid and len(frame) != frame[key].nunique():  # several runs per value: points
                style = "o"
            ax.plot(frame[key], frame[col] * scale, style, ms=4)
        else:
            for value, part in ok.groupby(group, sort=True):
                part = part.sort_values(key)
                ax.plot(part[key], part[col] * scale, "o-", ms=4, label=f"{group} = {value:g}"
                        if isinstance(value, float) else f"{group} = {value}")
        if len(bad):
            finite = (ok[col] * scale).dropna()
            ax.plot(bad[key], np.full(len(bad), finite.min() if len(finite) else 0.0), "rx", ms=7,
                    label="failed / invalid")
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(fontsize=7)
    path = out / f"vs_{_file_name(key)}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _map(spec, table, a: str, b: str, out: Path) -> Path:
    ok = table[table["status"] == "ok"]
    xs, ys = list(spec.grid[b]), list(spec.grid[a])
    fig, axes = _panels(f"{spec.name}: figures of merit over {a} x {b}" + (" (mean over the other axes)"
                                                                          if spec.size > len(xs) * len(ys) else ""))
    for ax, (col, label, scale) in zip(axes, MERITS, strict=False):
        grid = np.full((len(ys), len(xs)), np.nan)
        for (va, vb), part in ok.groupby([a, b]):
            grid[ys.index(va), xs.index(vb)] = part[col].mean() * scale
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys], fontsize=7)
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        ax.set_title(label, fontsize=9)
        for (i, j), v in np.ndenumerate(grid):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6, color="w")
        fig.colorbar(image, ax=ax, shrink=0.8)
    path = out / f"map_{_file_name(a)}__{_file_name(b)}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _histograms(spec, table, out: Path) -> Path:
    ok = table[table["status"] == "ok"]
    keys = [ax.key for ax in spec.random]
    columns = [(k, k, 1.0) for k in keys] + [m for m in MERITS if m[0] != "core_s"]
    ncols = 4
    nrows = -(-len(columns) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(16, 3.6 * nrows), constrained_layout=True, squeeze=False)
    fig.suptitle(f"{spec.name}: {len(table)} runs ({len(ok)} ok): drawn parameters and figures of merit")
    for ax, (col, label, scale) in zip(axes.ravel(), columns, strict=False):
        values = (table[col] if col in keys else ok[col]) * scale
        values = values[np.isfinite(values)]
        ax.hist(values, bins=min(30, max(5, len(values) // 5)), color="C0" if col in keys else "C1")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    for ax in axes.ravel()[len(columns):]:
        ax.set_visible(False)
    path = out / "histograms.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
