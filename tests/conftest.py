"""Session-wide test setup: a private, local ROS environment and the rclpy gate.

ROS environment
    Set here, at import time (before any test imports rclpy), so nothing a test
    does can reach another machine or another ROS graph:

    - ``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``: in-process pub/sub still works. A
      test that needs cross-process discovery sets ``LOCALHOST`` itself
      (``monkeypatch.setenv``); an inherited ``LOCALHOST`` is kept, anything
      wider (``SUBNET``, ``SYSTEM_DEFAULT``) is replaced.
    - ``ROS_DOMAIN_ID``: derived from the pid, in 42..101 (the range Fast DDS
      maps to valid ports on Linux), so parallel sessions do not see each other.
    - ``ROS_LOG_DIR``: a temporary directory, removed at exit (``rclpy.init``
      fails without a log directory, e.g. with no HOME).
    - Variables that would add remote peers (``ROS_STATIC_PEERS``,
      ``ROS_DISCOVERY_SERVER``) or select an RMW these wheels do not ship
      (``RMW_IMPLEMENTATION`` other than ``rmw_fastrtps_cpp`` makes ``rclpy.init``
      exit the process) are removed.

rclpy gate
    ``pytest`` must work without ROS installed: a test that needs rclpy either
    takes the ``rclpy_module`` fixture or is marked ``@pytest.mark.ros``. When
    rclpy cannot be imported such a test is skipped with the reason, except
    under ``CI=true`` (or ``CI=1``), where the ROS wheels are part of the
    environment and a missing rclpy is a failure.
"""

from __future__ import annotations

import atexit
import importlib
import os
import shutil
import tempfile
from types import ModuleType

import pytest

# --- ROS environment (import time, i.e. before collection imports any test module) ---

if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() != "LOCALHOST":
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
os.environ["ROS_DOMAIN_ID"] = str(42 + os.getpid() % 60)
for _var in ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_LOCALHOST_ONLY"):
    os.environ.pop(_var, None)
if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
    del os.environ["RMW_IMPLEMENTATION"]

_ROS_LOG_DIR = tempfile.mkdtemp(prefix="edt-test-ros-log-")
os.environ["ROS_LOG_DIR"] = _ROS_LOG_DIR
atexit.register(shutil.rmtree, _ROS_LOG_DIR, ignore_errors=True)


# --- rclpy gate ---

def ci_enabled() -> bool:
    """True when the ``CI`` environment variable is ``true`` or ``1`` (any case)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1")


_rclpy_import: tuple[ModuleType | None, str] | None = None


def require_rclpy() -> ModuleType:
    """Return the rclpy module, or skip (fail under CI=true) when it cannot be imported."""
    global _rclpy_import
    if _rclpy_import is None:  # import once per session; the outcome does not change
        try:
            _rclpy_import = (importlib.import_module("rclpy"), "")
        except ImportError as exc:
            _rclpy_import = (None, f"rclpy is not importable ({type(exc).__name__}: {exc})")
    module, reason = _rclpy_import
    if module is not None:
        return module
    if ci_enabled():
        pytest.fail(f"{reason}; CI={os.environ['CI']!r}, so the ROS wheels must be installed (make setup)",
                    pytrace=False)
    pytest.skip(f"{reason}; install the ROS wheels with `make setup`")


@pytest.fixture(scope="session")
def rclpy_module() -> ModuleType:
    """The rclpy module; skips the test without ROS, fails it under CI=true."""
    return require_rclpy()


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("ros") is not None:
        require_rclpy()
