"""The manufactured problem's residual as a plain C function (see :mod:`edt_dynamics.residual_callback`).

Reads the same table as the production residual, and the forcing tables from
its ``mb`` words: IDA and the Jacobian's finite differences call it through
its address, exactly as they call the production one.
"""

from __future__ import annotations

from numba import cfunc

from .._ccall import PLAIN_RESIDUAL
from .._jit import ENABLED
from . import kernels as MK

if ENABLED:
    from ..residual_callback import table_arrays

    @cfunc(PLAIN_RESIDUAL, cache=True)
    def _plain(t, y, yp, res, table):
        """:func:`edt_dynamics.mms.kernels.residual` from the table's arrays."""
        y, yp, res, fb, ib, mb = table_arrays(table, y, yp, res)
        MK.residual(t, y, yp, res, fb, ib, mb)
        return 0


def address() -> int:
    """Address of the manufactured problem's plain residual."""
    return _plain.address
