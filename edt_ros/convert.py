"""Core state -> ROS messages. Frames and field layouts are documented in the README.

- ``eci``: Earth-centred inertial frame F_N of the core (x, y, z = n1, n2, n3).
- ``edt_tether``: origin at the tether attachment point P_A, axes parallel to
  ``eci``; the tether cloud is expressed there (float64 fields, so positions
  keep sub-millimetre precision whatever the orbit radius).
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Header

from edt_dynamics.frames import dcm_to_quat

FRAME_ECI = "eci"
FRAME_TETHER = "edt_tether"

#: Per-point fields of ``~/tether/points`` (all FLOAT64).
CLOUD_FIELDS = ("x", "y", "z", "s", "u", "v", "w", "tension", "strain")
_CLOUD_DTYPE = np.dtype([(name, "<f8") for name in CLOUD_FIELDS])
_POINT_FIELDS = [PointField(name=name, offset=8 * k, datatype=PointField.FLOAT64, count=1)
                 for k, name in enumerate(CLOUD_FIELDS)]


def stamp(t: float) -> Time:
    """Sim time (s) as a ROS time stamp."""
    sec = math.floor(t)
    nsec = min(int(round((t - sec) * 1e9)), 999_999_999)
    return Time(sec=int(sec), nanosec=nsec)


def time_ns(t: float) -> int:
    """Sim time (s) in integer nanoseconds (MCAP log time)."""
    return int(round(t * 1e9))


def header(t: float, frame: str) -> Header:
    return Header(stamp=stamp(t), frame_id=frame)


def clock(t: float) -> Clock:
    return Clock(clock=stamp(t))


def pose(t: float, r_N: np.ndarray, C_NB: np.ndarray) -> PoseStamped:
    """Pose of a body's mass centre and axes in ``eci`` (m; quaternion body -> eci)."""
    msg = PoseStamped(header=header(t, FRAME_ECI))
    p = msg.pose.position
    p.x, p.y, p.z = (float(v) for v in r_N)
    q = dcm_to_quat(C_NB)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(v) for v in q)
    return msg


def named(t: float, names: list[str], values, rates=None) -> JointState:
    """Named scalars: ``position`` holds the values, ``velocity`` their rates (NaN if none), ``effort`` NaN.

    All three arrays are always filled: with a trailing empty float64 array
    the Jazzy rmw pads the serialized message beyond its CDR size, which
    strict readers (rosbags) reject.
    """
    n = len(names)
    nan = [math.nan] * n
    return JointState(header=header(t, ""), name=list(names), position=[float(v) for v in values],
                      velocity=nan if rates is None else [float(v) for v in rates], effort=nan)


def tether_cloud(t: float, points_rel_N: np.ndarray, s: np.ndarray, displacement: np.ndarray,
                 tension: np.ndarray, strain: np.ndarray) -> PointCloud2:
    """The tether as a cloud in ``edt_tether`` (positions relative to P_A, eci axes)."""
    n = s.size
    data = np.empty(n, dtype=_CLOUD_DTYPE)
    data["x"], data["y"], data["z"] = points_rel_N
    data["s"] = s
    data["u"], data["v"], data["w"] = displacement
    data["tension"], data["strain"] = tension, strain
    buf = array.array("B")
    buf.frombytes(data.tobytes())
    msg = PointCloud2(
        header=header(t, FRAME_TETHER), height=1, width=n, is_bigendian=False,
        point_step=_CLOUD_DTYPE.itemsize, row_step=_CLOUD_DTYPE.itemsize * n, is_dense=True,
        fields=_POINT_FIELDS,
    )
    msg.data = buf
    return msg


def cloud_to_array(msg: PointCloud2) -> np.ndarray:
    """Inverse of :func:`tether_cloud` (structured array with :data:`CLOUD_FIELDS`)."""
    return np.frombuffer(bytes(msg.data), dtype=_CLOUD_DTYPE, count=msg.width)


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def diagnostics(t: float, name: str, level: bytes, message: str, values: dict) -> DiagnosticArray:
    """One status (``level``: :data:`OK`, :data:`WARN` or :data:`ERROR`) with key/value pairs."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id="edt_sim",
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    return DiagnosticArray(header=header(t, ""), status=[status])
