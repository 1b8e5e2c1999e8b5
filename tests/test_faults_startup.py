"""Fault injection: start-up input a user can get wrong is refused in one line, exit 2, no traceback.

Params files (missing, a directory, binary, malformed, empty, not a params
file, for another node), parameter names (misspelled, unknown, in a file or
from ``-p``), arguments rcl refuses, the log path (under /proc, /sys, a file,
a directory, an existing log, a read-only file system), a missing ROS 2 or
MCAP installation; and the parameter descriptors, which must tell the truth
(fixed parameters read-only, strict bounds, no numeric "allowed" on booleans
and strings).

Most cases run ``edt_ros.node.main`` in this process (milliseconds each, stderr
captured at the file descriptor, so rcl's own output would show too); one of
each kind also runs the installed ``edt-sim`` in its own process.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from edt_ros.startup import StartupError, check_params_file, rcl_error_line, ros_args_params_files

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[1]
RUN = ("-p", "sim.log:=false", "-p", "scenario.duration:=1.0", "-p", "discretization.num_elements:=2",
       "-p", "sim.progress_every:=0.0")
GOOD = "edt_sim:\n  ros__parameters:\n    scenario:\n      duration: 1.0\n"


# ---------------------------------------------------------------- without ROS (no rclpy needed)

def test_params_files_are_found_in_every_ros_args_section():
    argv = ["edt-sim", "--params-file", "not-ros.yaml", "--ros-args", "--params-file", "a.yaml", "-p", "x:=1", "--",
            "--params-file", "b.yaml", "--ros-args", "-r", "a:=b", "--params-file", "c.yaml"]
    assert ros_args_params_files(argv) == ["a.yaml", "c.yaml"]


@pytest.mark.parametrize(("content", "message"), [
    (None, "cannot read the params file {p}: No such file or directory"),
    ("dir", "cannot read the params file {p}: it is a directory"),
    (b"\x00\x01\x02\xff binary", "the params file {p} is a binary file, not YAML text"),
    (b"\xff\xfe latin-1 \xe9", "the params file {p} is not UTF-8 text (byte 0): not a YAML params file"),
    ("edt_sim:\n  ros__parameters:\n    a: [1,\n", "the params file {p} is not valid YAML at line 4, column 1:"),
    ("", "the params file {p} is empty: it sets no parameter"),
    ("# only a comment\n", "the params file {p} is empty: it sets no parameter"),
    ("just: text\n", "the params file {p} is not a ROS 2 params file"),
    ("- a\n- b\n", "the params file {p} is not a ROS 2 params file"),
])
def test_params_file_problems_are_one_line(tmp_path, content, message):
    path = tmp_path / "p.yaml"
    if content == "dir":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(StartupError) as err:
        check_params_file(str(path))
    assert str(err.value).startswith(message.format(p=path)) and "\n" not in str(err.value)


def test_a_pipe_is_refused_without_reading_it(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(StartupError, match="not a regular file"):
        check_params_file(str(fifo))  # would block forever if it were opened


def test_namespaced_and_wildcard_params_files_pass_the_check(tmp_path):
    path = tmp_path / "ns.yaml"
    path.write_text("/robots:\n  edt_sim:\n    ros__parameters:\n      sim:\n        step: 2.0\n"
                    "/**:\n  ros__parameters:\n    use_sim_time: false\n")
    assert check_params_file(str(path))


def test_rcl_errors_lose_their_c_source_locations():
    err = RuntimeError("failed to initialize rcl: Couldn't parse params file: '--params-file m.yaml'. Error: Sequence "
                       "should be of same type. Value type 'string' do not belong at line_num 3, at "
                       "/project/src/parse.c:435, at /project/src/rcl/arguments.c:415")
    assert rcl_error_line(err) == ("Couldn't parse params file: '--params-file m.yaml'. Error: Sequence should be of "
                                   "same type. Value type 'string' do not belong at line_num 3")


# ---------------------------------------------------------------- the node's main, in this process

@pytest.fixture
def main(rclpy_module, capfd, monkeypatch, tmp_path):
    """``edt_ros.node.main(argv)`` in this process: returns (exit code, stdout, stderr lines that are not ROS logging).

    Restores what main changes for the process: the stop-signal handlers, their state, the default context.
    """
    from edt_ros import node as node_module
    from edt_ros import shutdown

    saved = {sig: signal.getsignal(sig) for sig in shutdown.STOP_SIGNALS}
    monkeypatch.setattr(node_module, "signals", shutdown.Signals())
    monkeypatch.chdir(tmp_path)

    def run(*ros_args: str) -> tuple[int, str, list[str]]:
        capfd.readouterr()
        try:
            rc = node_module.main(["edt-sim", "--ros-args", *ros_args])
        finally:
            for sig, handler in saved.items():
                signal.signal(sig, handler)
            rclpy_module.try_shutdown()
        out, err = capfd.readouterr()
        lines = [line for line in err.splitlines() if not line.startswith(("[INFO]", "[WARN]", "[DEBUG]"))]
        return rc, out, lines

    return run


def refused(result, *fragments: str) -> str:
    """Assert exit 2 with exactly one line on stderr (no traceback) containing ``fragments``; return it."""
    rc, _, lines = result
    assert rc == 2 and len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("edt_sim: ") and "Traceback" not in line
    for fragment in fragments:
        assert fragment in line, line
    return line


def write(tmp_path: Path, name: str, text: str | bytes) -> str:
    path = tmp_path / name
    path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    return str(path)


def test_missing_malformed_and_binary_params_files(main, tmp_path):
    refused(main("--params-file", str(tmp_path / "missing.yaml"), *RUN), "missing.yaml", "No such file or directory")
    refused(main("--params-file", str(tmp_path), *RUN), "is a directory")
    refused(main("--params-file", write(tmp_path, "bin.yaml", b"\x89PNG\r\n\x1a\n\x00\x00"), *RUN), "binary file")
    refused(main("--params-file", write(tmp_path, "bad.yaml", "edt_sim:\n  ros__parameters: [\n"), *RUN),
            "bad.yaml is not valid YAML at line 3")
    refused(main("--params-file", write(tmp_path, "mixed.yaml", "edt_sim:\n  ros__parameters:\n    x: [1, 'a']\n"),
                 *RUN), "mixed.yaml", "Sequence should be of same type")  # valid YAML that rcl refuses


def test_empty_file_or_no_section_for_this_node_is_refused_not_defaulted(main, tmp_path):
    refused(main("--params-file", write(tmp_path, "empty.yaml", ""), *RUN), "empty.yaml is empty")
    other = write(tmp_path, "other.yaml", "other_node:\n  ros__parameters:\n    gain: 1.0\n")
    refused(main("--params-file", other, *RUN), "other.yaml (sections: other_node) sets no parameter of /edt_sim",
            "sim.accept_defaults")
    renamed = refused(main("--params-file", write(tmp_path, "good.yaml", GOOD), "-r", "__node:=edt_sim_2", *RUN),
                      "sets no parameter of /edt_sim_2")  # the file's section is for the old name
    assert "name a section edt_sim_2:" in renamed


def test_accept_defaults_and_a_second_file_that_applies(main, tmp_path):
    other = write(tmp_path, "other.yaml", "other_node:\n  ros__parameters:\n    gain: 1.0\n")
    rc, out, lines = main("--params-file", other, "-p", "sim.accept_defaults:=true", *RUN)
    assert rc == 0 and lines == [] and "done at t = 1 s" in out
    rc, out, lines = main("--params-file", other, "--params-file", write(tmp_path, "good.yaml", GOOD), *RUN)
    assert rc == 0 and lines == [], lines  # the file for another node only gets a warning


def test_wildcard_and_namespaced_sections_count_as_this_node(main, tmp_path):
    wildcard = write(tmp_path, "all.yaml", "/**:\n  ros__parameters:\n    scenario:\n      duration: 1.0\n")
    rc, out, lines = main("--params-file", wildcard, *RUN)
    assert rc == 0 and lines == [], lines
    namespaced = write(tmp_path, "ns.yaml", "/robots/edt_sim:\n  ros__parameters:\n    scenario:\n      duration: 1.0\n")
    rc, out, lines = main("--params-file", namespaced, "-r", "__ns:=/robots", *RUN)
    assert rc == 0 and lines == [], lines


def test_unknown_and_misspelled_names_get_the_closest_valid_name(main, tmp_path):
    refused(main("-p", "tether.lenght:=100.0", *RUN),
            "tether.lenght (did you mean tether.length?; from -p) is not a parameter of edt_sim")
    refused(main("-p", "foo.bar:=1", *RUN), "foo.bar (no parameter has a similar name; from -p)")
    refused(main("-p", "tehter.length:=100.0", *RUN), "did you mean tether.length?")
    typo = write(tmp_path, "typo.yaml", "edt_sim:\n  ros__parameters:\n    sim:\n      stpe: 2.0\n"
                                        "    tether:\n      length: 100.0\n")
    refused(main("--params-file", typo, *RUN), "sim.stpe (did you mean sim.step?; in " + typo)
    both = refused(main("--params-file", typo, "-p", "orbit.inclination:=10.0", *RUN), "are not parameters")
    assert "orbit.inclination (did you mean orbit.inclination_deg?; from -p)" in both


def test_arguments_rcl_refuses_are_one_line(main):
    refused(main("-p", "no_assignment", *RUN), "Couldn't parse parameter override rule: '-p no_assignment'")
    refused(main("-r", "__node:=bad-name", *RUN), "Couldn't parse remap rule")


def test_values_out_of_strict_ranges(main):
    refused(main("-p", "sim.step:=0.0", *RUN), "sim.step = 0.0 is out of range: must be > 0 and <= 3600 (s)")
    refused(main("-p", "tether.length:=0.0", *RUN), "tether.length = 0.0 is out of range: must be > 0 (m)")
    refused(main(*RUN, "-p", "discretization.num_elements:=0"), "discretization.num_elements = 0 is out of range")


def test_log_paths_that_cannot_be_created(main, tmp_path):
    log = ("-p", "sim.log:=true", "-p", "scenario.duration:=1.0", "-p", "discretization.num_elements:=2")
    refused(main(*log, "-p", "sim.log_path:=/proc/edt.mcap"), "cannot create the log /proc/edt.mcap",
            "/proc is a kernel file system")
    refused(main(*log, "-p", "sim.log_path:=/proc/new_dir/edt.mcap"), "cannot create the directory",
            "/proc is a kernel file system")
    refused(main(*log, "-p", "sim.log_path:=/sys/edt.mcap"), "/sys is a kernel file system")
    a_file = write(tmp_path, "a_file", "x")
    line = refused(main(*log, "-p", f"sim.log_path:={a_file}/sub/run.mcap"), f"{a_file} is a file, not a directory")
    assert "File exists" not in line
    refused(main(*log, "-p", f"sim.log_path:={tmp_path}"), "is a directory; give a file name")
    refused(main(*log, "-p", f"sim.log_path:={a_file}"), f"refusing to overwrite the log {a_file}: it exists")
    assert Path(a_file).read_text() == "x"


def test_unwritable_directory_is_one_line(main, tmp_path):
    target = tmp_path / "locked"
    target.mkdir()
    if os.geteuid() != 0:
        target.chmod(0o500)
    elif shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(target)]).returncode != 0:
        pytest.skip("root ignores permission bits, and chattr +i is not available here")
    try:
        refused(main("-p", "sim.log:=true", "-p", f"sim.log_path:={target}/run.mcap", "-p", "scenario.duration:=1.0"),
                f"cannot create the log {target}/run.mcap")
    finally:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(target)], check=True)
        target.chmod(0o700)


def test_a_failed_build_after_the_log_was_opened_finishes_the_log(main, tmp_path, monkeypatch):
    from edt_dynamics.parameters import ParameterError
    from edt_ros import runner
    from edt_ros.mcap_log import read_log

    def failing_build(*args, **kwargs):
        raise ParameterError("scenario.initial_tether", " = 'stretched' cannot be built for this test")

    monkeypatch.setattr(runner, "Simulation", failing_build)
    log = tmp_path / "failed.mcap"
    refused(main("-p", f"sim.log_path:={log}", "-p", "scenario.duration:=1.0"), "cannot be built for this test")
    assert read_log(log) == {}  # a complete file (rosbags refuses one without its footer), no samples


def test_rclpy_still_keeps_the_overrides_that_reveal_misspelled_names(rclpy_module):
    """edt_ros.params reads rclpy's private Node._parameter_overrides (no public accessor): guard it."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node("guard", context=ctx, parameter_overrides=[Parameter("a.b", value=1.0)])
        assert {k: p.value for k, p in node._parameter_overrides.items()} == {"a.b": 1.0}
        node.destroy_node()
    finally:
        rclpy_module.try_shutdown(context=ctx)


