"""The named records the compiled kernels read, and their packed form for C callbacks.

A kernel reads the model by name (``p.EA``, ``tether.end_mass``), never by
position. Three records hold everything constant between two changes of the
current:

- :data:`ModelParams`: the tether's and bodies' parameters and the model
  options (SI units, body-axis vectors);
- :data:`FieldParams`: the magnetic dipole and the current (the one place
  the current lives while the model runs, see :class:`PackedModel`);
- :data:`TetherArrays`: the discretisation's arrays
  (:meth:`edt_dynamics.tether.discretisation.TetherDiscretisation.kernel_arrays`).

They are namedtuples, which numba compiles to plain structs: reading a field
by name costs nothing. A C callback cannot take them, so
:func:`pack` writes all three into one float64 and one int32 array, laid
out by :data:`LAYOUT` (every field's kind and slot, derived from the field
lists below), and :func:`unpack` rebuilds them from those arrays inside
compiled code (views, no copies). Adding a parameter: add it to its record,
to :data:`LAYOUT` by kind, read it in the kernel that uses it (a test checks
that pack and unpack agree on every field).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._jit import ENABLED, jit

if ENABLED:
    from numba import carray

    from ._cpointers import f64_at, i32_at

#: Parameters of the tether, the bodies and the model options (m, N, N s, kg/m, m^3/s^2, kg, kg m^2, m; flags);
#: the zonal gravity: highest degree (0 = point mass), reference radius (m) and J_n by degree (7,) (edt_dynamics.gravity);
#: cartesian_orbit: the orbit state is (r_N, v_N), not the classical elements (edt_dynamics.orbit_cartesian).
ModelParams = namedtuple("ModelParams", (
    "L", "EA", "c", "rho", "slack", "mu", "mA", "mB", "IA", "IB", "pA", "pB",
    "force_on_orbit", "tether_torques", "gravity_gradient", "osculating_frame", "cartesian_orbit",
    "zonal_degree", "zonal_radius", "zonal_J",
    # the atmosphere (edt_dynamics.atmosphere): model (0 none, 1 exponential, 2 msis), C_D A / m of A and B and
    # C_D d / rho_bar of the tether (m^2/kg), the exponential model (kg/m^3, m, m), the NRLMSIS table and its grid,
    # the air's rotation rate (rad/s) and the Sun's direction in F_N (also the ionosphere's)
    "atmosphere", "drag_A", "drag_B", "drag_T", "atm_rho_ref", "atm_h_ref", "atm_H", "atm_table", "atm_grid",
    "air_rotation", "sun_N",
))
#: Dipole strength (T m^3), Earth-fixed axis (-), Earth rotation rate (rad/s), Greenwich angle at t = 0 (rad), current (A);
#: the IGRF main field (edt_dynamics.igrf): degree (0 = the dipole), reference radius (m), g_nm, h_nm at t = 0 (T)
#: and their rates (T/s), (14, 14) each.
#: The OML current (edt_dynamics.oml): on, sigma A (S m), perimeter (m), cathode end (+1 A, -1 B), cathode bias (V);
#: the ionosphere: model (0 uniform, 1 Chapman), its densities (m^-3), peak altitude and scale height (m).
FieldParams = namedtuple("FieldParams", ("mu_M", "u_ECEF", "rotation_rate", "greenwich_angle", "current",
                                         "sh_degree", "sh_radius", "sh_g", "sh_h", "sh_g_rate", "sh_h_rate",
                                         "oml", "oml_sigma_A", "oml_perimeter", "oml_cathode", "oml_bias",
                                         "iono", "ne_uniform", "ne_day", "ne_night", "iono_h", "iono_H"))
#: The discretisation's arrays (see TetherDiscretisation.kernel_arrays). The maps are row windows
#: (edt_dynamics.tether.windows): ``*_start`` (rows,) and ``*_win`` (rows, K) of the basis (6P rows), of the test
#: rows' transpose (6P rows), of the mass matrix (n_q rows) and of the ends (7 rows: r'(0) - e3, r'(L) - e3, w(L));
#: ``end_mass_span`` and ``end_point_span`` (6, 2) bound the non-zeros of ``end_mass`` and of ``end_phi``/``end_dphi``.
TetherArrays = namedtuple("TetherArrays", (
    "n_q", "tip_row", "ends_start", "ends_win", "b_start", "b_win", "t_start", "t_win", "s", "weights",
    "end_test", "tip_scale", "end_phi", "end_dphi", "end_mass", "end_gamma", "gamma", "consistent",
    "m_start", "m_win", "end_mass_span", "end_point_span",
))

#: Every field by kind: header integers (``int``, ``bool``), float scalars, and int / float array segments.
LAYOUT = {
    "int": ("n_q", "tip_row", "n_points", "zonal_degree", "sh_degree", "atmosphere", "oml_cathode", "iono"),
    "bool": ("slack", "force_on_orbit", "tether_torques", "gravity_gradient", "osculating_frame", "consistent",
             "oml", "cartesian_orbit"),
    "float": ("L", "EA", "c", "rho", "mu", "mA", "mB", "tip_scale", "mu_M", "rotation_rate", "greenwich_angle",
              "current", "zonal_radius", "sh_radius",
              "drag_A", "drag_B", "drag_T", "atm_rho_ref", "atm_h_ref", "atm_H", "air_rotation",
              "oml_sigma_A", "oml_perimeter", "oml_bias", "ne_uniform", "ne_day", "ne_night", "iono_h", "iono_H"),
    "iarray": ("ends_start", "b_start", "t_start", "m_start", "end_mass_span", "end_point_span"),
    "farray": ("ends_win", "b_win", "t_win", "m_win", "s", "weights", "end_test", "IA", "IB", "pA", "pB",
               "u_ECEF", "end_phi", "end_dphi", "end_mass", "end_gamma", "gamma", "zonal_J", "sh_g", "sh_h",
               "sh_g_rate", "sh_h_rate", "atm_table", "atm_grid", "sun_N"),
}

_Slots = namedtuple("_Slots", [name for kind in LAYOUT.values() for name in kind])
#: Slot of every field within its kind (header integers and flags share one numbering, before the segments)
SLOT = _Slots(*[k for kind in LAYOUT.values() for k in range(len(kind))])
_N_HEADER_INTS = len(LAYOUT["int"]) + len(LAYOUT["bool"])
_BOOL0 = len(LAYOUT["int"])  # flags follow the integers in the header
_ISEG = _N_HEADER_INTS  # then (start, length) of every int segment, then of every float segment
_FSEG = _ISEG + 2 * len(LAYOUT["iarray"])
_HEADER = _FSEG + 2 * len(LAYOUT["farray"])
_N_FLOATS = len(LAYOUT["float"])


def _values(params: ModelParams, field: FieldParams, tether: TetherArrays) -> dict:
    values = {**params._asdict(), **field._asdict(), **tether._asdict()}
    values["n_points"] = np.size(tether.s)
    return values


def pack(params: ModelParams, field: FieldParams, tether: TetherArrays) -> tuple[np.ndarray, np.ndarray]:
    """The records as ``(fb float64, ib int32)`` in the layout :func:`unpack` reads.

    Fields not named in :data:`LAYOUT` are an error, so a new parameter cannot be dropped silently.
    """
    values = _values(params, field, tether)
    missing = set(values) - {name for kind in LAYOUT.values() for name in kind}
    if missing:
        raise ValueError(f"record fields without a place in records.LAYOUT: {sorted(missing)}")
    header = np.zeros(_HEADER, dtype=np.int64)
    for k, name in enumerate(LAYOUT["int"]):
        header[k] = int(values[name])
    for k, name in enumerate(LAYOUT["bool"]):
        header[_BOOL0 + k] = bool(values[name])
    ints = [np.asarray(values[name], dtype=np.int64).ravel() for name in LAYOUT["iarray"]]
    floats = [np.asarray(values[name], dtype=float).ravel() for name in LAYOUT["farray"]]
    start = _HEADER
    for k, a in enumerate(ints):
        header[_ISEG + 2 * k: _ISEG + 2 * k + 2] = start, a.size
        start += a.size
    start = _N_FLOATS
    for k, a in enumerate(floats):
        header[_FSEG + 2 * k: _FSEG + 2 * k + 2] = start, a.size
        start += a.size
    ib = np.concatenate([header, *ints]).astype(np.int32)
    fb = np.concatenate([np.array([values[name] for name in LAYOUT["float"]], dtype=float), *floats])
    return fb, ib


@jit
def _int(ib, slot):
    return np.int64(ib[slot])


@jit
def _flag(ib, slot):
    return ib[_BOOL0 + slot] != 0


@jit
def _iarr(ib, slot):
    o = ib[_ISEG + 2 * slot]
    return ib[o:o + ib[_ISEG + 2 * slot + 1]]


@jit
def _farr(fb, ib, slot):
    o = ib[_FSEG + 2 * slot]
    return fb[o:o + ib[_FSEG + 2 * slot + 1]]


if ENABLED:
    @jit
    def _fview(fb, ib, slot, shape):
        """Float segment ``slot`` as an array of ``shape``, made on its address (valid while ``fb`` lives).

        numba's reshape of a slice calls a C helper: ten of them were most of
        an unpack's 1.1 us, a twentieth of a residual at N_e = 32.
        """
        return carray(f64_at(np.int64(fb.ctypes.data) + 8 * np.int64(ib[_FSEG + 2 * slot])), shape)

    @jit
    def _iview(ib, slot, shape):
        """Int segment ``slot`` as an array of ``shape`` (as :func:`_fview`)."""
        return carray(i32_at(np.int64(ib.ctypes.data) + 4 * np.int64(ib[_ISEG + 2 * slot])), shape)
else:
    def _fview(fb, ib, slot, shape):
        return _farr(fb, ib, slot).reshape(shape)

    def _iview(ib, slot, shape):
        return _iarr(ib, slot).reshape(shape)


@jit
def _rows(fb, ib, slot, n):
    """A float segment of ``n`` rows (row windows: its width is its length over n)."""
    return _fview(fb, ib, slot, (n, ib[_FSEG + 2 * slot + 1] // n))


@jit
def _sh(fb, ib, slot):
    """A (14, 14) coefficient table ``[n, m]`` of the IGRF main field."""
    return _fview(fb, ib, slot, (14, 14))


@jit
def _table(fb, ib):
    """The NRLMSIS table ``[altitude, latitude, right ascension]``, its shape from ``atm_grid`` (n_h, n_lat, n_ra)."""
    grid = _farr(fb, ib, SLOT.atm_grid)
    return _fview(fb, ib, SLOT.atm_table, (int(grid[2]), int(grid[5]), int(grid[6])))


@jit
def unpack(fb, ib):
    """``(ModelParams, FieldParams, TetherArrays)`` from the arrays of :func:`pack` (views into them)."""
    n_q, P = _int(ib, SLOT.n_q), _int(ib, SLOT.n_points)
    params = ModelParams(
        L=fb[SLOT.L], EA=fb[SLOT.EA], c=fb[SLOT.c], rho=fb[SLOT.rho], slack=_flag(ib, SLOT.slack),
        mu=fb[SLOT.mu], mA=fb[SLOT.mA], mB=fb[SLOT.mB], IA=_farr(fb, ib, SLOT.IA), IB=_farr(fb, ib, SLOT.IB),
        pA=_farr(fb, ib, SLOT.pA), pB=_farr(fb, ib, SLOT.pB), force_on_orbit=_flag(ib, SLOT.force_on_orbit),
        tether_torques=_flag(ib, SLOT.tether_torques), gravity_gradient=_flag(ib, SLOT.gravity_gradient),
        osculating_frame=_flag(ib, SLOT.osculating_frame), cartesian_orbit=_flag(ib, SLOT.cartesian_orbit),
        zonal_degree=_int(ib, SLOT.zonal_degree),
        zonal_radius=fb[SLOT.zonal_radius], zonal_J=_farr(fb, ib, SLOT.zonal_J),
        atmosphere=_int(ib, SLOT.atmosphere), drag_A=fb[SLOT.drag_A], drag_B=fb[SLOT.drag_B], drag_T=fb[SLOT.drag_T],
        atm_rho_ref=fb[SLOT.atm_rho_ref], atm_h_ref=fb[SLOT.atm_h_ref], atm_H=fb[SLOT.atm_H],
        atm_table=_table(fb, ib), atm_grid=_farr(fb, ib, SLOT.atm_grid), air_rotation=fb[SLOT.air_rotation],
        sun_N=_farr(fb, ib, SLOT.sun_N),
    )
    field = FieldParams(
        mu_M=fb[SLOT.mu_M], u_ECEF=_farr(fb, ib, SLOT.u_ECEF), rotation_rate=fb[SLOT.rotation_rate],
        greenwich_angle=fb[SLOT.greenwich_angle], current=fb[SLOT.current], sh_degree=_int(ib, SLOT.sh_degree),
        sh_radius=fb[SLOT.sh_radius], sh_g=_sh(fb, ib, SLOT.sh_g), sh_h=_sh(fb, ib, SLOT.sh_h),
        sh_g_rate=_sh(fb, ib, SLOT.sh_g_rate), sh_h_rate=_sh(fb, ib, SLOT.sh_h_rate),
        oml=_flag(ib, SLOT.oml), oml_sigma_A=fb[SLOT.oml_sigma_A], oml_perimeter=fb[SLOT.oml_perimeter],
        oml_cathode=_int(ib, SLOT.oml_cathode), oml_bias=fb[SLOT.oml_bias], iono=_int(ib, SLOT.iono),
        ne_uniform=fb[SLOT.ne_uniform], ne_day=fb[SLOT.ne_day], ne_night=fb[SLOT.ne_night], iono_h=fb[SLOT.iono_h],
        iono_H=fb[SLOT.iono_H],
    )
    tether = TetherArrays(
        n_q=n_q, tip_row=_int(ib, SLOT.tip_row),
        ends_start=_iarr(ib, SLOT.ends_start), ends_win=_rows(fb, ib, SLOT.ends_win, 7),
        b_start=_iarr(ib, SLOT.b_start), b_win=_rows(fb, ib, SLOT.b_win, 6 * P),
        t_start=_iarr(ib, SLOT.t_start), t_win=_rows(fb, ib, SLOT.t_win, 6 * P),
        s=_farr(fb, ib, SLOT.s), weights=_farr(fb, ib, SLOT.weights),
        end_test=_fview(fb, ib, SLOT.end_test, (n_q, 3)), tip_scale=fb[SLOT.tip_scale],
        end_phi=_fview(fb, ib, SLOT.end_phi, (2, 3, P)),
        end_dphi=_fview(fb, ib, SLOT.end_dphi, (2, 3, P)),
        end_mass=_fview(fb, ib, SLOT.end_mass, (2, 3, n_q)),
        end_gamma=_fview(fb, ib, SLOT.end_gamma, (2, 3)),
        gamma=_fview(fb, ib, SLOT.gamma, (n_q, 3)), consistent=_flag(ib, SLOT.consistent),
        m_start=_iarr(ib, SLOT.m_start), m_win=_rows(fb, ib, SLOT.m_win, n_q),
        end_mass_span=_iview(ib, SLOT.end_mass_span, (6, 2)), end_point_span=_iview(ib, SLOT.end_point_span, (6, 2)),
    )
    return params, field, tether


class PackedModel:
    """The packed records of one model, and the one place its current lives.

    ``fb`` and ``ib`` are built once; changing :attr:`current` writes its
    slot in place, so every path (Python residual, C callback, Jacobian)
    reads the same value.
    """

    def __init__(self, params: ModelParams, field: FieldParams, tether: TetherArrays):
        self.fb, self.ib = pack(params, field, tether)

    @property
    def current(self) -> float:
        """Tether current i (A)."""
        return float(self.fb[SLOT.current])

    @current.setter
    def current(self, amperes: float) -> None:
        self.fb[SLOT.current] = amperes
