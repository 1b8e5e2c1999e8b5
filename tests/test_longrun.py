"""Long runs stay physical (issue 10): the default scenario over 20 orbits at N_e = 10 and 32 (slow), and the
long-run study's own bookkeeping (fast)."""

import json

import numpy as np
import pytest

from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.studies.longrun import compare_decay, long_run, main, table


def test_the_study_summarises_orbit_by_orbit(tmp_path):
    """Two short 'orbits' (a shortened period) at N_e = 4: summaries, decay bookkeeping, table and JSON."""
    cfg = SimulationConfig().replace(discretization={"num_elements": 4})
    run = long_run(cfg, 1, sample=250.0)
    assert len(run.orbits) == 1 and run.failed is None
    o = run.orbits[0]
    assert 0.0 < o.tension_min < o.tension_max < 10.0 and o.slack_fraction_max == 0.0
    assert -8000.0 < o.decay < -4000.0  # m per orbit at 1 A (electrodynamic drag)
    assert "| FEM N_e = 4 | 1 |" in table([run], run)
    assert run.health["level"] in ("ok", "warn")
    rc = main(["--orbits", "1", "--elements", "4", "--reference", "4", "--sample", "500", "--out", str(tmp_path)])
    assert rc == 0
    stored = json.loads((tmp_path / "longrun.json").read_text())
    assert stored[0]["orbits"][0]["decay"] == pytest.approx(o.decay, rel=1e-9)


@pytest.mark.slow
def test_twenty_orbits_at_the_default_mesh_and_at_32_elements():
    """The acceptance run of issue 10: tension 2-6 N and body rates < 0.01 rad/s for 20 orbits at N_e = 10
    and 32, no slack, health ok, and the per-orbit decay of N_e = 10 within 1 % of N_e = 32's."""
    runs = {}
    for n in (10, 32):
        run = long_run(SimulationConfig().replace(discretization={"num_elements": n}), 20)
        assert run.failed is None and len(run.orbits) == 20
        assert min(o.tension_min for o in run.orbits) > 2.0 and max(o.tension_max for o in run.orbits) < 6.0
        assert max(max(o.body_rate_A_max, o.body_rate_B_max) for o in run.orbits) < 0.01
        assert max(o.slack_fraction_max for o in run.orbits) == 0.0
        assert run.health["level"] == "ok"
        runs[n] = run
    assert compare_decay(runs[10], runs[32]) < 0.01
    # no libration growth in the converged model: the last orbit's range is the first's
    first, last = runs[32].orbits[1], runs[32].orbits[-1]
    assert np.isclose(last.alpha_min_deg, first.alpha_min_deg, atol=0.5)
