"""The model's residual R(t, y, y') as a C function that IDA calls without Python.

:meth:`EDTModel.residual` passes tuples of arrays and scalars to the
compiled kernel. A C callback cannot take those, so they are packed into a
*table*: three 8-byte words per leaf of the flattened argument tuples (the
address and shape of an array, or the value of a scalar), in the fixed
order of :data:`PHYSICAL` / :data:`HARMONIC`. The C function
(:func:`_physical` or :func:`_harmonic`, numba ``cfunc``) rebuilds the tuples
as array views and calls the same kernels, so the numbers are the ones the
Python path computes (a test checks they agree bit for bit).

Only the model's own forms are compiled this way: the physical model and
manufactured solutions with harmonic time functions (both MMS studies).
Anything else keeps the Python callback (:func:`residual_table` returns None).
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, types

from . import kernels as K
from ._cpointers import f64_at, i32_at, vector_data, void_as_f64, void_as_i64
from ._jit import ENABLED

#: Kinds of the leaves, in order: i int, b bool, f float, F1/F2 float64 arrays, I1 int32 array.
_DISC = ("i", "F2", "F1", "i", "I1", "I1", "F1", "I1", "I1", "F1", "F1", "F1", "F2", "f")
_MASS = ("I1", "I1", "F1")
_PRM = ("f", "f", "f", "f", "b", "f", "f", "f", "F1", "F1", "F1", "F1", "b", "b", "b", "b")
_DIP = ("f", "F1", "f", "f", "f")
_COMMON = ("i",) + _DISC + _MASS + _PRM + _DIP  # the state size first
PHYSICAL = _COMMON + ("F2", "F1")  # f_T_O (3, 1) and f_L_O (3,) placeholders
HARMONIC = _COMMON + ("F2", "F2", "F2", "F2", "F2", "F2", "F1")  # harmonics, S, S', S'', S_end, S'_end, s


def _kind(x) -> str:
    if isinstance(x, np.ndarray):
        code = {np.dtype(np.float64): "F", np.dtype(np.int32): "I"}.get(x.dtype)
        if code is None or x.ndim not in (1, 2) or not x.flags.c_contiguous:
            raise TypeError(f"cannot pass a {x.dtype} array of shape {x.shape} to the C residual")
        return f"{code}{x.ndim}"
    if isinstance(x, bool | np.bool_):
        return "b"
    if isinstance(x, int | np.integer):
        return "i"
    if isinstance(x, float | np.floating):
        return "f"
    raise TypeError(f"cannot pass {type(x).__name__} to the C residual")


def pack(leaves: list, kinds: tuple, table: np.ndarray) -> list:
    """Write ``leaves`` into ``table`` (float64, 3 words each); returns the arrays that must stay alive."""
    found = tuple(_kind(x) for x in leaves)
    if found != kinds:
        raise TypeError(f"the residual's arguments changed: expected leaves {kinds}, found {found}; "
                        "update edt_dynamics.residual_callback")
    ints = table.view(np.int64)
    keep = []
    for j, x in enumerate(leaves):
        if isinstance(x, np.ndarray):
            ints[3 * j] = x.ctypes.data
            ints[3 * j + 1] = x.shape[0]
            ints[3 * j + 2] = x.shape[1] if x.ndim == 2 else 0
            keep.append(x)
        elif isinstance(x, float | np.floating):
            table[3 * j] = float(x)
        else:
            ints[3 * j] = int(x)
    return keep


def residual_table(model) -> tuple[int, np.ndarray, list] | None:
    """``(cfunc address, table, kept arrays)`` for IDA's residual of ``model``, or None (Python callback).

    The table must be re-packed with :func:`repack` when the model's inputs
    change (a new current), and must stay alive as long as IDA uses it.
    """
    if not ENABLED:
        return None
    kinds, leaves = _leaves(model)
    if kinds is None:
        return None
    table = np.zeros(3 * len(kinds))
    keep = pack(leaves, kinds, table)
    return (_physical if kinds is PHYSICAL else _harmonic).address, table, keep


def repack(model, table: np.ndarray) -> list:
    """Refresh ``table`` in place from the model's current inputs."""
    kinds, leaves = _leaves(model)
    return pack(leaves, kinds, table)


