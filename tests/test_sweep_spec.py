"""Campaign files: validation (one error naming the key), expansion into runs, reproducible draws."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from edt_dynamics.orbit import orbital_period
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_sweep.spec import load_spec, spec_from_dict

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "config" / "sweeps"


def spec(**doc):
    return spec_from_dict(doc, ROOT / "config")


def test_shipped_campaigns_load():
    grid = load_spec(SWEEPS / "length_current.yaml")
    assert grid.size == 20 and grid.axes == ["tether.length", "scenario.current"]
    assert grid.duration == pytest.approx(orbital_period(6778137.0, 398600441800000.0))
    assert grid.grid["scenario.current"] == [0.0, 0.5, 1.0, 1.5, 2.0]
    mc = load_spec(SWEEPS / "monte_carlo_libration.yaml")
    assert mc.size == 200 and not mc.grid and len(mc.random) >= 3
    gains = load_spec(SWEEPS / "controller_gains.yaml")
    assert gains.size == 8 and gains.program.kind == "damping"
    assert {r.program.law["k_alpha"] for r in gains.runs()} == {0.0, 2500.0, 5000.0, 10000.0}


def test_grid_is_the_product_last_axis_fastest():
    s = spec(grid={"tether.length": [1e4, 2e4], "scenario.current": {"start": 0.0, "stop": 1.0, "num": 3}})
    values = [r.values for r in s.runs()]
    assert values == [{"tether.length": L, "scenario.current": i} for L in (1e4, 2e4) for i in (0.0, 0.5, 1.0)]
    assert [r.run_id for r in s.runs()] == [f"r{k:05d}" for k in range(6)]
    cfg = s.run(4).config()
    assert cfg.tether.length == 2e4 and cfg.scenario.current == 0.5


def test_log_range_and_nested_axis_names():
    s = spec(grid={"tether": {"damping": {"start": 0.01, "stop": 1.0, "num": 3, "log": True}}})
    assert s.grid["tether.damping"] == pytest.approx([0.01, 0.1, 1.0])


def test_random_draws_are_reproducible_alone_and_follow_their_law():
    s = spec(seed=42, random={"samples": 4000, "axes": {
        "scenario.initial_alpha_deg": {"normal": [1.0, 2.0]},
        "tether.damping": {"log_uniform": [0.01, 1.0]},
        "scenario.initial_beta_deg": {"uniform": [-3.0, 3.0]}}})
    runs = s.runs()
    alpha = np.array([r.values["scenario.initial_alpha_deg"] for r in runs])
    damping = np.array([r.values["tether.damping"] for r in runs])
    beta = np.array([r.values["scenario.initial_beta_deg"] for r in runs])
    assert abs(alpha.mean() - 1.0) < 0.1 and abs(alpha.std() - 2.0) < 0.1
    assert damping.min() >= 0.01 and damping.max() < 1.0 and abs(np.log10(damping).mean() + 1.0) < 0.03
    assert beta.min() >= -3.0 and beta.max() < 3.0 and abs(beta.mean()) < 0.1
    # a run's draw depends on (seed, index) only: the same in a fresh expansion, different for another seed
    assert spec(seed=42, random=s.source["random"]).run(1234).values == runs[1234].values
    assert spec(seed=43, random=s.source["random"]).run(1234).values != runs[1234].values


def test_grid_times_samples():
    s = spec(grid={"tether.length": [1e4, 2e4]}, random={"samples": 3, "axes": {"tether.damping": {"uniform": [0, 1]}}})
    assert s.size == 6
    assert [r.values["tether.length"] for r in s.runs()] == [1e4] * 3 + [2e4] * 3


def test_run_block_and_program():
    period = orbital_period(6778137.0, 398600441800000.0)
    assert spec(run={"orbits": 2.5}).duration == pytest.approx(2.5 * period)
    s = spec(run={"duration": 300.0, "output_interval": 5.0}, program={"kind": "damping", "k_alpha": 100.0},
             grid={"program.k_alpha": [0.0, 2000.0]})
    assert (s.duration, s.output_interval) == (300.0, 5.0)
    assert [r.program.law["k_alpha"] for r in s.runs()] == [0.0, 2000.0]
    assert s.runs()[0].flat == s.base_flat  # a program axis leaves the model alone


def test_base_and_set():
    s = spec(base="mission.yaml", set={"discretization.num_elements": 4})
    cfg = s.run(0).config()
    assert cfg.model.orbit_state == "cartesian" and cfg.discretization.num_elements == 4
    assert spec().run(0).config() == SimulationConfig()


@pytest.mark.parametrize("doc, key, text", [
    ({"grids": {}}, "grids", "is not a campaign key"),
    ({"grid": {"tether.lenght": [1.0]}}, "grid.tether.lenght", "is not a parameter of 'tether'"),
    ({"grid": {"tether.length": [1e4, -5.0]}}, "grid.tether.length[1]", "out of range"),
    ({"grid": {"tether.length": []}}, "grid.tether.length", "non-empty list"),
    ({"grid": {"body_a.inertia": [[1, 2, 3]]}}, "grid.body_a.inertia", "is a vector"),
    ({"grid": {"scenario.current": {"start": 0, "stop": 1}}}, "grid.scenario.current.num", "is missing"),
    ({"grid": {"foo": [1]}}, "grid.foo", "is not a parameter"),
    ({"random": {"samples": 0, "axes": {"tether.damping": {"uniform": [0, 1]}}}}, "random.samples", ">= 1"),
    ({"random": {"samples": 2, "axes": {"tether.damping": {"gauss": [0, 1]}}}}, "random.axes.tether.damping",
     "must be one of"),
    ({"random": {"samples": 2, "axes": {"tether.damping": {"normal": [0, -1]}}}},
     "random.axes.tether.damping.normal", "standard deviation"),
    ({"random": {"samples": 2, "axes": {"tether.damping": {"log_uniform": [0, 1]}}}},
     "random.axes.tether.damping.log_uniform", "low must be > 0"),
    ({"random": {"samples": 2, "axes": {"discretization.num_elements": {"uniform": [2, 9]}}}},
     "random.axes.discretization.num_elements", "not a real parameter"),
    ({"run": {"orbits": 1, "duration": 5.0}}, "run", "not both"),
    ({"run": {"duration": -1.0}}, "run.duration", "out of range"),
    ({"program": {"kind": "pid"}}, "program.kind", "one of constant, schedule, damping"),
    ({"program": {"kind": "constant", "k_alpha": 1.0}}, "program.k_alpha", "not a parameter of program kind"),
    ({"program": {"kind": "schedule", "steps": [[0, 1.0], [0, 2.0]]}}, "program.steps[1]", "increasing"),
    ({"program": {"kind": "damping", "current_min": 3.0}}, "program.current_min", "exceeds program.current_max"),
    ({"grid": {"program.k_alpha": [1.0]}}, "grid.program.k_alpha", "not a parameter of program kind 'constant'"),
    ({"program": {"kind": "damping"}, "random": {"samples": 2, "axes": {"program.filter_stages": {"uniform": [1, 3]}}}},
     "random.axes.program.filter_stages", "is an integer parameter"),
    ({"base": "no-such.yaml"}, "base", "no such params file"),
    ({"seed": -1}, "seed", ">= 0"),
    ({"set": {"tether.length": "long"}}, "set", "tether.length"),
])
def test_bad_campaigns_fail_with_the_key(doc, key, text):
    with pytest.raises(ParameterError) as err:
        spec(**doc)
    message = str(err.value)
    assert message.startswith(key) and text in message and "\n" not in message


def test_a_bad_combination_fails_only_its_run():
    """e = 0 and the classical orbit state are each valid on the (Cartesian) base; together they are not."""
    s = spec(set={"model.orbit_state": "cartesian"},
             grid={"model.orbit_state": ["cartesian", "classical"], "orbit.eccentricity": [0.001, 0.0]})
    assert [s.run(k).config().orbit.eccentricity for k in range(3)] == [0.001, 0.0, 0.001]
    with pytest.raises(ParameterError, match="orbit.eccentricity .* model.orbit_state"):
        s.run(3).config()


def test_a_program_draw_out_of_range_fails_only_its_run():
    s = spec(program={"kind": "damping"}, random={"samples": 50, "axes": {"program.k_alpha": {"normal": [0.0, 1e3]}}})
    runs = s.runs()
    bad = [r for r in runs if r.values["program.k_alpha"] < 0]
    good = [r for r in runs if r.values["program.k_alpha"] >= 0]
    assert bad and good
    with pytest.raises(ParameterError, match=r"^program.k_alpha = -.* is out of range: must be >= 0"):
        bad[0].config()
    assert good[0].program.law["k_alpha"] == good[0].values["program.k_alpha"] and good[0].config()


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_spec(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid:\n  tether.length: [1e4\n")
    with pytest.raises(ParameterError, match="not valid YAML at line"):
        load_spec(bad)
    bad.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ParameterError, match="not a text file"):
        load_spec(bad)


def test_digest_changes_with_what_decides_the_runs():
    a, b = spec(grid={"tether.length": [1e4]}), spec(grid={"tether.length": [2e4]})
    assert a.digest() == spec(grid={"tether.length": [1e4]}).digest() != b.digest()
    assert spec(seed=1).digest() != spec(seed=2).digest()
    assert type(a).from_json(a.to_json()).digest() == a.digest()
    assert not math.isnan(a.duration)
