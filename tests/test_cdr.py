"""Serialized messages built in place (edt_ros.cdr, convert.SampleMessages) against rclpy's serialize_message.

``serialize_message`` leaves the CDR alignment padding uninitialised (heap
content), so the reference is its output with the padding bytes zeroed; the
padding is located by an independent walk over the message's rosidl field
types. Every other byte must be identical. rosbags' serializer (zero padding)
and rclpy's deserializer are checked as well.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros

#: Sizes (= CDR alignments) of the rosidl primitive types.
PRIMITIVE = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "int16": 2, "uint16": 2,
             "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8}


def padding_offsets(msg) -> tuple[list[int], int]:
    """Offsets in ``serialize_message(msg)`` (4-byte encapsulation header included) of the alignment padding,
    and the serialized size."""
    pads: list[int] = []
    pos = 0  # from the end of the encapsulation header: what CDR aligns to

    def align(size: int) -> None:
        nonlocal pos
        while pos % size:
            pads.append(4 + pos)
            pos += 1

    def field(typ: str, value) -> None:
        nonlocal pos
        if typ.startswith("sequence<"):
            inner = typ[len("sequence<"):-1]
            align(4)
            pos += 4
            assert len(value) or inner not in PRIMITIVE or PRIMITIVE[inner] < 8, "empty 8-byte sequences: rmw pads"
            for item in value:
                field(inner, item)
        elif typ == "string":
            align(4)
            pos += 4 + len(value.encode()) + 1
        elif typ in PRIMITIVE:
            align(PRIMITIVE[typ])
            pos += PRIMITIVE[typ]
        else:  # a nested message
            for name, sub in value.get_fields_and_field_types().items():
                field(sub, getattr(value, name))

    field("message", msg)
    return pads, 4 + pos


def check_serialized(ours: bytes, msg) -> None:
    """``ours`` is ``serialize_message(msg)`` up to its padding, which ``ours`` has as zeros."""
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_typestore

    reference = bytearray(serialize_message(msg))
    pads, size = padding_offsets(msg)
    assert len(ours) == len(reference) == size
    for offset in pads:
        reference[offset] = 0
    assert ours == bytes(reference)
    assert repr(deserialize_message(ours, type(msg))) == repr(msg)  # repr: NaN (no rate) equals NaN
    typestore = get_typestore(Stores.ROS2_JAZZY)
    name = f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"
    assert bytes(typestore.serialize_cdr(typestore.deserialize_cdr(ours, name), name)) == ours


def stamp_of(t: float):
    from edt_ros.convert import stamp_parts

    return stamp_parts(t)


TIMES = [0.0, 1.5, 12_345.999_999_999_7, 2.0**31 - 1.25]


def test_padding_walk_finds_the_gaps_serialize_message_leaves():
    """The reference itself: the walk lands on the end of the bytes, and the padding is what it claims."""
    from rclpy.serialization import serialize_message

    from edt_ros import convert as C

    msg = C.named(1.5, ["alpha", "beta"], [1.0, 2.0], [3.0, 4.0])
    pads, size = padding_offsets(msg)
    assert size == len(serialize_message(msg)) == 116
    assert pads[:3] == [17, 18, 19]  # after frame_id "" (length word + NUL) up to the names' count


@pytest.mark.parametrize("t", TIMES)
def test_clock(t):
    from edt_ros import cdr
    from edt_ros import convert as C

    check_serialized(cdr.clock().to_bytes(*stamp_of(t)), C.clock(t))


@pytest.mark.parametrize("frame_id", ["", "a", "eci", "odom", "edt_tether"])
def test_pose_stamped(frame_id):
    from geometry_msgs.msg import PoseStamped

    from edt_ros import cdr
    from edt_ros import convert as C

    serialized = cdr.pose_stamped(frame_id)
    rng = np.random.default_rng(len(frame_id))
    for t in TIMES:
        r, q = rng.normal(0.0, 7e6, 3), rng.normal(size=4)
        serialized.fields["pose"][:] = [*r, q[1], q[2], q[3], q[0]]
        msg = C.pose(t, r, q)
        msg.header.frame_id = frame_id
        assert isinstance(msg, PoseStamped)
        check_serialized(serialized.to_bytes(*stamp_of(t)), msg)


@pytest.mark.parametrize("names", [["a"], ["w_L"], ["ab", "c"], ["alpha", "beta"], ["applied", "commanded"],
                                   ["a", "e", "raan", "inc", "argp", "nu"], ["abc", "defgh", "i", "jklmnopq", "rs"]])
@pytest.mark.parametrize("with_rates", [False, True])
def test_joint_state(names, with_rates):
    from edt_ros import cdr
    from edt_ros import convert as C

    serialized = cdr.joint_state("", names)
    serialized.fields["effort"][:] = math.nan
    rng = np.random.default_rng(len(names))
    for t in TIMES:
        values, rates = rng.normal(size=len(names)), rng.normal(size=len(names))
        serialized.fields["position"][:] = values
        serialized.fields["velocity"][:] = rates if with_rates else math.nan
        check_serialized(serialized.to_bytes(*stamp_of(t)), C.named(t, names, values, rates if with_rates else None))


def test_joint_state_needs_a_name():
    from edt_ros import cdr

    with pytest.raises(ValueError, match="at least one name"):
        cdr.joint_state("", [])


@pytest.mark.parametrize("width", [1, 2, 5, 33])
@pytest.mark.parametrize("field_names", [("x", "y", "z", "s", "u", "v", "w", "tension", "strain"),
                                         ("x", "y", "z"), ("intensity",), ("ab", "cde", "f", "ghij")])
@pytest.mark.parametrize("frame_id", ["edt_tether", "map"])
def test_point_cloud(width, field_names, frame_id):
    import array

    from sensor_msgs.msg import PointCloud2, PointField

    from edt_ros import cdr
    from edt_ros import convert as C

    serialized = cdr.point_cloud(frame_id, field_names, width)
    points = np.random.default_rng(width).normal(0.0, 1e6, (width, len(field_names)))
    serialized.fields["points"][:] = points
    data = array.array("B")
    data.frombytes(points.tobytes())
    msg = PointCloud2(header=C.header(3.25, frame_id), height=1, width=width, is_bigendian=False,
                      point_step=8 * len(field_names), row_step=8 * len(field_names) * width, is_dense=True,
                      fields=[PointField(name=n, offset=8 * k, datatype=PointField.FLOAT64, count=1)
                              for k, n in enumerate(field_names)])
    msg.data = data
    check_serialized(serialized.to_bytes(*stamp_of(3.25)), msg)


@pytest.mark.parametrize(("tether_points", "discretization"), [
    (0, {"num_elements": 4}), (1, {"num_elements": 4}), (12, {"num_elements": 4}),
    (7, {"method": "amm", "transverse_modes": 4, "longitudinal_modes": 4}),
])
def test_sample_messages_are_the_convert_messages_of_the_sample(tether_points, discretization):
    """Every per-sample message of the node, from a moved state, against convert's message objects."""
    from edt_dynamics import state as S
    from edt_dynamics.diagnostics import Sampler
    from edt_dynamics.parameters import SimulationConfig
    from edt_dynamics.simulation import Simulation
    from edt_ros import convert as C

    sim = Simulation(SimulationConfig().replace(discretization=discretization))
    sim.set_current(1.5)
    y = sim.advance(60.0)
    s = np.linspace(0.0, sim.model.L, tether_points or 5)
    messages = C.SampleMessages(sim.model, s)
    t = 60.25
    sample = Sampler(sim.model, s)(y)
    lay, tether = sim.model.layout, sim.model.tether
    # w(L) as the node computes it (tip . q); the field evaluation at s = L (for the AMM a sum over the w
    # modes) is the same number up to rounding, which bytes would not forgive
    w_L, w_L_dot = (float(tether.tip_displacement(y[part])) for part in (lay.q, lay.q_dot))
    for value, part in ((w_L, lay.q), (w_L_dot, lay.q_dot)):
        from_fields = float(tether.evaluate(np.array([sim.model.L]), y[part])[2, 0])
        assert from_fields == pytest.approx(value, rel=1e-12, abs=1e-12)
    expected = {
        "clock": C.clock(t),
        "pose_a": C.pose(t, sample.r_A_N, sample.quat_A),
        "pose_b": C.pose(t, sample.r_B_N, sample.quat_B),
        "cloud": C.tether_cloud(t, sample.points_rel_N, s, sample.displacement, sample.tension, sample.strain),
        "libration": C.named(t, ["alpha", "beta"], y[S.LIBRATION], y[S.LIBRATION_RATE]),
        "orbit": C.named(t, ["a", "e", "raan", "inc", "argp", "nu"], y[S.ORBIT]),
        "current": C.named(t, ["applied", "commanded"], [1.5, -0.5]),
        "tip": C.named(t, ["w_L"], [w_L], [w_L_dot]),
    }
    for _ in range(2):  # refilling the same buffers gives the same bytes
        got = dict(zip(messages.keys, messages.serialize(t, y, 1.5, -0.5), strict=True))
        assert got.keys() == expected.keys() | {"markers", "tf"}  # those two: test_scene_messages
        for key, msg in expected.items():
            check_serialized(got[key], msg)
    assert np.any(sample.tension > 0) and np.all(sample.strain != 0)  # a state with something to compare


