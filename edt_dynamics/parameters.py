"""Validated, frozen parameter objects for the EDT model.

Every physical quantity of the paper's Table 1 and every default that
``docs/model/paper-notes.md`` fixes lives here, in SI units unless the field name
says otherwise (``*_deg``, ``*_nT``). Each field carries its allowed range, its
units and a description as dataclass metadata; the same metadata drives the
validation below, the YAML loader (``edt_dynamics.config``) and, later, the ROS
parameter descriptors, so a range is written once.

A bad value raises :class:`ParameterError` naming the field and the allowed
range, e.g. ``tether.length = -1.0 is out of range: must be > 0 (m)``.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar

from numpy import bool_ as np_bool


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type, or outside its allowed range.

    Attributes
    ----------
    key : str
        Dotted name of the offending parameter (``section.field``).
    """

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{key}{message}")

    def with_prefix(self, prefix: str) -> ParameterError:
        """Return the same error with ``prefix.`` prepended to its key."""
        err = ParameterError.__new__(ParameterError)
        err.key = f"{prefix}.{self.key}"
        ValueError.__init__(err, f"{prefix}.{self.args[0]}")
        return err


#: Years covered by IGRF-14 (models 1900.0 to 2025.0, secular variation to 2030.0)
IGRF_FIRST_YEAR, IGRF_END_YEAR = 1900, 2030


def epoch_datetime(text: str) -> datetime.datetime:
    """An ISO 8601 UTC date-time (``2026-12-18T00:00:00Z``) as an aware datetime; ParameterError if it is not one."""
    try:
        when = datetime.datetime.fromisoformat(text.replace("Z", "+00:00").replace("z", "+00:00"))
    except ValueError:
        raise ParameterError("epoch", f" = {text!r} is not an ISO 8601 date-time (e.g. 2026-12-18T00:00:00Z)") from None
    if when.tzinfo is None:
        raise ParameterError("epoch", f" = {text!r} must give its time zone (UTC: end it with Z)")
    return when.astimezone(datetime.timezone.utc)


def param(
    default: Any,
    *,
    doc: str,
    units: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
) -> Any:
    """Declare a dataclass field with its range, units and description."""
    meta = dict(doc=doc, units=units, gt=gt, ge=ge, lt=lt, le=le, choices=choices, length=length)
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


def describe_range(meta: dict) -> str:
    """Human-readable allowed range of a field, e.g. ``> 0 and <= 1 (m)``."""
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    parts = []
    for key, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if meta.get(key) is not None:
            parts.append(f"{sym} {meta[key]:g}")
    text = " and ".join(parts) if parts else "finite"
    return f"{text} ({meta['units']})" if meta.get("units") else text


def _check_number(name: str, value: Any, meta: dict, want_int: bool) -> float:
    if isinstance(value, (bool, np_bool)) or not isinstance(value, numbers.Real):
        kind = "an integer" if want_int else "a number"
        raise ParameterError(name, f" = {value!r} must be {kind}, {describe_range(meta)}")
    if want_int and not float(value).is_integer():
        raise ParameterError(name, f" = {value!r} must be an integer")
    if not math.isfinite(value):
        raise ParameterError(name, f" = {value!r} must be finite, {describe_range(meta)}")
    bad = (
        (meta["gt"] is not None and not value > meta["gt"])
        or (meta["ge"] is not None and not value >= meta["ge"])
        or (meta["lt"] is not None and not value < meta["lt"])
        or (meta["le"] is not None and not value <= meta["le"])
    )
    if bad:
        raise ParameterError(name, f" = {value!r} is out of range: must be {describe_range(meta)}")
    return value


