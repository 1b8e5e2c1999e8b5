"""Figures of the AMM studies: exactness (like the paper's Fig. 4) and conditioning (Sec. IV)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..mms.plots import STYLE, finish  # noqa: E402
from ..mms.study import COMPONENTS  # noqa: E402


def plot_exactness(study: dict, path: Path) -> Path:
    """Fig. 4: error of the u, v, w generalised coordinates vs quadrature points, log-log."""
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for c in COMPONENTS:
        marker, color = STYLE[c]
        ax.loglog(study["points"], study[c]["relative"], marker, color=color, label=c)
    s = study["settings"]
    ax.set_xlabel("quadrature points over the tether")
    ax.set_ylabel("max |C - C*| / amplitude")
    ax.set_title(f"AMM MMS exactness, N_T={s['transverse_modes']}, N_L={s['longitudinal_modes']}, "
                 f"{s['longitudinal_basis']}, {s['quadrature']}", fontsize=9)
    return finish(fig, ax, path)


def plot_conditioning(study: dict, path: Path) -> Path:
    """Condition number and run cost vs N_L, one line per longitudinal basis; open marks: unbounded runs."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    n = study["modes"]
    for k, name in enumerate(study["bases"]):
        rows = study["by_basis"][name]
        color = f"C{k}"
        ax1.semilogy(n, rows["condition_number"], "o-", color=color, label=name)
        ax2.semilogy(n, rows["wall_s"], "o-", color=color, label=name)
        bad = [i for i, ok in enumerate(rows["bounded"]) if not ok]
        ax2.semilogy([n[i] for i in bad], [rows["wall_s"][i] for i in bad], "x", color="k", ms=10)
    ax1.set_xlabel("longitudinal modes $N_L$")
    ax1.set_ylabel("2-norm condition number")
    ax1.set_title("longitudinal mass matrix, rows (41) + (40)", fontsize=9)
    ax2.set_xlabel("longitudinal modes $N_L$")
    ax2.set_ylabel("wall time of the run (s)")
    ax2.set_title(f"default scenario, {study['settings']['duration_s']:g} s (x: not bounded)", fontsize=9)
    return finish(fig, (ax1, ax2), path)
