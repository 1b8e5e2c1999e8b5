"""ROS 2 layer over :mod:`edt_dynamics`: the simulation node, message conversion and MCAP logging.

Thin by design: the node converts parameters and messages at the edge and
calls the core; nothing physical is computed here.
"""

__version__ = "0.1.0"
