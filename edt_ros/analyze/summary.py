"""Key figures of a logged run: what ``summary.json`` holds.

SI units; angles in degrees where the key says ``_deg``. Values that the log
cannot give (a topic without messages, no diagnostics) are ``None`` (JSON
``null``); non-finite numbers are written as ``null`` too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .read import RunHistory

__all__ = ["jsonable", "summarize"]

#: Counters of the node's /diagnostics, as they appear in summary["commands"].
#: dropped: taken by the node after the run ended, not applied; lost: never reached it (sequence gaps).
COMMAND_COUNTERS = ("received", "rejected", "clamped", "timeouts", "dropped", "lost")


def _f(x: Any) -> float | None:
    """A finite float, else None."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _i(x: Any) -> int | None:
    try:
        return int(str(x))
    except (TypeError, ValueError):
        return None


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays turned into Python values and non-finite floats into None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    return obj


def _nanmin(x: np.ndarray) -> float | None:
    x = np.asarray(x, float)
    return _f(np.nanmin(x)) if x.size and np.isfinite(x).any() else None


def _nanmax(x: np.ndarray) -> float | None:
    x = np.asarray(x, float)
    return _f(np.nanmax(x)) if x.size and np.isfinite(x).any() else None


def _nanmax_abs(x: np.ndarray) -> float | None:
    x = np.abs(np.asarray(x, float))
    return _f(np.nanmax(x)) if x.size and np.isfinite(x).any() else None


def _deg(x: float | None) -> float | None:
    """Radians to degrees, None kept."""
    return None if x is None else math.degrees(x)


def _scenario(h: RunHistory) -> dict[str, Any]:
    flat, cfg = h.flat_config, h.config
    if cfg is not None:
        disc, integ = cfg.discretization, cfg.integrator
        discretization = {"method": disc.method, "num_elements": disc.num_elements,
                          "transverse_modes": disc.transverse_modes, "longitudinal_modes": disc.longitudinal_modes,
                          "longitudinal_basis": disc.longitudinal_basis, "quadrature": disc.quadrature,
                          "quadrature_points": disc.points}
        integrator = {"method": integ.method, "rtol": integ.rtol, "atol": integ.atol, "max_step_s": integ.max_step}
        current, duration = cfg.scenario.current, cfg.scenario.duration
        tether = {"length_m": cfg.tether.length, "damping_s": cfg.tether.damping, "slack": cfg.tether.slack}
        orbit = {"semi_major_axis_m": cfg.orbit.semi_major_axis, "eccentricity": cfg.orbit.eccentricity,
                 "inclination_deg": cfg.orbit.inclination_deg}
    else:  # the values as stored, where present
        discretization = {k: flat.get(f"discretization.{k}") for k in (
            "method", "num_elements", "transverse_modes", "longitudinal_modes", "longitudinal_basis", "quadrature",
            "quadrature_points")}
        integrator = {"method": flat.get("integrator.method"), "rtol": flat.get("integrator.rtol"),
                      "atol": flat.get("integrator.atol"), "max_step_s": flat.get("integrator.max_step")}
        current, duration = flat.get("scenario.current"), flat.get("scenario.duration")
        tether = {"length_m": flat.get("tether.length"), "damping_s": flat.get("tether.damping"),
                  "slack": flat.get("tether.slack")}
        orbit = {"semi_major_axis_m": flat.get("orbit.semi_major_axis"),
                 "eccentricity": flat.get("orbit.eccentricity"), "inclination_deg": flat.get("orbit.inclination_deg")}
    return {
        "num_elements": discretization["num_elements"],
        "current_A": current,
        "duration_s": duration,
        "discretization": discretization,
        "integrator": integrator,
        "tether": tether,
        "orbit": orbit,
        "mu_m3_s2": h.mu,
        "step_s": _f(h.setting("step")),
        "publish_every": _i(h.node_settings.get("publish_every")),
        "mms": h.metadata.get("mms", {}).get("solution", h.node_settings.get("mms", "none")),
        "software_version": h.version,
        "node": h.node,
    }


def orbital_period(a: float, mu: float) -> float:
    """Keplerian period 2 pi sqrt(a^3 / mu) (s) (as edt_dynamics.orbit's, without importing the compiled core)."""
    return 2.0 * math.pi * math.sqrt(a**3 / mu)