def _rosbags():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def test_scene_messages_against_rosbags_and_the_core():
    """/tf and ~/markers: rosbags decodes them and re-serializes the same bytes; content from the core's snapshot.

    P_A, the tether points and the body poses come from ``edt_dynamics.diagnostics.snapshot``
    (not from the sampler the node uses); the centre of mass from the model's own
    quadrature of the tether; the orbital frame's axes from the centre of mass's
    direction and the orbit normal r x v.
    """
    from edt_dynamics.diagnostics import snapshot
    from edt_dynamics.parameters import SimulationConfig
    from edt_dynamics.simulation import Simulation
    from edt_ros import convert as C
    from edt_ros.analyze.scene_figure import _quat_matrix

    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 8}))
    y = sim.advance(120.0)
    s = np.linspace(0.0, sim.model.L, 9)
    messages = C.SampleMessages(sim.model, s, tension_max=4.0)
    got = dict(zip(messages.keys, messages.serialize(120.5, y, 0.0, 0.0), strict=True))
    store = _rosbags()
    tf = store.deserialize_cdr(got["tf"], "tf2_msgs/msg/TFMessage")
    markers = store.deserialize_cdr(got["markers"], "visualization_msgs/msg/MarkerArray")
    assert bytes(store.serialize_cdr(tf, "tf2_msgs/msg/TFMessage")) == got["tf"]
    assert bytes(store.serialize_cdr(markers, "visualization_msgs/msg/MarkerArray")) == got["markers"]

    snap = snapshot(sim.model, y, s)
    def vec(v):
        return np.array([v.x, v.y, v.z])

    frames = {t.child_frame_id: t for t in tf.transforms}
    assert [t.header.frame_id for t in tf.transforms] == ["eci"] * 4
    assert {(t.header.stamp.sec, t.header.stamp.nanosec) for t in tf.transforms} == {(120, 500_000_000)}
    np.testing.assert_allclose(vec(frames["body_a"].transform.translation), snap.r_A_N, rtol=0, atol=1e-6)
    np.testing.assert_allclose(vec(frames["body_b"].transform.translation), snap.r_B_N, rtol=0, atol=1e-6)
    np.testing.assert_allclose(vec(frames["edt_tether"].transform.translation), snap.P_A_N, rtol=0, atol=1e-6)

    # centre of mass by the model's quadrature (Gauss points of every element), not the trapezoid over s
    cfg, model = sim.config, sim.model
    quad = snapshot(model, y, model.tether.s)
    m_t = model.rho * float(np.sum(model.tether.weights))
    cm = (cfg.body_a.mass * quad.r_A_N + cfg.body_b.mass * quad.r_B_N
          + model.rho * quad.R_T_N @ model.tether.weights) / (cfg.body_a.mass + cfg.body_b.mass + m_t)
    # a display frame: the trapezoid over 9 points of a bowed 20 km tether is 0.12 m off here
    np.testing.assert_allclose(vec(frames["edt_cm"].transform.translation), cm, rtol=0, atol=0.5)
    q = frames["edt_cm"].transform.rotation
    R = _quat_matrix(q.x, q.y, q.z, q.w)  # the reader's conversion (edt_ros.analyze.scene_figure)
    x_axis, z_axis = R[:, 0], R[:, 2]
    normal = np.cross(snap.r_A_N, snap.v_A_N)
    assert np.dot(x_axis, cm / np.linalg.norm(cm)) > 1 - 1e-6  # radial (to the attitude's few µrad)
    assert np.dot(z_axis, normal / np.linalg.norm(normal)) > 1 - 1e-6

    line, box_a, box_b = markers.markers
    assert (line.type, box_a.type, box_b.type) == (4, 1, 1) and [m.id for m in markers.markers] == [0, 1, 2]
    pose = vec(line.pose.position)
    points = np.array([pose + vec(p) for p in line.points])
    np.testing.assert_allclose(points, snap.R_T_N.T, rtol=0, atol=1e-6)  # float64 at orbital radius
    np.testing.assert_allclose(vec(box_a.pose.position), snap.r_A_N, rtol=0, atol=1e-6)
    expected_red = np.clip(snap.tension / 4.0, 0, 1)
    np.testing.assert_allclose([c.r for c in line.colors], np.where(snap.tension > 0, expected_red, 0.5), atol=1e-6)
    np.testing.assert_allclose([c.b for c in line.colors], np.where(snap.tension > 0, 1 - expected_red, 0.5),
                               atol=1e-6)
    # the box with the body's mass and inertias: I1 = m (b^2 + c^2) / 12
    a, b, c = vec(box_a.scale)
    m = cfg.body_a.mass
    np.testing.assert_allclose([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12],
                               cfg.body_a.inertia, rtol=1e-12)