def _leaves(model) -> tuple[tuple | None, list]:
    common = [model.layout.size, *model._disc, *model._mass, *model._prm, *model._dip]
    forcing = model.forcing
    if forcing is None:
        return PHYSICAL, common + [model._no_forcing, model._zero3]
    from .mms.manufactured import ManufacturedForcing

    # only ManufacturedForcing's own evaluation is compiled here (a subclass may change what it returns)
    harmonics = getattr(forcing, "_harmonics", None)
    if type(forcing).__call__ is not ManufacturedForcing.__call__ or harmonics is None:
        return None, []
    return HARMONIC, common + [harmonics, *forcing._spatial_tables(model), model.s_quad]


# --------------------------------------------------------------------------- reading the table (compiled)
if ENABLED:
    from ._jit import jit

    # Leaf j of the table: words 3j .. 3j + 2 (see pack). Leaf numbers below follow _COMMON:
    # 0 n | disc 1-14 | mass 15-17 | prm 18-33 | dip 34-38 | extras from 39.
    @jit
    def _F1(t, j):
        return carray(f64_at(t[3 * j]), (t[3 * j + 1],))

    @jit
    def _F2(t, j):
        return carray(f64_at(t[3 * j]), (t[3 * j + 1], t[3 * j + 2]))

    @jit
    def _I1(t, j):
        return carray(i32_at(t[3 * j]), (t[3 * j + 1],))

    @jit
    def _args(t, f):
        """The kernel's (n, disc, mass, prm, dip) from the table's words as int64 (``t``) and float64 (``f``)."""
        disc = (t[3 * 1], _F2(t, 2), _F1(t, 3), t[3 * 4], _I1(t, 5), _I1(t, 6), _F1(t, 7), _I1(t, 8), _I1(t, 9),
                _F1(t, 10), _F1(t, 11), _F1(t, 12), _F2(t, 13), f[3 * 14])
        mass = (_I1(t, 15), _I1(t, 16), _F1(t, 17))
        prm = (f[3 * 18], f[3 * 19], f[3 * 20], f[3 * 21], t[3 * 22] != 0, f[3 * 23], f[3 * 24], f[3 * 25],
               _F1(t, 26), _F1(t, 27), _F1(t, 28), _F1(t, 29), t[3 * 30] != 0, t[3 * 31] != 0, t[3 * 32] != 0,
               t[3 * 33] != 0)
        dip = (f[3 * 34], _F1(t, 35), f[3 * 36], f[3 * 37], f[3 * 38])
        return t[0], disc, mass, prm, dip

    @jit
    def _vectors(yy, yp, rr, n):
        """y, y', res: array views of IDA's N_Vectors."""
        return (carray(f64_at(vector_data(yy)), (n,)), carray(f64_at(vector_data(yp)), (n,)),
                carray(f64_at(vector_data(rr)), (n,)))

    _SIG = types.int32(types.float64, types.voidptr, types.voidptr, types.voidptr, types.voidptr)
    _N_PHYSICAL, _N_HARMONIC = 3 * len(PHYSICAL), 3 * len(HARMONIC)

    @cfunc(_SIG, cache=True)
    def _physical(t, yy, yp, rr, table):
        words, floats = carray(void_as_i64(table), (_N_PHYSICAL,)), carray(void_as_f64(table), (_N_PHYSICAL,))
        n, disc, mass, prm, dip = _args(words, floats)
        y, yd, res = _vectors(yy, yp, rr, n)
        K.residual(t, y, yd, res, disc, mass, prm, dip, _F2(words, 39), _F1(words, 40), False)
        return 0

    @cfunc(_SIG, cache=True)
    def _harmonic(t, yy, yp, rr, table):
        words, floats = carray(void_as_i64(table), (_N_HARMONIC,)), carray(void_as_f64(table), (_N_HARMONIC,))
        n, disc, mass, prm, dip = _args(words, floats)
        y, yd, res = _vectors(yy, yp, rr, n)
        f_T, f_L = K.harmonic_forcing(t, _F2(words, 39), _F2(words, 40), _F2(words, 41), _F2(words, 42),
                                      _F2(words, 43), _F2(words, 44), _F1(words, 45), y, prm, dip)
        K.residual(t, y, yd, res, disc, mass, prm, dip, f_T, f_L, True)
        return 0
