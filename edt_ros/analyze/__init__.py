"""Offline analysis of the simulation node's MCAP logs (``edt-analyze``).

Needs no running ROS and never imports rclpy: messages are decoded by
``rosbags`` (``AnyReader`` with no typestore, so the types come from the
schemas embedded in the log); the metadata records and the diagnosis of
damaged files use ``mcap``. Both come with ``requirements-ros.txt``.

- :mod:`.read`: log -> :class:`~.read.RunHistory` (time histories as arrays),
  :func:`~.read.tether_samples` (the hook for manufactured-solution scoring).
- :mod:`.summary`: key figures of a run (``summary.json``).
- :mod:`.plots`: PNG figures (matplotlib, Agg canvas).
- :mod:`.cli`: the ``edt-analyze`` command.
"""

from .read import LogError, RunHistory, read_history, tether_in_orbital_frame, tether_samples
from .summary import summarize

__all__ = ["LogError", "RunHistory", "read_history", "summarize", "tether_in_orbital_frame", "tether_samples"]
