"""What a 3-D viewer draws: frames, body boxes, the tension colour scale (numpy only, no ROS).

Frames (all published on ``/tf`` as children of ``eci``)

- ``body_a``, ``body_b``: mass centre and principal axes of each end body.
- ``edt_tether``: origin at the attachment point P_A, axes parallel to ``eci``
  (the frame of ``~/tether/points``).
- ``edt_cm``: the display frame. Origin at the centre of mass of the two
  bodies and the tether; axes of the local orbital frame of the orbit in the
  state (x radial, y along-track in the orbit plane, z orbit normal). Set it as
  the viewer's fixed frame: the system is then at the origin, the tether hangs
  along x, and float32 rendering keeps millimetres instead of the ~0.5 m it
  keeps 6,700 km from the origin of ``eci``.

Markers (``~/markers``, frame ``eci``, float64 positions)

- id 0, line strip: the tether through its sample points, each point coloured
  by its tension (blue 0 N -> red at ``tension_max``, linear; grey where
  slack, tension <= 0; see :func:`_fill`).
- ids 1, 2, boxes: bodies A and B with their attitude, sized as the uniform box
  with the body's mass and principal inertias (:func:`equivalent_box`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FRAME_ECI = "eci"
FRAME_TETHER = "edt_tether"
FRAME_BODY_A = "body_a"
FRAME_BODY_B = "body_b"
FRAME_CM = "edt_cm"

#: (parent, child) of each transform in ``/tf``, in message order.
TRANSFORMS = ((FRAME_ECI, FRAME_BODY_A), (FRAME_ECI, FRAME_BODY_B), (FRAME_ECI, FRAME_TETHER), (FRAME_ECI, FRAME_CM))

BODY_COLOURS = ((0.8, 0.8, 0.85, 1.0), (0.95, 0.75, 0.2, 1.0))


def equivalent_box(mass: float, inertia: tuple[float, float, float]) -> np.ndarray:
    """Edges (m) of the uniform box with this mass (kg) and principal inertias (kg m^2).

    From I1 = m (b^2 + c^2) / 12 etc.: a^2 = 6 (I2 + I3 - I1) / m. The triangle
    inequality the core checks keeps every edge real (a degenerate edge is 0).
    """
    i1, i2, i3 = inertia
    squares = 6.0 / mass * np.array([i2 + i3 - i1, i1 + i3 - i2, i1 + i2 - i3])
    return np.sqrt(np.maximum(squares, 0.0))


@njit(cache=True, nogil=True)
def _fill(r_A, q_A, r_B, q_B, points_rel, tension, elements, attachment_A, w_A, w_B, w_points, inv_tension_max,
          poses, points_out, colours_out):  # pragma: no cover - compiled; tests/test_cdr.py checks its output
    """Everything of the scene that moves, in one compiled call (numpy calls cost ~1 µs each here).

    ``poses`` (4, 7) gets the poses (x, y, z, qx, qy, qz, qw) of body A, body B,
    P_A (identity rotation) and the centre of mass (orbital frame); ``points_out``
    (n, 3) the points relative to P_A; ``colours_out`` (n, 4) the tension colours
    (red = min(tension / tension_max, 1), green 0.2, blue = 1 - red, alpha 1;
    grey (0.5, 0.5, 0.5) where tension <= 0). P_A = r_A + q_A p_A q_A*; the
    centre of mass weights the bodies by their masses and the tether points by
    trapezoid weights of the tether's mass; the orbital frame is the 3-1-3
    rotation RAAN, inclination, argument of latitude (omega + nu).
    """
    w, x, y, z = q_A[0], q_A[1], q_A[2], q_A[3]
    vx, vy, vz = attachment_A[0], attachment_A[1], attachment_A[2]
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    P = (r_A[0] + vx + w * tx + (y * tz - z * ty), r_A[1] + vy + w * ty + (z * tx - x * tz),
         r_A[2] + vz + w * tz + (x * ty - y * tx))
    n = tension.size
    m_points = 0.0
    c = np.zeros(3)
    for k in range(n):
        m_points += w_points[k]
        for j in range(3):
            points_out[k, j] = points_rel[j, k]
            c[j] += w_points[k] * points_rel[j, k]
        f = min(max(tension[k] * inv_tension_max, 0.0), 1.0)
        if tension[k] > 0.0:
            colours_out[k, 0], colours_out[k, 1], colours_out[k, 2] = f, 0.2, 1.0 - f
        else:
            colours_out[k, 0], colours_out[k, 1], colours_out[k, 2] = 0.5, 0.5, 0.5
        colours_out[k, 3] = 1.0
    for j in range(3):
        poses[0, j], poses[1, j], poses[2, j] = r_A[j], r_B[j], P[j]
        poses[3, j] = w_A * r_A[j] + w_B * r_B[j] + m_points * P[j] + c[j]
    for row, q in ((0, q_A), (1, q_B)):
        poses[row, 3], poses[row, 4], poses[row, 5], poses[row, 6] = q[1], q[2], q[3], q[0]
    poses[2, 3], poses[2, 4], poses[2, 5], poses[2, 6] = 0.0, 0.0, 0.0, 1.0
    # orbital frame: RAAN about z, inclination about x, argument of latitude about z
    h1, h2, h3 = elements[2] / 2, elements[3] / 2, (elements[4] + elements[5]) / 2
    a0, a3 = math.cos(h1), math.sin(h1)
    b0, b1 = math.cos(h2), math.sin(h2)
    c0, c3 = math.cos(h3), math.sin(h3)
    # (a0 + a3 k)(b0 + b1 i)(c0 + c3 k)
    p0, p1, p2, p3 = a0 * b0, a0 * b1, a3 * b1, a3 * b0
    poses[3, 6] = p0 * c0 - p3 * c3
    poses[3, 3] = p1 * c0 + p2 * c3
    poses[3, 4] = p2 * c0 - p1 * c3
    poses[3, 5] = p3 * c0 + p0 * c3


class Geometry:
    """Positions a scene needs from one sample: P_A, the centre of mass, the orbital-frame attitude.

    Parameters
    ----------
    config
        The run's :class:`edt_dynamics.parameters.SimulationConfig`.
    s
        Arc lengths of the sample points (m), from 0 to L (the centre of mass
        weights them with the trapezoidal rule).
    """

    def __init__(self, config, s: np.ndarray):
        a, b, t = config.body_a, config.body_b, config.tether
        m_tether = t.linear_density * t.length
        self.attachment_A = np.array(a.attachment, dtype=float)
        w = np.zeros(s.size)
        if s.size > 1:
            ds = np.diff(s)
            w[:-1] += ds / 2
            w[1:] += ds / 2
            w *= m_tether / w.sum()
        else:
            w[:] = m_tether
        total = a.mass + b.mass + m_tether
        self._w_A, self._w_B, self._w_points = a.mass / total, b.mass / total, w / total
        self.boxes = (equivalent_box(a.mass, a.inertia), equivalent_box(b.mass, b.inertia))

    def fill(self, sample, elements: np.ndarray, tension_max: float, poses: np.ndarray, points: np.ndarray,
             colours: np.ndarray) -> None:
        """Write the moving parts of a :class:`~edt_dynamics.diagnostics.Sample` (see :func:`_fill`)."""
        _fill(sample.r_A_N, sample.quat_A, sample.r_B_N, sample.quat_B, sample.points_rel_N, sample.tension,
              elements, self.attachment_A, self._w_A, self._w_B, self._w_points, 1.0 / tension_max,
              poses, points, colours)