class Validated:
    """Mixin: validate every field against its metadata after construction."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            meta = f.metadata
            if "doc" not in meta:
                continue
            value = getattr(self, f.name)
            if meta["choices"] is not None:
                if value not in meta["choices"]:
                    raise ParameterError(
                        f.name, f" = {value!r} is not allowed: must be {describe_range(meta)}"
                    )
            elif isinstance(f.default, tuple):
                if not isinstance(value, (list, tuple)) or len(value) != meta["length"]:
                    raise ParameterError(
                        f.name, f" = {value!r} must be a list of {meta['length']} numbers"
                    )
                for k, item in enumerate(value):
                    _check_number(f"{f.name}[{k}]", item, meta, want_int=False)
                object.__setattr__(self, f.name, tuple(float(v) for v in value))
            elif isinstance(f.default, str):
                if not isinstance(value, str):
                    raise ParameterError(f.name, f" = {value!r} must be a string")
            elif isinstance(f.default, bool):
                if not isinstance(value, (bool, np_bool)):
                    raise ParameterError(f.name, f" = {value!r} must be true or false")
                object.__setattr__(self, f.name, bool(value))
            elif isinstance(f.default, int):
                object.__setattr__(self, f.name, int(_check_number(f.name, value, meta, True)))
            elif isinstance(f.default, float):
                object.__setattr__(self, f.name, float(_check_number(f.name, value, meta, False)))
        self._check_consistency()

    def _check_consistency(self) -> None:
        """Cross-field checks; sections override this."""


@dataclass(frozen=True)
class TetherParameters(Validated):
    """The flexible, conducting tether (Table 1)."""

    length: float = param(20_000.0, gt=0.0, units="m", doc="Unstretched length L")
    youngs_modulus: float = param(70e9, gt=0.0, units="N/m^2", doc="Modulus of elasticity E")
    diameter: float = param(1e-3, gt=0.0, le=0.1, units="m", doc="Unstretched diameter d")
    linear_density: float = param(
        0.0025, gt=0.0, units="kg/m", doc="Unstretched linear mass density rho_bar"
    )
    damping: float = param(
        0.06, ge=0.0, units="s", doc="Kelvin-Voigt structural damping constant c, eq. (20)"
    )
    slack: bool = param(
        True, doc="The tether cannot push: compressive tension is clipped to zero "
        "(false = the paper's eq. (20) as written, which allows compression)",
    )
    drag_coefficient: float = param(
        2.2, ge=0.0, le=10.0, doc="Drag coefficient C_D of the tether across the flow, on the area d per unit "
        "length (with atmosphere.model; docs/model/equations.md#atmospheric-drag)",
    )

    @property
    def area(self) -> float:
        """Cross-section area A = pi d^2 / 4 (m^2)."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def axial_stiffness(self) -> float:
        """EA (N); about 54,978 N for Table 1."""
        return self.youngs_modulus * self.area


@dataclass(frozen=True)
class EndBodyParameters(Validated):
    """A rigid end body: mass, principal inertias and tether attachment point."""

    mass: float = param(500.0, gt=0.0, units="kg", doc="Mass")
    inertia: tuple = param(
        (300.0, 400.0, 200.0), gt=0.0, length=3, units="kg m^2",
        doc="Principal centroidal inertias diag(I1, I2, I3) in the body frame",
    )
    attachment: tuple = param(
        (0.0, 0.0, 1.0), length=3, units="m",
        doc="Attachment vector p from the mass centre to the tether point, body frame",
    )
    drag_area: float = param(2.0, ge=0.0, le=1000.0, units="m^2",
                             doc="Area A the body presents to the flow (with atmosphere.model; attitude-independent)")
    drag_coefficient: float = param(2.2, ge=0.0, le=10.0, doc="Drag coefficient C_D of the body on drag_area")

    def _check_consistency(self) -> None:
        i1, i2, i3 = self.inertia
        if i1 > i2 + i3 or i2 > i1 + i3 or i3 > i1 + i2:
            raise ParameterError(
                "inertia", f" = {self.inertia!r} violates the triangle inequality of a rigid body"
            )


@dataclass(frozen=True)
class OrbitParameters(Validated):
    """Initial osculating classical elements of G_A (the defaults of docs/model/paper-notes.md)."""

    semi_major_axis: float = param(6_778_137.0, gt=6_471_200.0, lt=5e7, units="m",
                                   doc="Semi-major axis a")
    eccentricity: float = param(
        0.001, ge=0.0, lt=0.5,
        doc="Eccentricity e; >= 1e-4 with model.orbit_state: classical (Gauss's equations are singular at 0)",
    )
    inclination_deg: float = param(
        51.6, ge=0.0, le=180.0, units="deg",
        doc="Inclination I; > 0 and < 180 with model.orbit_state: classical (Gauss's equations are singular there)",
    )
    raan_deg: float = param(0.0, ge=-360.0, le=360.0, units="deg",
                            doc="Right ascension of the ascending node Omega")
    arg_periapsis_deg: float = param(0.0, ge=-360.0, le=360.0, units="deg",
                                     doc="Argument of periapsis omega")
    true_anomaly_deg: float = param(0.0, ge=-360.0, le=360.0, units="deg", doc="True anomaly nu")

    def _check_consistency(self) -> None:
        perigee = self.semi_major_axis * (1.0 - self.eccentricity)
        if perigee < 6_471_200.0:
            raise ParameterError(
                "eccentricity", f" = {self.eccentricity!r} puts perigee at {perigee:.0f} m, "
                "inside 100 km altitude"
            )


