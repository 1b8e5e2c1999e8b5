"""The packed records (edt_dynamics.records): what the compiled code unpacks is what the model built, field by field."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
import pytest

from edt_dynamics import records as R
from edt_dynamics.model import EDTModel
from edt_dynamics.parameters import SimulationConfig

AMM = {"method": "amm", "transverse_modes": 4, "longitudinal_modes": 3}


def _equal(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("discretization", [{"num_elements": 3}, AMM])
@pytest.mark.parametrize("coupling", ["consistent", "paper"])
def test_unpack_returns_every_field_the_model_packed(discretization, coupling):
    model = EDTModel(SimulationConfig().replace(discretization=discretization, model={"end_coupling": coupling}))
    model.current = 2.5
    params, field, tether = R.unpack(*model.packed())
    for built, unpacked in ((model.params, params), (model.field, field), (model.tether_arrays, tether)):
        assert built._fields == unpacked._fields
        for name in built._fields:
            assert _equal(getattr(built, name), getattr(unpacked, name)), name
    assert field.current == 2.5 == model.field.current


def test_every_record_field_has_a_place_in_the_layout():
    placed = {name for kind in R.LAYOUT.values() for name in kind}
    fields = set(R.ModelParams._fields) | set(R.FieldParams._fields) | set(R.TetherArrays._fields)
    assert fields <= placed and placed - fields == {"n_points"}
    assert len(placed) == sum(len(kind) for kind in R.LAYOUT.values())  # no name in two kinds


def test_a_field_left_out_of_the_layout_is_an_error():
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 2}))
    Extended = namedtuple("Extended", R.ModelParams._fields + ("bias",))
    params = Extended(*model.params, bias=1.0)
    with pytest.raises(ValueError, match="bias"):
        R.pack(params, model.field, model.tether_arrays)


def test_the_current_lives_in_one_place():
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 2}))
    fb, _ = model.packed()
    model.current = -3.0
    assert fb[R.SLOT.current] == -3.0 and model.current == -3.0 and model.field.current == -3.0
    assert model.packed()[0] is fb  # updated in place: the C callback's table stays valid