# ---------------------------------------------------------------- descriptors

def test_descriptors_tell_the_truth(rclpy_module):
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from edt_ros.node import EDTSimNode
    from edt_ros.params import RUNTIME_CHANGEABLE, declarations

    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = EDTSimNode(context=ctx, parameter_overrides=[
            Parameter("sim.log", value=False), Parameter("discretization.num_elements", value=2)])
        names = [name for name, _, _ in declarations()]
        described = dict(zip(names, node.describe_parameters(names), strict=True))
        for name, d in described.items():
            assert d.read_only == (name not in RUNTIME_CHANGEABLE), name
            if d.type in (ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_STRING):
                assert "finite" not in d.additional_constraints and ">" not in d.additional_constraints, name
        assert described["sim.log"].additional_constraints == "true or false"
        assert described["sim.mms"].additional_constraints == "allowed: one of 'none', 'fem', 'amm'"
        step = described["sim.step"].floating_point_range[0]
        assert 0.0 < step.from_value < 1e-300 and step.to_value == 3600.0  # > 0: the next double above 0
        assert "ROS ranges include their ends" in described["sim.step"].description
        assert described["scenario.duration"].floating_point_range[0].from_value == 0.0  # >= 0 stays 0
        assert described["orbit.eccentricity"].floating_point_range[0].to_value < 0.5  # < 0.5: the next double below
        assert described["orbit.inclination_deg"].floating_point_range[0].to_value == 180.0  # <= 180 stays 180
        res = node.set_parameters([Parameter("tether.length", value=100.0)])[0]
        assert not res.successful and "read-only" in res.reason
        res = node.set_parameters([Parameter("sim.current_limit", value=0.0)])[0]
        assert not res.successful  # > 0: rclpy refuses the 0 the range used to include
        node.close()
        node.destroy_node()
    finally:
        rclpy_module.try_shutdown(context=ctx)