@dataclass(frozen=True)
class EnvironmentParameters(Validated):
    """Earth: gravity, rotation and the tilted dipole of eq. (23) (docs/model/paper-notes.md)."""

    mu: float = param(3.986004418e14, gt=0.0, units="m^3/s^2", doc="Gravitational parameter")
    earth_radius: float = param(6_371_200.0, gt=0.0, units="m", doc="IGRF reference radius")
    rotation_rate: float = param(7.2921159e-5, ge=0.0, units="rad/s", doc="Earth rotation rate")
    greenwich_angle: float = param(0.0, ge=-7.0, le=7.0, units="rad",
                                   doc="Greenwich angle at t = 0")
    igrf_g10_nT: float = param(-29350.0, ge=-1e5, le=1e5, units="nT",
                               doc="IGRF degree-1 coefficient g10 (IGRF-14, epoch 2025.0)")
    igrf_g11_nT: float = param(-1410.3, ge=-1e5, le=1e5, units="nT",
                               doc="IGRF degree-1 coefficient g11 (IGRF-14, epoch 2025.0)")
    igrf_h11_nT: float = param(4545.5, ge=-1e5, le=1e5, units="nT",
                               doc="IGRF degree-1 coefficient h11 (IGRF-14, epoch 2025.0)")
    magnetic_field: bool = param(True, doc="Include the geomagnetic field (Lorentz force)")
    gravity: str = param(
        "point_mass", choices=("point_mass", "j2", "zonal"),
        doc="Earth's gravity: point_mass (the paper's -mu r / r^3); j2; or zonal, J2..J_zonal_degree "
        "(EGM2008, edt_dynamics.gravity; docs/model/equations.md#zonal-gravity)",
    )
    zonal_degree: int = param(6, ge=2, le=6, doc="Highest zonal degree n of J_n with gravity: zonal")
    gravity_radius: float = param(6_378_136.3, gt=6e6, lt=7e6, units="m",
                                  doc="Reference radius of the zonal coefficients (EGM2008)")
    field_degree: int = param(
        1, ge=1, le=13,
        doc="Degree of the geomagnetic field: 1 = the tilted dipole of eq. (23) from igrf_*_nT (no epoch), "
        "or the IGRF-14 spherical-harmonic main field at the epoch (docs/model/equations.md#igrf-main-field)",
    )
    epoch: str = param(
        "", doc="UTC date and time of sim t = 0, ISO 8601 (e.g. 2026-12-18T00:00:00Z); empty = none (the paper "
        "profile: free greenwich_angle, dipole from igrf_*_nT). With an epoch the Greenwich angle is the IAU 1982 "
        "GMST of the epoch and the field is IGRF-14 at the epoch with linear secular variation",
    )

    def _check_consistency(self) -> None:
        if self.epoch:
            when = epoch_datetime(self.epoch)  # raises on a malformed date
            if not IGRF_FIRST_YEAR <= when.year < IGRF_END_YEAR:
                raise ParameterError("epoch", f" = {self.epoch!r} is outside IGRF-14: must be in "
                                     f"[{IGRF_FIRST_YEAR}, {IGRF_END_YEAR})")
            if self.greenwich_angle != 0.0:
                raise ParameterError("greenwich_angle", f" = {self.greenwich_angle!r} must be 0 with an epoch "
                                     "(the Greenwich angle is then the epoch's sidereal time)")
        elif self.field_degree > 1:
            raise ParameterError("field_degree", f" = {self.field_degree} needs an epoch (environment.epoch)")


