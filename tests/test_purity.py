"""The core package ``edt_dynamics`` is pure numpy/scipy/numba: no ROS, no logging formats.

The README's layout: "edt_dynamics/ the model, pure numpy/scipy/numba (no ROS
import; a test enforces it)". Two independent checks: a static scan of every module's import
statements (comments and strings do not count), and a run of a small simulation
in a fresh interpreter in which importing ROS packages is impossible.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "edt_dynamics"

# Top-level modules the core must not import. ``rosidl`` is a prefix
# (rosidl_runtime_py, rosidl_parser, ...); the rest are exact top-level names.
FORBIDDEN = ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "builtin_interfaces",
             "rosgraph_msgs", "rcl_interfaces", "mcap", "mcap_ros2", "rosbags")
FORBIDDEN_PREFIXES = ("rosidl",)


def is_forbidden(module: str) -> bool:
    top = module.split(".", 1)[0]
    return top in FORBIDDEN or top.startswith(FORBIDDEN_PREFIXES)


def forbidden_imports(path: Path, root: Path = CORE.parent) -> list[str]:
    """``file:line: statement`` for each forbidden import in one source file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Name) and node.func.id == "__import__")
                   or (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module"))):
            names = [node.args[0].value]  # __import__("x") / importlib.import_module("x")
        for name in names:
            if is_forbidden(name):
                found.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_scanner_sees_imports_not_comments(tmp_path):
    sample = textwrap.dedent("""
        # import rclpy
        '''from std_msgs.msg import Float64'''
        import numpy, rclpy.node
        from rosidl_runtime_py import convert
        from .mcap import local  # relative: part of the package itself
        def f():
            import mcap.writer
            return __import__("sensor_msgs.msg")
        """)
    probe = tmp_path / "probe.py"
    probe.write_text(sample, encoding="utf-8")
    hits = forbidden_imports(probe, root=tmp_path)
    assert [h.split(":")[1] for h in hits] == ["4", "5", "8", "9"], hits


def test_core_has_no_ros_or_mcap_imports():
    files = sorted(CORE.rglob("*.py"))
    assert files, f"no Python files under {CORE}"
    offenders = [hit for f in files for hit in forbidden_imports(f)]
    assert not offenders, "edt_dynamics must stay free of ROS/MCAP imports:\n" + "\n".join(offenders)


BLOCKED_RUN = r"""
import importlib, pkgutil, sys

FORBIDDEN = {forbidden!r}
PREFIXES = {prefixes!r}
attempts = []

class BlockROS:
    '''Meta-path finder that makes ROS/MCAP imports fail as if not installed.'''
    def find_spec(self, fullname, path=None, target=None):
        top = fullname.split(".", 1)[0]
        if top in FORBIDDEN or top.startswith(PREFIXES):
            attempts.append(fullname)
            raise ImportError(f"blocked by test_purity: {{fullname}}", name=fullname)
        return None

sys.meta_path.insert(0, BlockROS())
for name in list(sys.modules):
    if name.split(".", 1)[0] in FORBIDDEN:
        del sys.modules[name]

for probe in ("rclpy", "rclpy.node"):
    try:
        importlib.import_module(probe)
    except ImportError as exc:
        assert "blocked by test_purity" in str(exc), exc
    else:
        raise AssertionError(f"import {{probe}} was not blocked")
print("BLOCKED rclpy")
attempts.clear()

import numpy as np
import edt_dynamics
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation

# Every module of the core must import without ROS, not just those a run touches.
for info in pkgutil.walk_packages(edt_dynamics.__path__, "edt_dynamics."):
    importlib.import_module(info.name)

cfg = SimulationConfig().replace(discretization={{"num_elements": 2}})
traj = Simulation(cfg).run(5.0, 1.0)
assert traj.t.shape == (6,), traj.t
assert traj.y.shape[0] == 6 and traj.y.ndim == 2, traj.y.shape
assert np.all(np.isfinite(traj.t)) and np.all(np.isfinite(traj.y)), "non-finite trajectory"
assert not attempts, f"edt_dynamics tried to import {{attempts}}"
assert not [m for m in sys.modules if m.split(".", 1)[0] in FORBIDDEN]
print("OK")
"""


def test_core_runs_with_ros_blocked(tmp_path):
    script = tmp_path / "blocked_run.py"
    script.write_text(BLOCKED_RUN.format(forbidden=set(FORBIDDEN), prefixes=FORBIDDEN_PREFIXES),
                      encoding="utf-8")
    env = dict(os.environ)
    # Let the ROS wheels' bootstrap .pth redo its re-exec in the child as for any
    # fresh interpreter; LD_LIBRARY_PATH may stay.
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.run([sys.executable, str(script)], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    report = f"exit {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert proc.returncode == 0, report
    assert "BLOCKED rclpy" in proc.stdout, report
    assert proc.stdout.rstrip().endswith("OK"), report
