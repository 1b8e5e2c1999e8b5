"""Initial states (the defaults of docs/model/paper-notes.md): Keplerian elements, bodies aligned with F_O.

At t = 0 both end bodies have their axes aligned with F_O and spin with the
orbit rate about o2; the tether lies along e3, at rest in F_E, either
unstretched or with the quasi-static gravity-gradient strain, and F_E starts
at the libration angles and rates ``scenario.initial_*`` (default 0: along o3).
"""

from __future__ import annotations

import math

import numpy as np

from . import state as S
from .frames import dcm_to_quat
from .orbit import orbit_kinematics, position_velocity_N


def initial_elements(cfg) -> np.ndarray:
    """``(a, e, Omega, I, omega, nu)`` from the config (m, -, rad)."""
    o = cfg.orbit
    return np.array([
        o.semi_major_axis, o.eccentricity, math.radians(o.raan_deg), math.radians(o.inclination_deg),
        math.radians(o.arg_periapsis_deg), math.radians(o.true_anomaly_deg),
    ])


def initial_libration(cfg) -> tuple[float, float, float, float]:
    """``(alpha, beta, alpha_dot, beta_dot)`` at t = 0 from ``scenario.initial_*`` (rad, rad/s)."""
    sc = cfg.scenario
    return (math.radians(sc.initial_alpha_deg), math.radians(sc.initial_beta_deg),
            sc.initial_alpha_rate, sc.initial_beta_rate)


def initial_globals(cfg, libration=None) -> np.ndarray:
    """The 24 global states at t = 0 (``libration`` default: :func:`initial_libration`)."""
    y = np.zeros(S.N_GLOBAL)
    elements = initial_elements(cfg)
    kin = orbit_kinematics(elements, cfg.environment.mu)
    if cfg.model.orbit_state == "cartesian":  # (r_N, v_N) of the same orbit (docs/model/orbit-state.md)
        y[S.ORBIT] = np.concatenate(position_velocity_N(elements, cfg.environment.mu))
    else:
        y[S.ORBIT] = elements
    q = dcm_to_quat(kin.C_ON.T)  # body axes = F_O axes
    w = np.array([0.0, kin.h / kin.r**2, 0.0])
    y[S.QUAT_A], y[S.OMEGA_A] = q, w
    y[S.QUAT_B], y[S.OMEGA_B] = q, w
    y[S.LIBRATION_STATE] = initial_libration(cfg) if libration is None else libration
    return y


def gravity_gradient_field(cfg):
    """Quasi-static stretch of a radial tether, as ``fields(s) -> (6, n)``.

    Tension from the tidal acceleration 3 n^2 x of the tether mass above s
    and of body B: ``T(s) = 3 n^2 [m_B (L + |p_A3| + |p_B3|) + rho (L^2 - s^2) / 2]``,
    strain T / EA, w = integral of the strain. Good to a few per cent, which
    is all it needs to be: it only removes most of the start-up transient.
    """
    kin = orbit_kinematics(initial_elements(cfg), cfg.environment.mu)
    n2 = (kin.h / kin.r**2) ** 2
    L, rho, EA = cfg.tether.length, cfg.tether.linear_density, cfg.tether.axial_stiffness
    lever = L + abs(cfg.body_a.attachment[2]) + abs(cfg.body_b.attachment[2])
    k = 3.0 * n2 / EA
    mB = cfg.body_b.mass

    def fields(s):
        s = np.asarray(s, dtype=float)
        out = np.zeros((6, s.size))
        out[2] = k * (mB * lever * s + 0.5 * rho * (L * L * s - s**3 / 3.0))
        out[5] = k * (mB * lever + 0.5 * rho * (L * L - s * s))
        return out

    return fields


def initial_state(model) -> np.ndarray:
    """Full state vector at t = 0 for the physical (non-MMS) scenario."""
    cfg = model.config
    y = np.zeros(model.layout.size)
    y[: S.N_GLOBAL] = initial_globals(cfg)
    if cfg.scenario.initial_tether == "stretched":
        y[model.layout.q] = model.tether.fit(gravity_gradient_field(cfg))
    return y