@dataclass(frozen=True)
class CurrentParameters(Validated):
    """How the tether current is set: commanded (the paper), or collected by the bare tether (OML).

    docs/model/equations.md#bare-tether-oml-current. With ``mode: oml`` the
    commanded current (``scenario.current``, the node's ``~/current_cmd``) is
    the limit of a series regulator at the cathode; its sign is not used (a
    bare tether without a power supply carries the current its EMF drives).
    """

    mode: str = param(
        "commanded", choices=("commanded", "oml"),
        doc="commanded: the uniform current scenario.current (the paper's model); oml: the bare tether's "
        "orbital-motion-limited current profile i(s) from the motional EMF, the plasma density and the tether's "
        "resistance, limited in magnitude by the commanded current (a series regulator at the cathode)",
    )
    conductivity: float = param(3.5e7, gt=0.0, le=1e9, units="S/m",
                                doc="Electrical conductivity sigma of the tether (aluminium alloy: 3.5e7)")
    cathode_end: str = param(
        "a", choices=("a", "b"),
        doc="The end body with the electron emitter (hollow cathode); collection starts at the other end. "
        "a: the current flows from A to B (+s), when the EMF drives it that way",
    )
    cathode_bias: float = param(20.0, ge=0.0, le=1e4, units="V", doc="Potential drop Delta V_C of the cathode")
    ionosphere: str = param(
        "chapman", choices=("chapman", "uniform"),
        doc="Electron density: chapman, a Chapman layer whose peak follows the Sun (needs environment.epoch); "
        "uniform: electron_density everywhere",
    )
    electron_density: float = param(5e11, gt=0.0, le=1e14, units="m^-3", doc="n_e of ionosphere: uniform")
    peak_density_day: float = param(1e12, gt=0.0, le=1e14, units="m^-3",
                                    doc="Chapman layer: peak density with the Sun at the zenith")
    peak_density_night: float = param(1e11, gt=0.0, le=1e14, units="m^-3",
                                      doc="Chapman layer: peak density on the night side")
    peak_altitude: float = param(300e3, ge=100e3, le=800e3, units="m", doc="Chapman layer: altitude of the peak")
    scale_height: float = param(60e3, ge=5e3, le=500e3, units="m", doc="Chapman layer: scale height H")

    def _check_consistency(self) -> None:
        if self.peak_density_night > self.peak_density_day:
            raise ParameterError("peak_density_night", f" = {self.peak_density_night!r} exceeds "
                                 f"peak_density_day = {self.peak_density_day!r}")


@dataclass(frozen=True)
class AtmosphereParameters(Validated):
    """The neutral atmosphere and drag on the bodies and the tether (docs/model/equations.md#atmospheric-drag)."""

    model: str = param(
        "none", choices=("none", "exponential", "msis"),
        doc="none: no drag (the paper); exponential: rho_ref exp(-(h - h_ref) / H); msis: NRLMSIS 2.1 (pymsis) "
        "at the epoch with f107, f107a, ap, tabulated when the model is built (needs environment.epoch)",
    )
    f107: float = param(150.0, ge=50.0, le=400.0, units="sfu", doc="msis: daily F10.7 of the previous day")
    f107a: float = param(150.0, ge=50.0, le=400.0, units="sfu", doc="msis: 81-day centred mean of F10.7")
    ap: float = param(15.0, ge=0.0, le=400.0, doc="msis: daily Ap index")
    density: float = param(3.725e-12, gt=0.0, le=1e-3, units="kg/m^3",
                           doc="exponential: density at reference_altitude (Vallado Table 8-4, 400 km)")
    reference_altitude: float = param(400e3, ge=100e3, le=2000e3, units="m",
                                      doc="exponential: reference altitude h_ref above the WGS 84 ellipsoid")
    scale_height: float = param(58515.0, ge=1e3, le=1e6, units="m", doc="exponential: scale height H")