def _semi_major_axis(h: RunHistory) -> dict[str, Any]:
    o = h.orbit
    if len(o) == 0 or not np.isfinite(o.a).any():
        return {"a0_m": None, "a_end_m": None, "change_m": None, "period_s": None, "orbits": None,
                "change_per_orbit_m": None, "fit_rate_per_orbit_m": None}
    t, a = o.t, o.a
    a0 = float(a[0])
    period = orbital_period(a0, h.mu)
    elapsed = float(t[-1] - t[0])
    change = float(a[-1] - a0)
    per_orbit = change * period / elapsed if elapsed > 0 else None
    fit = float(np.polyfit(t - t[0], a, 1)[0]) * period if len(o) >= 3 and elapsed > 0 else None
    return {"a0_m": a0, "a_end_m": float(a[-1]), "change_m": change, "period_s": period,
            "orbits": elapsed / period, "change_per_orbit_m": per_orbit, "fit_rate_per_orbit_m": fit}


def _arg(x: np.ndarray, largest: bool) -> int | None:
    """Index of the largest (or smallest) finite value of ``x``, None if there is none."""
    finite = np.isfinite(x)
    if not finite.any():
        return None
    return int(np.argmax(np.where(finite, x, -np.inf)) if largest else np.argmin(np.where(finite, x, np.inf)))


def _transverse(h: RunHistory) -> dict[str, Any]:
    """Largest transverse deflection hypot(u, v), from every cloud sample (:class:`~.read.TetherExtremes`)."""
    ex = h.tether_extremes
    k = _arg(ex.deflection_max, True) if len(ex) else None
    if k is None:
        return {"max_m": None, "at_t_s": None, "at_s_m": None, "max_abs_u_m": None, "max_abs_v_m": None}
    return {"max_m": _f(ex.deflection_max[k]), "at_t_s": _f(ex.t[k]), "at_s_m": _f(ex.deflection_s[k]),
            "max_abs_u_m": _nanmax(ex.abs_u_max), "max_abs_v_m": _nanmax(ex.abs_v_max)}


def _tension(h: RunHistory) -> dict[str, Any]:
    """Tension range over the points and samples, from every cloud sample."""
    ex = h.tether_extremes
    kmin = _arg(ex.tension_min, False) if len(ex) else None
    kmax = _arg(ex.tension_max, True) if len(ex) else None
    if kmin is None or kmax is None:
        return {"min_N": None, "max_N": None, "min_at_t_s": None, "max_at_t_s": None}
    t = ex.t
    return {"min_N": _f(ex.tension_min[kmin]), "max_N": _f(ex.tension_max[kmax]),
            "min_at_t_s": _f(t[kmin]), "max_at_t_s": _f(t[kmax])}


def _diagnostics(h: RunHistory) -> tuple[dict[str, Any], dict[str, Any]]:
    last = h.diagnostics[-1] if h.diagnostics else None
    values = last.values if last else {}
    commands: dict[str, Any] = {k: _i(values.get(f"commands_{k}")) if last else None for k in COMMAND_COUNTERS}
    cmd = h.commands.value
    commands["logged"] = len(h.commands)
    commands["logged_non_finite"] = int(np.count_nonzero(~np.isfinite(cmd)))
    diag = {
        "messages": len(h.diagnostics),
        "last_sim_time_s": _f(values.get("sim_time_s")) if last else None,
        "level": last.level if last else None,
        "message": last.message if last else None,
        "last_error": values.get("last_error") if last else None,
        "real_time_factor": _f(values.get("real_time_factor")) if last else None,
        "integrator": {k: _i(values.get(k)) for k in ("steps", "residual_evaluations", "jacobians", "restarts")}
        if last else None,
    }
    return commands, diag


def _health(h: RunHistory) -> dict[str, Any] | None:
    """The physics checks of the run: the node's ``health`` metadata record if the log was finished, else the
    worst of its ``edt_sim: physics`` statuses (a killed run). None for logs written before the checks existed."""
    record = h.metadata.get("health")
    if record:
        first = {k[len("first_"):-len("_s")]: _f(v) for k, v in record.items() if k.startswith("first_")}
        extremes = {k: _f(v) for k, v in record.items() if k.startswith(("max_", "min_"))}
        return {"level": record.get("level"), "stopped": record.get("stopped") == "true",
                "checks": _i(record.get("checks")), "first": first, "extremes": extremes, "source": "metadata"}
    if not h.health:
        return None
    names = {0: "ok", 1: "warn", 2: "error"}
    worst = max(h.health, key=lambda d: d.level)
    last = h.health[-1]
    first = {k[len("first_"):-len("_s")]: _f(v) for k, v in last.values.items() if k.startswith("first_")}
    return {"level": names.get(worst.level, str(worst.level)), "stopped": None, "checks": _i(last.values.get("checks")),
            "first": first, "worst_message": worst.message, "source": "diagnostics"}


def _mean(x: np.ndarray) -> float | None:
    x = np.asarray(x, float)
    return _f(np.nanmean(x)) if x.size and np.isfinite(x).any() else None


