"""``ros2 run edt_ros edt_sim`` without a ros2 CLI: colcon builds the repository, the node runs from the install.

colcon (colcon-core + colcon-ros from PyPI, requirements-ros.txt) builds the
repository root as the ament_python package ``edt_ros``, plain and with
``--symlink-install``, into a temporary workspace. The test then does what a
user does: sources ``install/setup.sh``, and what ``ros2 run`` does: finds the
package prefix in the ament index (``ament_index_python``) and executes
``<prefix>/lib/edt_ros/edt_sim`` with ``--ros-args``.

The node runs with ``EDT_NO_JIT=1``: the installed copy of the package has no
numba cache yet (compiling it would add ~30 s), and the kernels are covered by
the other tests. Discovery is OFF and the domain id is the session's own
(tests/conftest.py); the node writes no log (``sim.log:=false``).
"""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from unittest import mock

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PACKAGE = "edt_ros"
EXECUTABLE = "edt_sim"
# Variables of an outer ROS / colcon environment that would chain it into the build.
OUTER_ENV = ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_DEFAULTS_FILE", "PYTHONPATH")


class Workspace:
    """A colcon build of the repository: ``install`` is its install base, ``output`` colcon's console output."""

    def __init__(self, base: Path, symlink: bool, output: str):
        self.base = base
        self.install = base / "install"
        self.build = base / "build"
        self.symlink = symlink
        self.output = output

    def sourced_env(self) -> dict[str, str]:
        """The environment after ``. install/setup.sh``, as a user's shell has it."""
        res = subprocess.run(["sh", "-c", '. "$1/setup.sh" && exec env -0', "sh", str(self.install)],
                             env=_clean_env(self.base), capture_output=True, timeout=60)
        assert res.returncode == 0, res.stderr.decode(errors="replace")
        pairs = (item.split("=", 1) for item in res.stdout.decode().split("\0") if "=" in item)
        return dict(pairs)


def _clean_env(base: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in OUTER_ENV}
    env["COLCON_HOME"] = str(base / "colcon_home")  # no user defaults or mixins
    return env


@pytest.fixture(scope="module", params=[False, True], ids=["install", "symlink-install"])
def workspace(request, rclpy_module, tmp_path_factory) -> Workspace:
    colcon = BIN / "colcon"
    if not colcon.exists():
        message = f"{colcon} missing: install requirements-ros.txt (make setup)"
        if os.environ.get("CI", "").strip().lower() in ("true", "1"):
            pytest.fail(message, pytrace=False)
        pytest.skip(message)
    base = tmp_path_factory.mktemp("colcon-ws-symlink" if request.param else "colcon-ws")
    cmd = [str(colcon), "--log-base", str(base / "log"), "build", "--paths", str(ROOT),
           "--build-base", str(base / "build"), "--install-base", str(base / "install")]
    if request.param:
        cmd.append("--symlink-install")
    res = subprocess.run(cmd, cwd=base, env=_clean_env(base), capture_output=True, text=True, timeout=300)
    output = res.stdout + res.stderr
    assert res.returncode == 0, output
    return Workspace(base, request.param, output)


def test_colcon_builds_an_ament_python_package(workspace):
    assert f"Finished <<< {PACKAGE}" in workspace.output
    # colcon-ros' ament_python task adds this hook; a plain Python build would not
    assert (workspace.install / PACKAGE / "share" / PACKAGE / "hook" / "ament_prefix_path.dsv").is_file()
    # the marker, the manifest and the config are installed explicitly, not by colcon-ros' fallback
    assert "doesn't explicitly install" not in workspace.output


def test_ament_index_finds_the_package(workspace, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    env = workspace.sourced_env()
    monkeypatch.setenv("AMENT_PREFIX_PATH", env["AMENT_PREFIX_PATH"])
    prefix = Path(get_package_prefix(PACKAGE))
    assert prefix == workspace.install / PACKAGE
    share = Path(get_package_share_directory(PACKAGE))
    assert share == prefix / "share" / PACKAGE
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / "config" / "default.yaml").read_text() == (ROOT / "config" / "default.yaml").read_text()

    manifest = ET.parse(share / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == PACKAGE
    assert manifest.findtext("version") == importlib.metadata.version("edt-sim")  # the version of pyproject.toml
    assert manifest.findtext("export/build_type") == "ament_python"


def _ros2_run(env: dict[str, str], package: str, executable: str, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    """What ``ros2 run <package> <executable> <argv>`` does: ament index lookup, then exec of lib/<package>/<exe>."""
    from ament_index_python.packages import get_package_prefix

    with mock.patch.dict(os.environ, {"AMENT_PREFIX_PATH": env["AMENT_PREFIX_PATH"]}):
        prefix = Path(get_package_prefix(package))
    lib = prefix / "lib" / package
    executables = {p.name: p for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK)}
    assert executable in executables, f"no executable {executable!r} in {lib}: {sorted(executables)}"
    return subprocess.run([str(executables[executable]), *argv], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def test_ros2_run_edt_sim(workspace, tmp_path):
    env = workspace.sourced_env()
    # a fresh process, as from a shell: the wheels' bootstrap sets the library path itself
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env.pop("LD_LIBRARY_PATH", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
    env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    env["ROS_LOG_DIR"] = str(tmp_path / "roslog")
    env["EDT_NO_JIT"] = "1"

    # the workspace's copy (or, with --symlink-install, its build-space links) is what gets imported
    probe = "import edt_ros, edt_dynamics.simulation as s; print(edt_ros.__file__); print(s.__file__)"
    where = subprocess.run([sys.executable, "-c", probe], env=env, cwd=tmp_path, capture_output=True, text=True,
                           timeout=60)
    assert where.returncode == 0, where.stderr
    space = workspace.build if workspace.symlink else workspace.install
    for line in where.stdout.splitlines():
        assert Path(line).is_relative_to(space), where.stdout

    res = _ros2_run(env, PACKAGE, EXECUTABLE, "--ros-args", "-p", "sim.log:=false", "-p", "scenario.duration:=5.0",
                    "-p", "discretization.num_elements:=2", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "done at t = 5" in res.stdout, res.stdout + res.stderr
    assert not (tmp_path / "results").exists()