@dataclass(frozen=True)
class DiscretizationParameters(Validated):
    """How the tether PDE (17) is discretised and its integrals evaluated.

    ``fem``: cubic Hermite elements, eqs. (46)-(66), the quadrature rule
    applied per element. ``amm``: assumed modes, eqs. (29)-(45), the rule
    applied once over the whole tether.
    """

    method: str = param("fem", choices=("fem", "amm"),
                        doc="Tether discretisation: finite elements, or assumed modes (Sec. II.B)")
    num_elements: int = param(10, ge=1, le=1024, doc="Number of finite elements N_e (fem)")
    transverse_modes: int = param(3, ge=1, le=64, doc="Number of transverse sine modes N_T, eqs. (43)-(44) (amm)")
    longitudinal_modes: int = param(3, ge=1, le=24, doc="Number of longitudinal modes N_L (amm)")
    longitudinal_basis: str = param(
        "orthonormal", choices=("orthonormal", "monomial"),
        doc="Longitudinal modes (amm): the paper's monomials (s/L)^j of eq. (45), ill-conditioned for large "
        "N_L (Sec. IV); or an orthonormal basis of the same polynomial space",
    )
    quadrature: str = param(
        "gauss", choices=("gauss", "simpson"),
        doc="Quadrature: Gauss-Legendre, or the paper's composite Simpson rule",
    )
    quadrature_points: int = param(
        0, ge=0, le=4097,
        doc="Points per element (fem) or over the whole tether (amm); 0 = the rule's default "
        "(fem: gauss 5, simpson 101; amm: gauss max(32, 4 max(N_T, N_L)), simpson 101)",
    )

    def _check_consistency(self) -> None:
        n = self.quadrature_points
        if self.quadrature == "simpson" and n and (n < 3 or n % 2 == 0):
            raise ParameterError("quadrature_points", f" = {n} must be odd and >= 3 for simpson")
        if self.quadrature == "gauss" and self.method == "fem" and n > 64:
            raise ParameterError("quadrature_points", f" = {n} is out of range: must be <= 64 for gauss with fem")

    @property
    def points(self) -> int:
        """Quadrature points actually used (per element for fem, in total for amm)."""
        if self.quadrature_points:
            return self.quadrature_points
        if self.method == "amm" and self.quadrature == "gauss":  # resolve the highest mode's oscillation
            return max(32, 4 * max(self.transverse_modes, self.longitudinal_modes))
        return {"gauss": 5, "simpson": 101}[self.quadrature]


def discretization_label(values: dict) -> str:
    """Short description of a discretisation from its fields (missing ones tolerated, e.g. old logs).

    ``"FEM N_e = 10"`` or ``"AMM N_T = 8, N_L = 6 (orthonormal)"``.
    """
    if values.get("method", "fem") == "amm":
        return (f"AMM N_T = {values.get('transverse_modes')}, N_L = {values.get('longitudinal_modes')} "
                f"({values.get('longitudinal_basis')})")
    return f"FEM N_e = {values.get('num_elements')}"


@dataclass(frozen=True)
class IntegratorParameters(Validated):
    """Stiff time integration settings."""

    method: str = param(
        "ida", choices=("ida", "scipy-bdf", "scipy-radau"),
        doc="ida: SUNDIALS IDA, residual form M q'' = f, structured border-and-band LU (fast); "
        "scipy-*: solve_ivp on the explicit form, dense FD Jacobian (reference)",
    )
    rtol: float = param(1e-8, ge=1e-14, le=1e-2, doc="Relative tolerance")
    atol: float = param(1e-8, ge=1e-14, le=1.0, doc="Absolute tolerance (SI units of each state)")
    max_step: float = param(0.0, ge=0.0, units="s", doc="Largest step; 0 = unbounded")


@dataclass(frozen=True)
class ScenarioParameters(Validated):
    """Run-level settings: current, duration, initial tether state."""

    current: float = param(1.0, ge=-100.0, le=100.0, units="A",
                           doc="Tether current i; positive flows from A to B (+s direction)")
    duration: float = param(5553.6, ge=0.0, units="s", doc="Simulated time (about one orbit)")
    output_interval: float = param(10.0, gt=0.0, units="s", doc="Spacing of stored samples")
    initial_tether: str = param(
        "stretched", choices=("stretched", "unstretched"),
        doc="stretched: quasi-static gravity-gradient strain; unstretched: u = v = w = 0",
    )
    # The tether frame F_E starts tilted from F_O by these angles, the tether's shape in F_E as above and the
    # bodies aligned with F_O (docs/model/frames-and-state.md); campaigns draw them (config/sweeps/).
    initial_alpha_deg: float = param(0.0, gt=-90.0, lt=90.0, units="deg",
                                     doc="In-plane libration angle alpha at t = 0")
    initial_beta_deg: float = param(0.0, gt=-90.0, lt=90.0, units="deg",
                                    doc="Out-of-plane libration angle beta at t = 0")
    initial_alpha_rate: float = param(0.0, ge=-0.1, le=0.1, units="rad/s",
                                      doc="Libration rate d(alpha)/dt at t = 0")
    initial_beta_rate: float = param(0.0, ge=-0.1, le=0.1, units="rad/s",
                                     doc="Libration rate d(beta)/dt at t = 0")


