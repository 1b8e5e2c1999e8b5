"""Calling a residual by its C address from compiled code.

A model's residual is a C function of the plain signature
``int residual(double t, double* y, double* yp, double* res, int64* table)``
(:data:`PLAIN_RESIDUAL`): the production one in
:mod:`edt_dynamics.residual_callback`, a verification one such as the
manufactured solution's in :mod:`edt_dynamics.mms.callback`. IDA's callback
and the Jacobian's finite differences call whichever the model has through
its address, so neither needs to know which it is, and the address is a run-
time argument: nothing process-specific is compiled into cached code (numba
does not cache functions that take other compiled functions as arguments).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

#: numba signature of a plain residual (the C function behind every address passed to :func:`call_residual`)
PLAIN_RESIDUAL = types.int32(types.float64, types.CPointer(types.float64), types.CPointer(types.float64),
                             types.CPointer(types.float64), types.CPointer(types.int64))


@intrinsic
def call_residual(typingctx, address, t, y, yp, res, table):
    """``address(t, y.data, yp.data, res.data, table)``.

    ``y, yp, res`` are float64 arrays; ``table`` is an int64 address or a void*.
    """
    sig = types.int32(types.int64, types.float64, y, yp, res, table)

    def codegen(context, builder, signature, args):
        f64p, i64p = ir.DoubleType().as_pointer(), ir.IntType(64).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [ir.DoubleType(), f64p, f64p, f64p, i64p])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        data = [context.make_array(ty)(context, builder, value).data
                for ty, value in zip(signature.args[2:5], args[2:5], strict=True)]
        table_ptr = (builder.bitcast(args[5], i64p) if signature.args[5] == types.voidptr
                     else builder.inttoptr(args[5], i64p))
        return builder.call(fn, [args[1], *[builder.bitcast(d, f64p) for d in data], table_ptr])

    return sig, codegen