def test_tension_colours_grey_where_slack():
    """The compiled scene fill's colour scale on tensions below, at and above the scale, and slack."""
    from types import SimpleNamespace

    from edt_dynamics.parameters import SimulationConfig
    from edt_ros import scene

    s = np.linspace(0.0, 20_000.0, 4)
    g = scene.Geometry(SimulationConfig(), s)
    sample = SimpleNamespace(r_A_N=np.array([7e6, 0.0, 0.0]), quat_A=np.array([1.0, 0, 0, 0]),
                             r_B_N=np.array([7.02e6, 0.0, 0.0]), quat_B=np.array([1.0, 0, 0, 0]),
                             points_rel_N=np.zeros((3, 4)), tension=np.array([-1.0, 0.0, 5.0, 20.0]))
    poses, points, out = np.zeros((4, 7)), np.zeros((4, 3)), np.zeros((4, 4), np.float32)
    g.fill(sample, np.array([7e6, 0.0, 0.0, 0.0, 0.0, 0.0]), 10.0, poses, points, out)
    np.testing.assert_allclose(out, [[0.5, 0.5, 0.5, 1], [0.5, 0.5, 0.5, 1], [0.5, 0.2, 0.5, 1], [1, 0.2, 0, 1]])
    np.testing.assert_allclose(poses[2], [7e6, 0, 1.0, 0, 0, 0, 1])  # P_A = r_A + p_A (attachment (0, 0, 1) m)
    np.testing.assert_allclose(poses[3, 3:], [0, 0, 0, 1], atol=1e-15)  # elements all 0: orbital frame = eci
