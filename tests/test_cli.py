"""The command-line tools end to end, in small form."""

import json
import subprocess
import sys

import numpy as np
import pytest

from edt_dynamics.cli import mms as mms_cli
from edt_dynamics.cli import run as run_cli


def test_edt_mms_fem_writes_table_json_and_figures(tmp_path, capsys):
    rc = mms_cli.main(["fem", "--elements", "2", "4", "--out", str(tmp_path), "--grid-s", "41",
                       "--grid-t", "8", "--rtol", "1e-10", "--atol", "1e-10", "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "u error" in out and "order" in out
    data = json.loads((tmp_path / "fem_convergence.json").read_text())
    assert data["elements"] == [2, 4]
    for c in "uvw":
        assert data[c]["ratio"][0] is None and data[c]["order"][1] > 3.0
    assert data["settings"]["rtol"] == 1e-10 and data["settings"]["wall_s"] > 0
    for name in ("fem_error.png", "fem_order.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_edt_mms_rejects_bad_elements(capsys):
    assert mms_cli.main(["fem", "--elements", "4", "4", "--quiet"]) == 2
    assert "distinct positive" in capsys.readouterr().err


@pytest.mark.parametrize("jobs", ["0", "-2"])
def test_edt_mms_rejects_a_bad_jobs_count(jobs, capsys):
    assert mms_cli.main(["fem", "--elements", "2", "--jobs", jobs, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--jobs" in err and ">= 1" in err


def test_edt_run_writes_summary_and_trajectory(tmp_path, capsys):
    rc = run_cli.main(["--out", str(tmp_path), "--duration", "60", "--elements", "4", "--quiet"])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenario"]["num_elements"] == 4 and summary["scenario"]["duration_s"] == 60.0
    assert summary["performance"]["nsteps"] > 0 and summary["tether"]["tension_min_N"] > 0
    data = np.load(tmp_path / "trajectory.npz")
    assert data["y"].shape[1] == len(data["names"]) and np.all(np.isfinite(data["y"]))
    assert "real-time factor" in capsys.readouterr().out


def test_edt_run_bad_config_fails_with_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("edt_sim:\n  ros__parameters:\n    tether:\n      length: -5.0\n")
    assert run_cli.main(["--config", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "tether.length" in err and "> 0" in err


@pytest.mark.parametrize("script", ["edt-mms", "edt-run", "edt-sim", "edt-analyze", "edt-controller"])
def test_console_scripts_are_installed(script):
    exe = __import__("pathlib").Path(sys.executable).with_name(script)
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "usage" in res.stdout
