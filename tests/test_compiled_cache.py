"""Compiled physics cannot go stale: numba's cache is keyed by the sources (edt_dynamics._jit).

numba checks a cached function against its own file only, so a C callback in
one module would keep running another module's old kernels after an edit.
The fast tests check the key (any byte of any source changes the cache
directory; numba is pointed at it). The slow test does what a developer does:
run, edit a kernel in a copy of the package, run again, and sees the edit
through both the Python residual and IDA's compiled callback.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from edt_dynamics import _jit

PACKAGE = Path(_jit.__file__).resolve().parent


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "edt_dynamics", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _run(root: Path, code: str, cache: Path, jit: bool = True) -> str:
    """Run ``code`` with the package copy at ``root`` first on the path (a fresh process, in ``root``: not this checkout)."""
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache))
    if not jit:
        env["EDT_NO_JIT"] = "1"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip().splitlines()[-1]


CACHE_DIR = "from edt_dynamics import _jit; print(_jit.cache_directory())"


def test_any_source_edit_moves_the_cache_directory(tmp_path):
    root = _copy(tmp_path)
    before = _run(root, CACHE_DIR, tmp_path / "cache", jit=False)
    assert Path(before).parent == tmp_path / "cache" and Path(before).is_dir()
    assert _run(root, CACHE_DIR, tmp_path / "cache", jit=False) == before  # same sources, same cache
    kernels = root / "edt_dynamics" / "tether" / "tension.py"  # a file no C callback is defined in
    kernels.write_text(kernels.read_text() + "\n# an edit\n")
    after = _run(root, CACHE_DIR, tmp_path / "cache", jit=False)
    assert after != before and Path(after).parent == tmp_path / "cache"


def test_numba_compiles_into_the_keyed_directory():
    import numba

    from edt_dynamics import kernels  # noqa: F401  (decorates the kernels)

    assert Path(numba.config.CACHE_DIR) == _jit.cache_directory()
    assert _jit.source_hash()[:16] in numba.config.CACHE_DIR


PROBE = """
import json
import numpy as np
import edt_dynamics.kernels as K
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation
sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 2}))
assert sim.integrator._residual_c is not None  # IDA calls the compiled residual
y0 = sim.y.copy()
res = np.zeros_like(y0)
sim.model.residual(0.0, y0, np.zeros_like(y0), res)
y = sim.run(20.0, 20.0).y[-1]
print(json.dumps({"kernels": K.__file__, "res0": res[0], "a": y[0]}))
"""


@pytest.mark.slow
def test_an_edited_kernel_runs_in_every_path(tmp_path):
    """Two full compiles of the package (a few minutes): slow."""
    root, cache = _copy(tmp_path), tmp_path / "cache"
    before = json.loads(_run(root, PROBE, cache))
    assert before["kernels"].startswith(str(root))
    again = json.loads(_run(root, PROBE, cache))  # from the cache
    assert again == before
    source = root / "edt_dynamics" / "kernels.py"
    text = source.read_text()
    anchor = "    for i in range(S.N_GLOBAL):\n        res[i] = yp[i] - g_dot[i]\n"
    assert text.count(anchor) == 1
    source.write_text(text.replace(anchor, anchor + "    res[0] += 1.0  # the edit: a' = rate + 1 m/s\n"))
    after = json.loads(_run(root, PROBE, cache))
    assert after["res0"] == pytest.approx(before["res0"] + 1.0, abs=1e-9)  # the Python residual
    assert after["a"] - before["a"] == pytest.approx(-20.0, rel=0.05)  # IDA's compiled callback: 20 s at -1 m/s