@dataclass(frozen=True)
class ModelParameters(Validated):
    """Switches for parts of the model (all on for the paper's full model).

    Turning parts off is for verification: with ``tether_force_on_orbit`` off the
    orbit of A is Keplerian; with both torque switches off the end bodies are
    torque-free rigid bodies.
    """

    orbit_state: str = param(
        "classical", choices=("classical", "cartesian"),
        doc="State of A's orbit. classical: the paper's osculating elements with Gauss's equations (7)-(12), "
        "singular at e = 0 and I = 0; cartesian: position and velocity in F_N with eq. (1), no singularity "
        "(docs/model/orbit-state.md); both with the exact osculating frame rates of model.orbital_frame: osculating",
    )
    tether_force_on_orbit: bool = param(
        True, doc="Disturbance a_D = T(0,t)/m_A on A's orbit, eqs. (1), (7)-(12)"
    )
    tether_torques: bool = param(True, doc="Tether torques p_A x T(0) and -p_B x T(L), eqs. (3)-(4)")
    gravity_gradient_torque: bool = param(
        True, doc="First-order gravity-gradient torques on A and B, eqs. (3)-(4)"
    )
    orbital_frame: str = param(
        "osculating", choices=("osculating", "paper"),
        doc="osculating: F_O's rates with the disturbance terms r a_D2 / h about o3 and a_D1 / r in the rate, "
        "from the element rates (docs/model/end-coupling.md; the derivative of the o3 rate is left out); "
        "paper: the Keplerian rates of eqs. (5)-(6), which leak energy under the tether force",
    )
    end_coupling: str = param(
        "consistent", choices=("consistent", "paper"),
        doc="Forces between tether and end bodies. consistent: the reactions of the discretised tether's "
        "constrained end rows, which conserve momentum and energy (docs/model/end-coupling.md); "
        "paper: the pointwise tensions T(0, t), T(L, t) of eqs. (1)-(4), (16)",
    )


@dataclass(frozen=True)
class HealthParameters(Validated):
    """When a run is said to leave physics (:mod:`edt_dynamics.health`, docs/model/health.md).

    Each check has a warning and an error threshold; ``policy`` says what an
    error does. A slack stretch or a brief large rate can be physics (a
    current pulse, a release): warnings report them, errors mean the run is
    not to be trusted.
    """

    check_interval: float = param(30.0, gt=0.0, le=3600.0, units="s",
                                  doc="Sim time between health checks (also the step of the energy-balance integral)")
    slack_warn: float = param(0.0, ge=0.0, le=1.0, doc="Warn when more than this fraction of the tether is slack")
    slack_error: float = param(0.5, ge=0.0, le=1.0, doc="Error when more than this fraction of the tether is slack")
    body_rate_warn: float = param(0.05, gt=0.0, units="rad/s", doc="Warn when |omega_A| or |omega_B| exceeds this")
    body_rate_error: float = param(0.5, gt=0.0, units="rad/s", doc="Error when |omega_A| or |omega_B| exceeds this")
    tension_error: float = param(
        235.0, gt=0.0, units="N",
        doc="Error when the tension exceeds this (default: the breaking load of a 1 mm aluminium wire, ~300 MPa)")
    libration_warn_deg: float = param(45.0, gt=0.0, le=90.0, units="deg", doc="Warn when |alpha| or |beta| exceeds this")
    energy_warn: float = param(
        1e-6, gt=0.0, doc="Warn when |E - E0 - W| exceeds this fraction of |E0| (W: work of the current minus the "
        "damping loss since the start)")
    energy_error: float = param(1e-5, gt=0.0, doc="Error when |E - E0 - W| exceeds this fraction of |E0|")
    policy: str = param("report", choices=("report", "stop"),
                        doc="report: warn and go on; stop: an error ends the run with an IntegrationError")

    def _check_consistency(self) -> None:
        for low, high in (("slack_warn", "slack_error"), ("body_rate_warn", "body_rate_error"),
                          ("energy_warn", "energy_error")):
            if getattr(self, low) > getattr(self, high):
                raise ParameterError(low, f" = {getattr(self, low)} exceeds {high} = {getattr(self, high)}")


