"""The output sampler (diagnostics.Sampler) against the full snapshot it abbreviates."""

from __future__ import annotations

import numpy as np
import pytest

from edt_dynamics import state as S
from edt_dynamics.diagnostics import Sampler, snapshot
from edt_dynamics.frames import dcm_to_quat
from edt_dynamics.model import EDTModel
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation


@pytest.fixture(scope="module")
def moved():
    """A state some way into a run: libration, tether waves and tension away from their initial values."""
    sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 6}))
    sim.set_current(2.0)
    sim.advance(120.0)
    return sim


@pytest.mark.parametrize("points", ["nodes", "between"])
def test_sampler_gives_the_snapshot_positions_tension_and_strain(moved, points):
    model, y = moved.model, moved.y.copy()
    s = np.linspace(0.0, model.L, 7) if points == "nodes" else np.sort(np.random.default_rng(1).uniform(0, model.L, 11))
    y[S.QUAT_A] *= -1.3  # not unit, scalar part < 0: the same attitude
    sample, snap = Sampler(model, s)(y), snapshot(model, y, s)
    np.testing.assert_allclose(sample.r_A_N, snap.r_A_N, rtol=1e-13)
    np.testing.assert_allclose(sample.r_B_N, snap.r_B_N, rtol=1e-13)
    np.testing.assert_allclose(sample.quat_A, dcm_to_quat(snap.C_NA), atol=1e-15)
    np.testing.assert_allclose(sample.quat_B, dcm_to_quat(snap.C_NB), atol=1e-15)
    assert sample.quat_A[0] >= 0 and np.linalg.norm(sample.quat_A) == pytest.approx(1.0, abs=1e-15)
    # relative to P_A directly: snapshot's R_T_N - P_A_N loses ~1e-9 m to the orbital radius
    np.testing.assert_allclose(sample.points_rel_N, snap.R_T_N - snap.P_A_N[:, None], atol=1e-8)
    np.testing.assert_array_equal(sample.displacement, snap.displacement)
    np.testing.assert_array_equal(sample.tension, snap.tension)
    np.testing.assert_array_equal(sample.strain, snap.strain)
    assert np.ptp(snap.tension) > 0 and np.ptp(snap.displacement[0]) > 0  # a state that tests something


@pytest.mark.parametrize("slack", [True, False])
def test_sampler_tension_is_signed_and_slack_clips_it(moved, slack):
    model = EDTModel(moved.config.replace(tether={"slack": slack}))
    y = moved.y.copy()
    y[model.layout.q] *= -50.0  # a compressed tether: the paper's law pushes, a slack one does not
    s = np.linspace(0.0, model.L, 7)
    compressed = Sampler(model, s)(y)
    np.testing.assert_array_equal(compressed.tension, snapshot(model, y, s).tension)
    assert compressed.strain.min() < 0
    assert (compressed.tension.min() == 0.0) if slack else (compressed.tension.min() < 0.0)
