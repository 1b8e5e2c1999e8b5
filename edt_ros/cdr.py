"""Serialized (CDR) form of the node's fixed-layout messages, refilled in place every sample.

Building an rclpy message and calling ``serialize_message`` costs 5-20 µs per
message (rosbags' ``serialize_cdr`` for ``/tf`` and ``~/markers`` more): for
the ten messages of a sample 0.37-1.0 ms against 0.03-0.07 ms here, which
would add 32-104 % to the node's wall time (``benchmarks/bench.py``).
But the layout of these messages never changes during a run: the frame ids,
JointState names and cloud size are fixed, only the stamp and the float64
values move. So each message is laid out once into a buffer (CDR, as
rmw_fastrtps_cpp writes it: little-endian XCDR1, encapsulation header
``00 01 00 00``, every primitive aligned to its size counted from the end of
that header), its float64 fields are numpy views into the buffer, and a sample
writes the values into the views and the stamp at its offset, then copies the
buffer out as ``bytes`` (what ``Publisher.publish`` and the log take).

The bytes equal ``serialize_message`` of the same message except in the
alignment padding, which the rmw leaves uninitialised (it holds whatever was on
the heap) and this module writes as zeros, as rosbags and mcap-ros2-support do
(tests/test_cdr.py checks both, for every message type here). ``/tf`` and
``~/markers`` have no rclpy type here (no tf2_msgs wheel): their bytes equal
rosbags' ``serialize_cdr`` of the messages rosbags decodes from them.
"""

from __future__ import annotations

import struct

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian, no options
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
FLOAT64 = 8  # sensor_msgs/PointField.FLOAT64


class _Layout:
    """Appends CDR primitives to a buffer and returns where each one starts."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def _align(self, size: int) -> int:
        self.buf += bytes(-(len(self.buf) - len(ENCAPSULATION)) % size)
        return len(self.buf)

    def u8(self, value: int) -> None:
        self.buf.append(value)

    def u32(self, value: int) -> None:
        self._align(4)
        self.buf += _U32.pack(value)

    def i32(self, value: int) -> None:
        self._align(4)
        self.buf += _I32.pack(value)

    def stamp(self) -> int:
        at = self._align(4)
        self.buf += bytes(_STAMP.size)
        return at

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"  # the length counts the terminating NUL
        self.u32(len(data))
        self.buf += data

    def float64s(self, count: int) -> int:
        """Room for ``count`` float64 (zeros); a sequence's length word goes first, see :meth:`sequence`."""
        at = self._align(8)
        self.buf += bytes(8 * count)
        return at

    def float32s(self, count: int) -> int:
        """Room for ``count`` float32 (zeros)."""
        at = self._align(4)
        self.buf += bytes(4 * count)
        return at

    def sequence(self, count: int) -> int:
        """A float64 sequence of ``count`` elements: the length word, then the elements."""
        self.u32(count)
        return self.float64s(count)

    def header(self, frame_id: str) -> int:
        """std_msgs/Header (stamp, frame_id); returns the stamp's offset."""
        at = self.stamp()
        self.string(frame_id)
        return at


class Serialized:
    """One message in serialized form: :meth:`to_bytes` after writing the values into :attr:`fields`.

    Attributes
    ----------
    fields : dict of str to ndarray
        float64 views into the buffer (writing into them changes the message).
    """

    def __init__(self, layout: _Layout, stamp_at: int | tuple[int, ...],
                 fields: dict[str, tuple[int, tuple[int, ...]] | tuple[int, tuple[int, ...], str]]):
        self._buf = layout.buf
        self._stamps = (stamp_at,) if isinstance(stamp_at, int) else tuple(stamp_at)
        self.fields = {name: self._view(*spec) for name, spec in fields.items()}

    def _view(self, offset: int, shape: tuple[int, ...], dtype: str = "<f8") -> np.ndarray:
        return np.frombuffer(self._buf, dtype, int(np.prod(shape)), offset).reshape(shape)

    def to_bytes(self, sec: int, nanosec: int) -> bytes:
        """The message stamped ``sec``, ``nanosec`` (a copy: the next sample may refill the buffer)."""
        for at in self._stamps:
            _STAMP.pack_into(self._buf, at, sec, nanosec)
        return bytes(self._buf)


def clock() -> Serialized:
    """rosgraph_msgs/Clock: only the stamp."""
    layout = _Layout()
    return Serialized(layout, layout.stamp(), {})


def pose_stamped(frame_id: str) -> Serialized:
    """geometry_msgs/PoseStamped; field ``pose`` = position x, y, z, orientation x, y, z, w."""
    layout = _Layout()
    stamp_at = layout.header(frame_id)
    return Serialized(layout, stamp_at, {"pose": (layout.float64s(7), (7,))})


