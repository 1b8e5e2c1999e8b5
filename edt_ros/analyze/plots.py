"""PNG figures of a logged run (matplotlib on an Agg canvas; pyplot's global state is not touched).

Each ``plot_*`` function draws one figure from a :class:`~.read.RunHistory` and
writes it to ``path``; :func:`write_plots` writes all of them into a directory
and skips (with a note) those whose topics have no messages.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from edt_dynamics.parameters import discretization_label
from edt_ros.topics import CURRENT_MODES

from .read import RunHistory, tether_in_orbital_frame
from .summary import COMMAND_COUNTERS

__all__ = [
    "PLOTS",
    "plot_comparison",
    "plot_current",
    "plot_current_profile",
    "plot_environment",
    "plot_libration",
    "plot_orbit_elements",
    "plot_tension_heatmap",
    "plot_tether_shapes",
    "write_plots",
]

DPI = 120

#: Time buckets of a line plot: above twice this many samples a line is drawn through the smallest and
#: largest sample of each bucket (min/max envelope), which looks the same at a figure width of about
#: 1000 pixels and keeps the extremes, while matplotlib's memory stays bounded for long logs.
LINE_BUCKETS = 2000


def _thin(t: np.ndarray, y: np.ndarray, buckets: int = LINE_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to the first, last, smallest and largest sample of each of ``buckets`` index ranges."""
    n = y.size
    if n <= 2 * buckets:
        return t, y
    k = -(-n // buckets)
    rows = -(-n // k)
    pad = np.full(rows * k, np.nan)
    pad[:n] = y
    grid = pad.reshape(rows, k)
    nan = np.isnan(grid)
    base = np.arange(rows) * k
    picks = np.concatenate([base, base + np.where(nan, np.inf, grid).argmin(axis=1),
                            base + np.where(nan, -np.inf, grid).argmax(axis=1), [n - 1]])
    picks = np.unique(np.minimum(picks, n - 1))
    return t[picks], y[picks]


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> None:
    fig.savefig(path, dpi=DPI)


def _time_axis(t: np.ndarray) -> tuple[float, str]:
    """Divisor and label for a time axis covering ``t`` (s): seconds, minutes or hours."""
    span = float(np.nanmax(t) - np.nanmin(t)) if t.size else 0.0
    if span <= 1800.0:
        return 1.0, "sim time t (s)"
    if span <= 6 * 3600.0:
        return 60.0, "sim time t (min)"
    return 3600.0, "sim time t (h)"


def _run_label(h: RunHistory) -> str:
    """Short description of the run for titles: log name, N_e, current, duration."""
    parts = [Path(h.path).name]
    disc = {k.split(".", 1)[1]: v for k, v in h.flat_config.items() if k.startswith("discretization.")}
    if disc:
        parts.append(discretization_label(disc))
    if h.flat_config.get("scenario.current") is not None:
        parts.append(f"i₀ = {float(h.flat_config['scenario.current']):g} A")
    t = h.state_times_ns / 1e9
    if t.size:
        a = h.orbit.a[0] if len(h.orbit) else h.flat_config.get("orbit.semi_major_axis")
        span = float(t[-1] - t[0])
        text = f"{span:g} s"
        if a:
            text += f" ({span / (2 * math.pi * math.sqrt(float(a) ** 3 / h.mu)):.3g} orbits)"
        parts.append(text)
    return ", ".join(parts)


def plot_libration(h: RunHistory, path: str | Path) -> None:
    """In-plane (alpha) and out-of-plane (beta) libration angles vs time (deg)."""
    lib = h.libration
    scale, xlabel = _time_axis(lib.t)
    fig = _figure(9.0, 5.5)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, values, name, desc, color in (
            (axes[0], lib.alpha, "α", "in-plane (toward along-track)", "C0"),
            (axes[1], lib.beta, "β", "out-of-plane (toward orbit normal)", "C1")):
        deg = np.degrees(values)
        ax.plot(*_thin(lib.t / scale, deg), color=color, lw=1.2)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(f"{name} (deg)")
        amp = np.nanmax(np.abs(deg)) if np.isfinite(deg).any() else math.nan
        ax.set_title(f"{name}: {desc}, max |{name}| = {amp:.4g}°", fontsize=10, loc="left")
        ax.grid(True, alpha=0.3)
    axes[1].set_xlabel(xlabel)
    fig.suptitle(f"Libration angles — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def plot_orbit_elements(h: RunHistory, path: str | Path) -> None:
    """Osculating elements of G_A vs time: a − a0 (m), e, I, Ω, ω (deg; I and Ω as changes from t0)."""
    o = h.orbit
    scale, xlabel = _time_axis(o.t)
    t = o.t / scale
    fig = _figure(9.0, 10.0)
    axes = fig.subplots(5, 1, sharex=True)
    inc0, raan0 = np.degrees(o.inc[0]), np.degrees(o.raan[0])
    rows = (
        (o.a - o.a[0], "a − a₀ (m)", f"semi-major axis, a₀ = {o.a[0] / 1e3:.3f} km"),
        (o.e, "e (–)", "eccentricity"),
        (np.degrees(o.inc) - inc0, "I − I₀ (deg)", f"inclination, I₀ = {inc0:.4f}°"),
        (np.degrees(o.raan) - raan0, "Ω − Ω₀ (deg)", f"right ascension of the ascending node, Ω₀ = {raan0:.4f}°"),
        (np.degrees(o.argp), "ω (deg)", "argument of periapsis (ill-conditioned for e ≪ 1)"),
    )
    for ax, (values, ylabel, title) in zip(axes, rows, strict=True):
        ax.plot(*_thin(t, values), lw=1.2)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9, loc="right")
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useMathText=True)
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(f"Osculating orbit elements of body A — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def plot_tension_heatmap(h: RunHistory, path: str | Path) -> None:
    """Tension along the tether (s, km) vs time, colour = tension (N)."""
    th = h.tether
    scale, xlabel = _time_axis(th.t)
    s_km = np.nanmean(th.s, axis=0) / 1e3  # the points do not move in a run
    fig = _figure(9.0, 4.8)
    ax = fig.subplots()
    T = th.tension.T  # (m, n): rows along s, columns in time
    if len(th) >= 2 and th.num_points >= 2:
        mesh = ax.pcolormesh(th.t / scale, s_km, T, shading="nearest", cmap="viridis")
    else:  # a single sample or point: pcolormesh needs two of each; imshow draws one cell
        mesh = ax.imshow(T, aspect="auto", origin="lower", cmap="viridis",
                         extent=(th.t[0] / scale - 0.5, th.t[-1] / scale + 0.5, s_km[0] - 0.5, s_km[-1] + 0.5))
    if len(th) >= 2 and th.num_points >= 2:  # cells are centred on the samples: clip the half cells outside
        ax.set_xlim(th.t[0] / scale, th.t[-1] / scale)
        ax.set_ylim(s_km[0], s_km[-1])
    cbar = fig.colorbar(mesh, ax=ax)
    cbar.set_label("tension T (N)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("arc length s from A (km)")
    ex = h.tether_extremes  # every cloud sample, also when only every k-th is drawn
    lo, hi = (np.fmin.reduce(ex.tension_min), np.fmax.reduce(ex.tension_max)) if len(ex) else (math.nan, math.nan)
    rng = f"{lo:.4g} … {hi:.4g} N" if np.isfinite([lo, hi]).all() else "no data"
    drawn = f"; one sample in {th.every} drawn" if th.every > 1 else ""
    ax.set_title(f"cloud points s = {', '.join(f'{v:g}' for v in s_km[:8])}{' …' if s_km.size > 8 else ''} km; "
                 f"range {rng} (all samples){drawn}", fontsize=9, loc="left")
    fig.suptitle(f"Tension along the tether — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def _snapshot_indices(n: int, count: int = 6) -> list[int]:
    """About ``count`` evenly spread sample indices out of ``n`` (first and last included)."""
    if n <= 0:
        return []
    return sorted(set(np.linspace(0, n - 1, min(count, n)).round().astype(int).tolist()))


def plot_tether_shapes(h: RunHistory, path: str | Path, count: int = 6) -> None:
    """Tether shape snapshots at about ``count`` times.

    Left and middle: the points relative to P_A in the orbital frame F_O (o1
    along-track and o2 orbit-normal offsets in m against the radial offset in
    km: the axes are not to scale, the tether is 1000 times longer than it
    swings). Right: the transverse displacements u, v in the tether frame F_E
    along the tether (deviation from the straight line P_A -> P_B direction).
    """
    t, along, normal, radial, cloud_index = tether_in_orbital_frame(h, return_index=True)
    th = h.tether
    picks = _snapshot_indices(t.size, count)
    scale, unit = _time_axis(t)
    unit = unit.split("(")[-1].rstrip(")")
    fig = _figure(12.0, 6.0)
    ax_a, ax_n, ax_d = fig.subplots(1, 3, sharey=False)
    colors = [f"C{k}" for k in range(10)]
    style = "-o" if th.num_points <= 30 else "-"  # markers on the points unless they are dense
    for c, k in enumerate(picks):
        color = colors[c % len(colors)]
        label = f"t = {t[k] / scale:.4g} {unit}"
        ax_a.plot(along[k], radial[k] / 1e3, style, color=color, ms=3, lw=1.2, label=label)
        ax_n.plot(normal[k], radial[k] / 1e3, style, color=color, ms=3, lw=1.2, label=label)
        j = cloud_index[k]
        ax_d.plot(th.u[j], th.s[j] / 1e3, style, color=color, ms=3, lw=1.2)
        ax_d.plot(th.v[j], th.s[j] / 1e3, "--", color=color, lw=1.0)
    for ax in (ax_a, ax_n, ax_d):
        ax.axvline(0.0, color="0.6", lw=0.6)
        ax.grid(True, alpha=0.3)
    ax_a.set_xlabel("along-track offset from P_A, o₁ (m)")
    ax_a.set_ylabel("radial offset from P_A, o₃ (km, up)")
    ax_a.set_title("orbital plane (not to scale)", fontsize=10)
    ax_n.set_xlabel("orbit-normal offset from P_A, o₂ (m)")
    ax_n.set_ylabel("radial offset from P_A, o₃ (km, up)")
    ax_n.set_title("out of plane (not to scale)", fontsize=10)
    ax_d.set_xlabel("u (solid), v (dashed) in F_E (m)")
    ax_d.set_ylabel("arc length s from A (km)")
    ax_d.set_title("deflection from the e₃ line", fontsize=10)
    ax_a.legend(fontsize=8, loc="best")
    fig.suptitle(f"Tether shape snapshots at the {th.num_points} cloud points (straight lines between) — "
                 f"{_run_label(h)}", fontsize=11)
    _save(fig, path)


def plot_current(h: RunHistory, path: str | Path) -> None:
    """Applied and commanded tether current vs time (A), with the commands as received.

    Drawn as steps ending at the samples: the sample at t_k holds the current applied over
    the step (t_k-1, t_k] (the node applies the last command at the start of each step).
    """
    cur, cmd = h.current, h.commands
    scale, xlabel = _time_axis(cur.t)
    fig = _figure(9.0, 4.5)
    ax = fig.subplots()
    ax.plot(*_thin(cur.t / scale, cur.commanded), drawstyle="steps-pre", lw=2.4, color="C1", alpha=0.6,
            label="commanded (after clamping)")
    ax.plot(*_thin(cur.t / scale, cur.applied), drawstyle="steps-pre", lw=1.2, color="C0", label="applied")
    if len(cmd):
        finite = np.isfinite(cmd.value)
        if finite.any():
            ax.plot(cmd.t[finite] / scale, cmd.value[finite], "k.", ms=6, label="commands as received")
        if (~finite).any():
            y0 = np.nanmin(cur.applied) if np.isfinite(cur.applied).any() else 0.0
            ax.plot(cmd.t[~finite] / scale, np.full((~finite).sum(), y0), "rx", ms=7,
                    label="non-finite commands (rejected)")
    lo, hi = ax.get_ylim()
    pad = 0.05 * max(hi - lo, 1e-3)
    ax.set_ylim(min(lo, -pad), max(hi, pad))  # zero (no electrodynamic force) always in view
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("tether current i (A), + from A to B")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    last = h.diagnostics[-1].values if h.diagnostics else {}
    counts = ", ".join(f"{k} {last.get('commands_' + k, '?')}" for k in COMMAND_COUNTERS)
    ax.set_title(f"commands: {counts}" if last else "commands: no diagnostics in the log", fontsize=10, loc="left")
    fig.suptitle(f"Tether current — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def plot_environment(h: RunHistory, path: str | Path) -> None:
    """The OML current and the air (``~/environment``) vs time: currents (A), EMF (V), densities.

    Top: collected current at the cathode, mean current along the tether,
    unregulated OML current and the commanded limit (A). Middle: motional EMF
    along +s (V). Bottom: air density at G_A and G_B (kg/m^3, log scale) and
    the tether's mean electron density n_e (m^-3, right axis).
    """
    env = h.environment
    scale, xlabel = _time_axis(env.t)
    t = env.t / scale
    fig = _figure(9.0, 9.0)
    ax_i, ax_v, ax_rho = fig.subplots(3, 1, sharex=True)
    ax_i.plot(*_thin(t, env.collected), lw=1.4, label="collected at the cathode")
    ax_i.plot(*_thin(t, env.mean), lw=1.2, label="mean along the tether")
    if np.isfinite(env.oml).any():
        ax_i.plot(*_thin(t, env.oml), lw=1.0, ls="--", label="OML, unregulated")
    if len(h.current):
        ax_i.plot(*_thin(h.current.t / scale, h.current.commanded), lw=1.0, color="0.4", ls=":",
                  drawstyle="steps-pre", label="commanded (the limit in oml mode)")
    ax_i.set_ylabel("current (A), + from A to B")
    ax_i.legend(fontsize=8, loc="best")
    ax_v.plot(*_thin(t, env.emf), lw=1.2, color="C3")
    ax_v.set_ylabel("motional EMF along +s (V)")
    for values, label in ((env.rho_a, "air at G_A"), (env.rho_b, "air at G_B")):
        if (values > 0).any():
            ax_rho.semilogy(*_thin(t, values), lw=1.2, label=label)
    ax_rho.set_ylabel("air density (kg/m³)")
    ax_ne = ax_rho.twinx()
    ax_ne.plot(*_thin(t, env.n_e), lw=1.0, color="C4", ls="--", label="n_e (right axis)")
    ax_ne.set_ylabel("electron density n_e (m⁻³)")
    lines = ax_rho.get_legend_handles_labels()[0] + ax_ne.get_legend_handles_labels()[0]
    ax_rho.legend(lines, [ln.get_label() for ln in lines], fontsize=8, loc="best")
    ax_rho.set_xlabel(xlabel)
    for ax in (ax_i, ax_v, ax_rho):
        ax.grid(True, alpha=0.3)
    mode = CURRENT_MODES[int(env.mode[0])] if np.isfinite(env.mode[0]) else "?"
    ax_i.set_title(f"current.mode: {mode}; regulator binding in {100 * np.nanmean(env.regulated):.0f} % of samples",
                   fontsize=10, loc="left")
    fig.suptitle(f"Current and environment — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def plot_current_profile(h: RunHistory, path: str | Path, count: int = 6) -> None:
    """The current i(s) along the tether (cloud field ``current``): s–t heatmap and snapshots (A).

    Snapshots: ``count - 2`` evenly spread ones and the samples with the lowest
    and highest mean over the points.
    """
    th = h.tether
    scale, xlabel = _time_axis(th.t)
    s_km = np.nanmean(th.s, axis=0) / 1e3
    fig = _figure(12.0, 4.8)
    ax_map, ax_snap = fig.subplots(1, 2, gridspec_kw={"width_ratios": (3, 2)})
    I = th.current.T  # noqa: E741 - (m, n): rows along s
    if len(th) >= 2 and th.num_points >= 2:
        mesh = ax_map.pcolormesh(th.t / scale, s_km, I, shading="nearest", cmap="magma")
        ax_map.set_xlim(th.t[0] / scale, th.t[-1] / scale)
        ax_map.set_ylim(s_km[0], s_km[-1])
    else:
        mesh = ax_map.imshow(I, aspect="auto", origin="lower", cmap="magma")
    fig.colorbar(mesh, ax=ax_map).set_label("current i (A), + from A to B")
    ax_map.set_xlabel(xlabel)
    ax_map.set_ylabel("arc length s from A (km)")
    unit = xlabel.split("(")[-1].rstrip(")")
    # evenly spread snapshots may fall an orbit apart and coincide: the extremes of the point mean go in too
    point_mean = np.nanmean(th.current, axis=1)
    extremes = {int(np.nanargmin(point_mean)): " (lowest mean)", int(np.nanargmax(point_mean)): " (highest mean)"}
    for k in sorted(set(_snapshot_indices(len(th), count - 2)) | set(extremes)):
        ax_snap.plot(th.current[k], th.s[k] / 1e3, "-", lw=1.2,
                     label=f"t = {th.t[k] / scale:.4g} {unit}{extremes.get(k, '')}")
    ax_snap.set_xlabel("current i (A)")
    ax_snap.set_ylabel("arc length s from A (km)")
    ax_snap.grid(True, alpha=0.3)
    ax_snap.legend(fontsize=8, loc="best")
    drawn = f"; one sample in {th.every} drawn" if th.every > 1 else ""
    ax_map.set_title(f"{th.num_points} cloud points{drawn}", fontsize=9, loc="left")
    fig.suptitle(f"Current profile along the tether — {_run_label(h)}", fontsize=11)
    _save(fig, path)


def orbit_average(t: np.ndarray, a: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Running mean of the semi-major axis ``a`` (m) over one orbital period 2π √(a³/μ), at the window centres.

    What the decay is once the osculating oscillation (J2: kilometres per orbit)
    is averaged out. Empty arrays when the run is shorter than a period. ``t`` in s.
    """
    if t.size < 3:
        return np.zeros(0), np.zeros(0)
    period = 2 * np.pi * math.sqrt(float(np.nanmean(a)) ** 3 / mu)
    w = int(round(period / float(np.median(np.diff(t)))))
    if w < 2 or w > t.size:
        return np.zeros(0), np.zeros(0)
    kernel = np.full(w, 1.0 / w)
    return np.convolve(t, kernel, "valid"), np.convolve(a, kernel, "valid")


def plot_comparison(histories: Sequence[RunHistory], labels: Sequence[str], path: str | Path) -> None:
    """Several runs overlaid: alpha, beta (deg), a − a0 (m) and its orbit average, the current (A) vs time.

    The current is the applied one, or with ``~/environment`` in the log the mean
    along the tether (the OML profile's: what the Lorentz force integrates).
    """
    spans = [h.state_times_ns / 1e9 for h in histories]
    scale, xlabel = _time_axis(np.concatenate([s for s in spans if s.size]) if any(s.size for s in spans)
                               else np.zeros(0))
    fig = _figure(9.0, 10.0)
    axes = fig.subplots(4, 1, sharex=True)
    for h, label in zip(histories, labels, strict=True):
        if len(h.libration):
            axes[0].plot(*_thin(h.libration.t / scale, np.degrees(h.libration.alpha)), lw=1.2, label=label)
            axes[1].plot(*_thin(h.libration.t / scale, np.degrees(h.libration.beta)), lw=1.2, label=label)
        if len(h.orbit):
            line, = axes[2].plot(*_thin(h.orbit.t / scale, h.orbit.a - h.orbit.a[0]), lw=0.8, alpha=0.5, label=label)
            t_avg, a_avg = orbit_average(h.orbit.t, h.orbit.a, h.mu)
            if t_avg.size:
                axes[2].plot(t_avg / scale, a_avg - h.orbit.a[0], lw=2.0, color=line.get_color())
        if len(h.environment):  # the OML current: the mean along the tether is what the Lorentz force sees
            axes[3].plot(*_thin(h.environment.t / scale, h.environment.mean), lw=1.2, label=label)
        elif len(h.current):
            axes[3].plot(*_thin(h.current.t / scale, h.current.applied), drawstyle="steps-pre", lw=1.2, label=label)
    axes[2].set_title("thin: osculating a; thick: its running mean over one orbital period", fontsize=9, loc="left")
    ylabels = ("α (deg)", "β (deg)", "a − a₀ (m)", "current (A): applied, or the\nmean along the tether")
    for ax, ylabel in zip(axes, ylabels, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(f"Comparison of {len(histories)} runs: libration, semi-major axis, current", fontsize=11)
    _save(fig, path)


#: File name -> (plot function, series it needs).
PLOTS = {
    "libration.png": (plot_libration, ("libration",)),
    "orbit_elements.png": (plot_orbit_elements, ("orbit",)),
    "tension_heatmap.png": (plot_tension_heatmap, ("tether",)),
    "tether_shapes.png": (plot_tether_shapes, ("tether", "body_a")),
    "current.png": (plot_current, ("current",)),
}

#: Drawn only when the log has what they show (the OML current, an atmosphere: issue 15), else not mentioned.
ENVIRONMENT_PLOTS = {
    "environment.png": (plot_environment, lambda h: len(h.environment) > 0),
    "current_profile.png": (plot_current_profile, lambda h: len(h.tether) > 0 and np.isfinite(h.tether.current).any()),
}


def write_plots(h: RunHistory, out_dir: str | Path) -> tuple[list[str], list[str]]:
    """Write every figure of :data:`PLOTS` into ``out_dir``.

    Returns
    -------
    written : list of str
        File names written.
    skipped : list of str
        One note per figure not drawn (a series it needs has no samples).
    """
    out_dir = Path(out_dir)
    written, skipped = [], []
    for name, (func, needs) in PLOTS.items():
        empty = [n for n in needs if len(getattr(h, n)) == 0]
        if empty:
            skipped.append(f"{name} not drawn: no {', '.join(empty)} samples in the log")
            continue
        func(h, out_dir / name)
        written.append(name)
    for name, (func, present) in ENVIRONMENT_PLOTS.items():
        if present(h):
            func(h, out_dir / name)
            written.append(name)
    return written, skipped
