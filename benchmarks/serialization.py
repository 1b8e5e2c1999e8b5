"""Cost of one output sample's serialization: the node's in-place CDR against the libraries.

The node keeps ``edt_ros/cdr.py`` (fixed CDR layouts refilled in place) only
because the libraries cost more than 10 % of its wall time at N_e = 32 with
outputs every 1 s. This measures both on the same sample, in the same process
as the node benchmark (``bench.py`` calls :func:`per_sample_us`):

- ``in_place``: ``convert.SampleMessages.serialize`` (all 10 messages).
- ``libraries``: the 8 rclpy messages built by ``edt_ros.convert`` and
  serialized with ``rclpy.serialization.serialize_message``, plus ``/tf`` and
  ``~/markers`` built as rosbags messages and serialized with
  ``Typestore.serialize_cdr`` (no tf2_msgs for rclpy here).

Both include sampling the state (the same compiled ``Sampler`` call).
"""

from __future__ import annotations

import time

import numpy as np


def _rosbags_scene(store, t: float, sample, P_A, cm, quat_cm, colours):
    """TFMessage and MarkerArray of one sample as rosbags message objects (what edt_ros.scene describes)."""
    T = store.types
    stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=0)
    header = T["std_msgs/msg/Header"]
    v3, quat, point = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Point"]
    rgba = T["std_msgs/msg/ColorRGBA"]

    def q(w):
        return quat(x=float(w[1]), y=float(w[2]), z=float(w[3]), w=float(w[0]))

    def transform(child, r, w):
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(stamp=stamp, frame_id="eci"), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=v3(x=float(r[0]), y=float(r[1]), z=float(r[2])),
                                                       rotation=q(w)))

    ident = (1.0, 0.0, 0.0, 0.0)
    tf = T["tf2_msgs/msg/TFMessage"](transforms=[
        transform("body_a", sample.r_A_N, sample.quat_A), transform("body_b", sample.r_B_N, sample.quat_B),
        transform("edt_tether", P_A, ident), transform("edt_cm", cm, quat_cm)])

    def marker(k, kind, r, w, points, cols):
        empty = np.zeros(0, np.uint8)
        return T["visualization_msgs/msg/Marker"](
            header=header(stamp=stamp, frame_id="eci"), ns="edt", id=k, type=kind, action=0,
            pose=T["geometry_msgs/msg/Pose"](position=point(x=float(r[0]), y=float(r[1]), z=float(r[2])),
                                             orientation=q(w)),
            scale=v3(x=1.0, y=1.0, z=1.0), color=rgba(r=1.0, g=1.0, b=1.0, a=1.0),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
            points=points, colors=cols, texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](header=header(stamp=stamp, frame_id=""), format="",
                                                          data=empty),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=empty), mesh_use_embedded_materials=False)

    points = [point(x=float(x), y=float(y), z=float(z)) for x, y, z in sample.points_rel_N.T]
    cols = [rgba(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3])) for c in colours]
    markers = T["visualization_msgs/msg/MarkerArray"](markers=[
        marker(0, 4, P_A, ident, points, cols), marker(1, 1, sample.r_A_N, sample.quat_A, [], []),
        marker(2, 1, sample.r_B_N, sample.quat_B, [], [])])
    return tf, markers


def _library_sample(messages, store, t: float, y: np.ndarray) -> list:
    """One sample serialized by the libraries (see the module docstring)."""
    from rclpy.serialization import serialize_message

    from edt_dynamics import state as S
    from edt_ros import convert as C

    sample = messages._sampler(y)
    s = messages._sampler.s
    g = messages._geometry
    objects = [C.clock(t), C.pose(t, sample.r_A_N, sample.quat_A), C.pose(t, sample.r_B_N, sample.quat_B),
               C.tether_cloud(t, sample.points_rel_N, s, sample.displacement, sample.tension, sample.strain),
               C.named(t, C.JOINT_NAMES["libration"], y[S.LIBRATION], y[S.LIBRATION_RATE]),
               C.named(t, C.JOINT_NAMES["orbit"], y[S.ORBIT]), C.named(t, C.JOINT_NAMES["current"], [0.0, 0.0]),
               C.named(t, C.JOINT_NAMES["tip"], [0.0], [0.0])]
    out = [serialize_message(m) for m in objects]
    poses, points, colours = np.zeros((4, 7)), np.zeros((s.size, 3)), np.zeros((s.size, 4), np.float32)
    g.fill(sample, y[S.ORBIT], messages.tension_max, poses, points, colours)  # the numbers; the messages below
    x, y_, z, w = poses[3, 3:]
    tf, markers = _rosbags_scene(store, t, sample, poses[2, :3], poses[3, :3], (w, x, y_, z), colours)
    out += [store.serialize_cdr(tf, "tf2_msgs/msg/TFMessage"),
            store.serialize_cdr(markers, "visualization_msgs/msg/MarkerArray")]
    return out


def per_sample_us(model, s_points: np.ndarray, y: np.ndarray, repeat: int = 2000) -> dict[str, float]:
    """Median-of-3 cost (µs) of one sample: ``in_place`` and ``libraries``."""
    from rosbags.typesys import Stores, get_typestore

    from edt_ros.convert import SampleMessages

    messages = SampleMessages(model, s_points)
    store = get_typestore(Stores.ROS2_JAZZY)
    ways = {"in_place": lambda t: messages.serialize(t, y, 0.0, 0.0),
            "libraries": lambda t: _library_sample(messages, store, t, y)}
    result = {}
    for name, fn in ways.items():
        runs = []
        for _ in range(3):
            start = time.perf_counter()
            for k in range(repeat):
                fn(float(k))
            runs.append((time.perf_counter() - start) / repeat * 1e6)
        result[name] = sorted(runs)[1]
    return result