def joint_state(frame_id: str, names: list[str]) -> Serialized:
    """sensor_msgs/JointState with these names; fields ``position``, ``velocity``, ``effort``."""
    if not names:  # an empty trailing float64 array is padded differently by the rmw (see convert.named)
        raise ValueError("a serialized JointState needs at least one name")
    layout = _Layout()
    stamp_at = layout.header(frame_id)
    layout.u32(len(names))
    for name in names:
        layout.string(name)
    n = len(names)
    fields = {key: (layout.sequence(n), (n,)) for key in ("position", "velocity", "effort")}
    return Serialized(layout, stamp_at, fields)


def point_cloud(frame_id: str, field_names: tuple[str, ...], width: int) -> Serialized:
    """sensor_msgs/PointCloud2, one row of ``width`` points of FLOAT64 fields; field ``points`` (width, fields)."""
    layout = _Layout()
    stamp_at = layout.header(frame_id)
    point_step = 8 * len(field_names)
    layout.u32(1)  # height
    layout.u32(width)
    layout.u32(len(field_names))
    for k, name in enumerate(field_names):  # sensor_msgs/PointField: name, offset, datatype, count
        layout.string(name)
        layout.u32(8 * k)
        layout.u8(FLOAT64)
        layout.u32(1)
    layout.u8(0)  # is_bigendian
    layout.u32(point_step)
    layout.u32(point_step * width)  # row_step
    layout.u32(point_step * width)  # data: a uint8 sequence, so no alignment of its own
    data_at = len(layout.buf)
    layout.buf += bytes(point_step * width)
    layout.u8(1)  # is_dense
    return Serialized(layout, stamp_at, {"points": (data_at, (width, len(field_names)))})


def tf_message(frames: list[tuple[str, str]]) -> Serialized:
    """tf2_msgs/TFMessage of one transform per ``(parent, child)`` frame pair, all with the same stamp.

    Field ``transforms`` (n, 7): translation x, y, z, then rotation x, y, z, w of each transform.
    """
    layout = _Layout()
    layout.u32(len(frames))
    stamps, rows = [], []
    for parent, child in frames:  # geometry_msgs/TransformStamped: header, child_frame_id, transform
        stamps.append(layout.header(parent))
        layout.string(child)
        rows.append(layout.float64s(7))
    fields = {f"transform{k}": (at, (7,)) for k, at in enumerate(rows)}
    return Serialized(layout, tuple(stamps), fields)


#: visualization_msgs/Marker.type values used here
CUBE, LINE_STRIP = 1, 4


def _marker(layout: _Layout, frame_id: str, ns: str, marker_id: int, marker_type: int, n_points: int) -> tuple:
    """One visualization_msgs/Marker (action ADD, lifetime 0, no texture or mesh); returns its offsets.

    Returns ``(stamp, pose, scale, color, points, colors)`` offsets: pose 7 float64
    (position, orientation x y z w), scale 3 float64, color 4 float32 (r g b a),
    ``n_points`` points (3 float64 each) and as many colours (4 float32 each).
    """
    stamp_at = layout.header(frame_id)
    layout.string(ns)
    layout.i32(marker_id)
    layout.i32(marker_type)
    layout.i32(0)  # action ADD
    pose_at = layout.float64s(7)
    scale_at = layout.float64s(3)
    color_at = layout.float32s(4)
    layout.i32(0)  # lifetime.sec: 0 = forever
    layout.u32(0)  # lifetime.nanosec
    layout.u8(0)  # frame_locked
    layout.u32(n_points)
    points_at = layout.float64s(3 * n_points)
    layout.u32(n_points)
    colors_at = layout.float32s(4 * n_points)
    layout.string("")  # texture_resource
    layout.header("")  # texture (sensor_msgs/CompressedImage): header, format, data
    layout.string("")
    layout.u32(0)
    layout.u32(0)  # uv_coordinates
    layout.string("")  # text
    layout.string("")  # mesh_resource
    layout.string("")  # mesh_file: filename, data
    layout.u32(0)
    layout.u8(0)  # mesh_use_embedded_materials
    return stamp_at, pose_at, scale_at, color_at, points_at, colors_at


def marker_array(frame_id: str, ns: str, markers: list[tuple[int, int]]) -> Serialized:
    """visualization_msgs/MarkerArray of ``(type, number of points)`` markers with ids 0, 1, ...

    Fields per marker k: ``pose{k}`` (7,), ``scale{k}`` (3,), ``color{k}`` (4,) float32,
    ``points{k}`` (n, 3), ``colors{k}`` (n, 4) float32.
    """
    layout = _Layout()
    layout.u32(len(markers))
    stamps, fields = [], {}
    for k, (marker_type, n_points) in enumerate(markers):
        stamp_at, pose, scale, color, points, colors = _marker(layout, frame_id, ns, k, marker_type, n_points)
        stamps.append(stamp_at)
        fields.update({f"pose{k}": (pose, (7,)), f"scale{k}": (scale, (3,)), f"color{k}": (color, (4,), "<f4"),
                       f"points{k}": (points, (n_points, 3)), f"colors{k}": (colors, (n_points, 4), "<f4")})
    return Serialized(layout, tuple(stamps), fields)