# ---------------------------------------------------------------- real processes

def run_cli(tmp_path: Path, *args: str, code: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    cmd = [sys.executable, "-c", code, *args] if code else [str(BIN / "edt-sim"), *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180, cwd=tmp_path)


def one_line(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    lines = [line for line in proc.stderr.splitlines() if not line.startswith(("[INFO]", "[WARN]"))]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.mark.ros
def test_edt_sim_process_refuses_in_one_line(tmp_path):
    one_line(run_cli(tmp_path, "--ros-args", "--params-file", "missing.yaml", *RUN),
             "edt_sim: cannot read the params file missing.yaml: No such file or directory")
    one_line(run_cli(tmp_path, "--ros-args", "-p", "tether.lenght:=100.0", *RUN), "did you mean tether.length?")
    (tmp_path / "f").write_text("x")
    one_line(run_cli(tmp_path, "--ros-args", *RUN, "-p", "sim.log:=true", "-p", f"sim.log_path:={tmp_path}/f/r.mcap"),
             "is a file, not a directory")


@pytest.mark.ros
def test_read_only_file_system_is_one_line(tmp_path):
    """A read-only tmpfs mounted in a private mount namespace (unshare -m): it vanishes with the process."""
    target = tmp_path / "ro"
    target.mkdir()
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o ro,size=64k tmpfs {target}"],
                           capture_output=True) if shutil.which("unshare") else None
    if probe is None or probe.returncode != 0:
        pytest.skip("cannot mount a read-only file system here (needs root and unshare)")
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.run(["unshare", "-m", "sh", "-c", f'mount -t tmpfs -o ro,size=64k tmpfs {target} && exec "$@"',
                           "sh", str(BIN / "edt-sim"), "--ros-args", *RUN, "-p", "sim.log:=true",
                           "-p", f"sim.log_path:={target}/run.mcap"],
                          env=env, capture_output=True, text=True, timeout=180)
    one_line(proc, f"cannot create the log {target}/run.mcap: Read-only file system")


BLOCK = textwrap.dedent('''
    import importlib.abc, sys
    BLOCKED = set(sys.argv[1].split(","))
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    sys.meta_path.insert(0, Block())
    from edt_ros import entry
    sys.argv = [sys.argv[2], *sys.argv[3:]]
    sys.exit(getattr(entry, sys.argv[0].split("-")[1])())
''')


@pytest.mark.parametrize(("blocked", "program", "args", "needs"), [
    ("rclpy", "edt-sim", ["--help"], "needs ROS 2 Jazzy's Python packages (No module named 'rclpy')"),
    ("rclpy", "edt-sim", ["--ros-args", "-p", "sim.log:=false"], "pip install 'ros-jazzy-rclpy[fastrtps]==7.1.6'"),
    ("std_msgs", "edt-controller", [], "needs ROS 2 Jazzy's Python packages (No module named 'std_msgs"),
    ("rclpy", "edt-play", ["run.mcap"], "needs ROS 2 Jazzy's Python packages"),
    ("rosbags", "edt-analyze", ["run.mcap"], "needs the MCAP libraries (No module named 'rosbags'): "
                                             "pip install 'edt-sim[analyze]'"),
    ("mcap", "edt-sim", ["--help"], "pip install 'edt-sim[analyze]'"),
])
def test_commands_say_what_to_install(tmp_path, blocked, program, args, needs):
    proc = run_cli(tmp_path, blocked, program, *args, code=BLOCK)
    one_line(proc, f"{program}: ", needs)


def test_the_analyze_extra_declares_the_mcap_libraries_pinned_in_constraints():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    extra = {req.split(">")[0].split("=")[0].strip() for req in project["optional-dependencies"]["analyze"]}
    assert extra == {"mcap", "rosbags"}
    pins = {line.split("==")[0].lower() for line in (REPO / "constraints.txt").read_text().splitlines()
            if "==" in line and not line.startswith("#")}
    assert extra <= pins
    assert "'.[test,analyze,sweep]'" in (REPO / "Makefile").read_text()
    sweep = {req.split(">")[0].split("=")[0].split("[")[0].strip() for req in project["optional-dependencies"]["sweep"]}
    assert sweep == {"dask", "pyarrow", "pandas", "zarr"} and sweep <= pins
    assert all(target.startswith("edt_ros.entry:") for name, target in project["scripts"].items()
               if name.replace("_", "-") in ("edt-sim", "edt-controller", "edt-play", "edt-analyze"))