@dataclass(frozen=True)
class SimulationConfig:
    """The whole model configuration: one frozen object per YAML section."""

    tether: TetherParameters = field(default_factory=TetherParameters)
    body_a: EndBodyParameters = field(default_factory=EndBodyParameters)
    body_b: EndBodyParameters = field(
        default_factory=lambda: EndBodyParameters(
            mass=50.0, inertia=(30.0, 40.0, 20.0), attachment=(0.0, 0.0, -0.1), drag_area=0.5
        )
    )
    orbit: OrbitParameters = field(default_factory=OrbitParameters)
    environment: EnvironmentParameters = field(default_factory=EnvironmentParameters)
    discretization: DiscretizationParameters = field(default_factory=DiscretizationParameters)
    integrator: IntegratorParameters = field(default_factory=IntegratorParameters)
    scenario: ScenarioParameters = field(default_factory=ScenarioParameters)
    model: ModelParameters = field(default_factory=ModelParameters)
    health: HealthParameters = field(default_factory=HealthParameters)
    current: CurrentParameters = field(default_factory=CurrentParameters)
    atmosphere: AtmosphereParameters = field(default_factory=AtmosphereParameters)

    SECTIONS: ClassVar[tuple[str, ...]] = (
        "tether", "body_a", "body_b", "orbit", "environment",
        "discretization", "integrator", "scenario", "model", "health", "current", "atmosphere",
    )

    #: Ranges of the orbit that the classical elements need (Gauss's equations divide by e and sin I)
    CLASSICAL_ORBIT: ClassVar[dict] = {"eccentricity": dict(ge=1e-4), "inclination_deg": dict(gt=0.0, lt=180.0)}

    def __post_init__(self) -> None:
        """Checks across sections: the orbit the orbit state can carry, the frame rates it has; the
        Sun-dependent models need a date."""
        if self.model.orbit_state == "classical":
            for name, limits in self.CLASSICAL_ORBIT.items():
                value = getattr(self.orbit, name)
                meta = {"gt": None, "ge": None, "lt": None, "le": None, "units": "deg" if name.endswith("_deg") else "",
                        **limits}
                try:
                    _check_number(name, value, meta, want_int=False)
                except ParameterError:
                    raise ParameterError(f"orbit.{name}", f" = {value!r} is out of range with model.orbit_state: "
                                         f"classical: must be {describe_range(meta)} (Gauss's equations are "
                                         "singular there; model.orbit_state: cartesian takes it)") from None
        elif self.model.orbital_frame != "osculating":
            raise ParameterError("model.orbital_frame", f" = {self.model.orbital_frame!r} needs model.orbit_state: "
                                 "classical (the cartesian state's frame rates are the exact osculating ones)")
        if not self.environment.epoch:
            if self.current.mode == "oml" and self.current.ionosphere == "chapman":
                raise ParameterError("current.ionosphere", " = 'chapman' needs an epoch (environment.epoch): "
                                     "its peak follows the Sun")
            if self.atmosphere.model == "msis":
                raise ParameterError("atmosphere.model", " = 'msis' needs an epoch (environment.epoch)")

    def replace(self, **sections: dict) -> SimulationConfig:
        """Return a copy with some fields of some sections changed.

        Example: ``cfg.replace(discretization={"num_elements": 32})``.
        """
        updates = {}
        for name, changes in sections.items():
            if name not in self.SECTIONS:
                raise ParameterError(name, f" is not a section: must be one of {self.SECTIONS}")
            current = getattr(self, name)
            allowed = {f.name for f in dataclasses.fields(current)}
            for key in changes:
                if key not in allowed:
                    raise ParameterError(f"{name}.{key}", f" is not a parameter of '{name}': allowed are {sorted(allowed)}")
            try:
                updates[name] = dataclasses.replace(current, **changes)
            except ParameterError as err:
                raise err.with_prefix(name) from None
            except TypeError as err:
                raise ParameterError(name, f": {err}") from None
        return dataclasses.replace(self, **updates)

    def to_dict(self) -> dict:
        """Nested plain dict (sections -> fields), lists for vectors."""
        out = {}
        for name in self.SECTIONS:
            sec = dataclasses.asdict(getattr(self, name))
            out[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in sec.items()}
        return out