def _environment(h: RunHistory) -> dict[str, Any]:
    """``~/environment`` figures: the current mode, sample means of the currents, ranges (SI units)."""
    from edt_ros.topics import CURRENT_MODES

    env = h.environment
    mode = env.mode[np.isfinite(env.mode)]
    return {
        "current_mode": CURRENT_MODES[int(mode[0])] if mode.size else None,
        "regulated_fraction": _mean(env.regulated),
        "collected_current_A": {"mean": _mean(env.collected), "min": _nanmin(env.collected),
                                "max": _nanmax(env.collected)},
        "mean_current_A": {"mean": _mean(env.mean)},
        "oml_current_A": {"mean": _mean(env.oml), "max": _nanmax(env.oml)},
        "emf_V": {"min": _nanmin(env.emf), "max": _nanmax(env.emf), "mean": _mean(env.emf)},
        "electron_density_m3": {"min": _nanmin(env.n_e), "max": _nanmax(env.n_e)},
        "air_density_kg_m3": {"a_min": _nanmin(env.rho_a), "a_max": _nanmax(env.rho_a),
                              "b_min": _nanmin(env.rho_b), "b_max": _nanmax(env.rho_b)},
        "drag_N": {"a_max": _nanmax(env.drag_a), "b_max": _nanmax(env.drag_b), "tether_max": _nanmax(env.drag_tether)},
        "power_W": {"lorentz_mean": _mean(env.power_lorentz), "drag_mean": _mean(env.power_drag)},
    }


def summarize(h: RunHistory) -> dict[str, Any]:
    """Key figures of a run (see the README, "Offline analysis", for the keys).

    Parameters
    ----------
    h
        The run, from :func:`edt_ros.analyze.read.read_history`.

    Returns
    -------
    dict
        JSON-ready (finite floats, ints, strings, None).
    """
    t_state = h.state_times_ns / 1e9
    duration = float(t_state[-1] - t_state[0]) if t_state.size else None
    lib, cur, tip = h.libration, h.current, h.tip
    commands, diag = _diagnostics(h)
    applied = cur.applied
    summary = {
        "log": h.path,
        "scenario": _scenario(h),
        "duration_s": duration,
        "sim_time_s": {"start": _f(t_state[0]) if t_state.size else None,
                       "end": _f(t_state[-1]) if t_state.size else None},
        "sample_counts": dict(sorted(h.topic_counts.items())),
        "libration_amplitude_deg": {"alpha": _deg(_nanmax_abs(lib.alpha)), "beta": _deg(_nanmax_abs(lib.beta))},
        "libration_rate_max_deg_s": {"alpha_dot": _deg(_nanmax_abs(lib.alpha_dot)),
                                     "beta_dot": _deg(_nanmax_abs(lib.beta_dot))},
        "tension": _tension(h),
        "semi_major_axis": _semi_major_axis(h),
        "max_transverse_deflection": _transverse(h),
        "tip_displacement_m": {"min": _nanmin(tip.w_L), "max": _nanmax(tip.w_L)},
        "current_A": {"applied_min": _nanmin(applied), "applied_max": _nanmax(applied),
                      "applied_final": _f(applied[-1]), "commanded_final": _f(cur.commanded[-1]),
                      "max_abs_applied_minus_commanded": _nanmax_abs(applied - cur.commanded)}
        if len(cur) else None,
        "commands": commands,
        "real_time_factor": diag["real_time_factor"],
        "diagnostics": diag,
        "health": _health(h),
        "warnings": list(h.warnings) + _late_warnings(h, diag, duration),
    }
    if len(h.environment):  # issue 15: only in logs with the OML current or an atmosphere
        summary["environment"] = _environment(h)
    if summary["health"] and summary["health"]["level"] not in ("ok", None):
        summary["warnings"].append(f"the run left physics ({summary['health']['level']}): first "
                                   + ", ".join(f"{k} at {v:g} s" for k, v in summary["health"]["first"].items()))
    return jsonable(summary)


def _late_warnings(h: RunHistory, diag: dict[str, Any], duration: float | None) -> list[str]:
    """Notes on figures that come from a /diagnostics message older than the last state sample."""
    t_state = h.state_times_ns / 1e9
    last = diag["last_sim_time_s"]
    if last is None:
        return ["no /diagnostics from the node: commands and real-time factor unknown"]
    if t_state.size and last < float(t_state[-1]) - 1e-6:  # sim_time_s is written with 6 decimals
        return [f"the last /diagnostics is at sim time {last:g} s, before the last sample ({float(t_state[-1]):g} s): "
                "command counters and real-time factor are as of then"]
    return []
