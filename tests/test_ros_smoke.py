"""The ROS 2 wheels work here: one in-process std_msgs/Float64 round trip.

Discovery is OFF (tests/conftest.py), which still allows intra-process
pub/sub, so this needs no network and sends nothing off the machine.
"""

from __future__ import annotations

import os

import pytest

pytestmark = pytest.mark.ros

MAX_SPINS = 200  # spin_once(timeout_sec=0.05) each: bounded count, no wall-clock assert


def test_float64_pub_sub_in_process(rclpy_module):
    rclpy = rclpy_module
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] in ("OFF", "LOCALHOST")
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("edt_smoke", context=ctx)
        received: list[float] = []
        node.create_subscription(Float64, "edt_smoke/value", lambda m: received.append(m.data), 10)
        pub = node.create_publisher(Float64, "edt_smoke/value", 10)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)

        spins = 0
        while not received and spins < MAX_SPINS:
            # Publish until matched: the first messages can precede the match.
            pub.publish(Float64(data=1.25))
            executor.spin_once(timeout_sec=0.05)
            spins += 1

        assert received, f"no message after {spins} spins"
        assert received[0] == 1.25
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
    finally:
        ctx.try_shutdown()
