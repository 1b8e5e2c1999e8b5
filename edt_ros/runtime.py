"""Process-level helpers shared by the node executables."""

from __future__ import annotations

import signal
from collections.abc import Callable

import rclpy


def spin_until_stopped(node, finished: Callable[[], bool] = lambda: False) -> None:
    """Spin ``node`` until ``finished()``, SIGTERM, or rclpy shutdown (SIGINT).

    SIGTERM only sets a flag, so the caller's ``finally`` still runs (the
    simulator finishes its log there).
    """
    stop: list[bool] = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    while rclpy.ok() and not stop and not finished():
        rclpy.spin_once(node, timeout_sec=0.1)
