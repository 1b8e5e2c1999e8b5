"""Figures of the FEM refinement study, like the paper's Figs. 2 and 3."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .study import COMPONENTS  # noqa: E402

STYLE = {"u": ("o-", "C0"), "v": ("s-", "C1"), "w": ("^-", "C2")}


def finish(fig, axes, path: Path, which: str = "both") -> Path:
    """Grid and legend on every axis, then save the figure (PNG) and close it."""
    for ax in np.atleast_1d(axes):
        ax.grid(True, which=which, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_error(study: dict, path: Path) -> Path:
    """Fig. 2: RMS error vs normalised element length l_e / L = 1 / N_e, log-log, slope-4 guide."""
    h = 1.0 / np.asarray(study["elements"], dtype=float)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for c in COMPONENTS:
        marker, color = STYLE[c]
        ax.loglog(h, study[c]["error"], marker, color=color, label=c)
    # slope-4 guide through the finest u point, shifted down a decade
    ref = study["u"]["error"][-1] / 10.0
    ax.loglog(h, ref * (h / h[-1]) ** 4, "k--", lw=1, label="slope 4")
    ax.set_xticks(h)
    ax.set_xticklabels([f"1/{n}" for n in study["elements"]])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel(r"normalised element length $\ell_e / L = 1/N_e$")
    ax.set_ylabel("RMS discretisation error (m)")
    s = study["settings"]
    ax.set_title(f"FEM MMS, {s['quadrature']}-{s['quadrature_points']}, rtol={s['rtol']:g}")
    return finish(fig, ax, path)


def plot_order(study: dict, path: Path) -> Path:
    """Fig. 3: observed order of accuracy (73) vs number of elements, with the theoretical 4."""
    n = np.asarray(study["elements"])
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for c in COMPONENTS:
        marker, color = STYLE[c]
        ax.semilogx(n[1:], study[c]["order"][1:], marker, color=color, label=c, base=2)
    ax.axhline(4.0, color="k", ls="--", lw=1, label="theory (cubic Hermite)")
    ax.set_xlabel("number of elements $N_e$")
    ax.set_ylabel("observed order of accuracy $p$")
    ax.set_ylim(0, 6)
    ax.set_xticks(n[1:])
    ax.set_xticklabels([str(v) for v in n[1:]])
    return finish(fig, ax, path, which="major")
