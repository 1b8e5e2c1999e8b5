"""The model's residual R(t, y, y') as a C function that IDA calls without Python.

:meth:`EDTModel.residual` passes the model's constants to the compiled
kernel as two packed arrays (:func:`edt_dynamics.kernels.pack_model`). A C
callback cannot take numpy arrays, so their addresses and lengths go into a
small *table* (int64 words, :data:`TABLE`) whose address IDA hands to the
callback as its user data. The C function (:func:`_residual`, a numba
``cfunc``) rebuilds array views from the table and calls the same kernel,
:func:`edt_dynamics.kernels.residual_packed`, so the numbers are the ones
the Python path computes (a test checks they agree bit for bit).

Only forms the packed kernel evaluates by itself are compiled this way: the
physical model and manufactured solutions with harmonic time functions.
Any other forcing is called from Python, so the model keeps the Python
callback (:func:`residual_table` returns None).
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, types

from . import kernels as K
from ._cpointers import f64_at, i32_at, vector_data, void_as_i64
from ._jit import ENABLED

#: Words of the table: state size, then address and length of fb, ib, the (3, 1) and (3,) zero forcings.
TABLE = ("n", "fb", "fb_len", "ib", "ib_len", "no_forcing", "zero3")


def residual_table(model) -> tuple[int, np.ndarray, list] | None:
    """``(cfunc address, table, kept arrays)`` for IDA's residual of ``model``, or None (Python callback).

    The table must stay alive as long as IDA uses it, and be refreshed with
    :func:`repack` if the model's packed arrays may have been rebuilt.
    """
    if not ENABLED:
        return None
    table = np.zeros(len(TABLE), dtype=np.int64)
    keep = repack(model, table)
    return (None if keep is None else (_residual.address, table, keep))


def repack(model, table: np.ndarray) -> list | None:
    """Write the addresses of the model's packed arrays into ``table``; returns them (keep them alive).

    None if the model's forcing has to be called from Python.
    """
    fb, ib, forcing_in_python = model.packed()
    if forcing_in_python:
        return None
    arrays = (fb, ib, model._no_forcing, model._zero3)
    for a, dtype in zip(arrays, (np.float64, np.int32, np.float64, np.float64), strict=True):
        if a.dtype != dtype or not a.flags.c_contiguous:
            raise TypeError(f"packed model array of {a.dtype} is not a contiguous {np.dtype(dtype)} array")
    table[:] = (model.layout.size, fb.ctypes.data, fb.size, ib.ctypes.data, ib.size,
                model._no_forcing.ctypes.data, model._zero3.ctypes.data)
    return list(arrays)


if ENABLED:

    @cfunc(types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr, types.voidptr), cache=True)
    def _residual(t, yy, yp, rr, user_data):
        """IDA's residual: ``int (t, N_Vector y, N_Vector y', N_Vector res, void* table)``."""
        w = carray(void_as_i64(user_data), (len(TABLE),))
        n = w[0]
        fb, ib = carray(f64_at(w[1]), (w[2],)), carray(i32_at(w[3]), (w[4],))
        no_forcing, zero3 = carray(f64_at(w[5]), (3, 1)), carray(f64_at(w[6]), (3,))
        y, yd = carray(f64_at(vector_data(yy)), (n,)), carray(f64_at(vector_data(yp)), (n,))
        res = carray(f64_at(vector_data(rr)), (n,))
        K.residual_packed(t, y, yd, res, fb, ib, no_forcing, zero3, False)
        return 0
