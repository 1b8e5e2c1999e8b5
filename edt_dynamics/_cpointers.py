"""Reading C memory from compiled code: numba intrinsics that turn addresses into typed pointers.

The C callbacks of :mod:`edt_dynamics.sundials` and
:mod:`edt_dynamics.residual_callback` receive ``void*`` arguments (N_Vectors,
tables of addresses); ``numba.carray`` needs typed pointers. Each cast here
is one LLVM instruction.
"""

from __future__ import annotations

from numba import types
from numba.extending import intrinsic


def _cast(source, target):
    """An intrinsic ``source -> target*`` (``int64`` address or ``voidptr``)."""

    @intrinsic
    def cast(typingctx, x):
        sig = types.CPointer(target)(source)

        def codegen(context, builder, signature, args):
            ptr = context.get_value_type(types.CPointer(target))
            return builder.inttoptr(args[0], ptr) if source is types.int64 else builder.bitcast(args[0], ptr)

        return sig, codegen

    return cast


f64_at = _cast(types.int64, types.float64)  #: address -> double*
i32_at = _cast(types.int64, types.int32)  #: address -> int32*
i64_at = _cast(types.int64, types.int64)  #: address -> int64*
void_as_f64 = _cast(types.voidptr, types.float64)  #: void* -> double*
void_as_i64 = _cast(types.voidptr, types.int64)  #: void* -> int64*


@intrinsic
def vector_data(typingctx, v):
    """The data address of a serial N_Vector: ``v->content->data``.

    ``N_Vector`` starts with its content; the serial content is
    ``{int32 length, int own_data, double* data}`` (SUNDIALS 7.9 with 32-bit
    indices), so the data pointer is its second 8-byte word. The direct
    path's guard checks this against ``N_VGetArrayPointer`` and the index
    width against the library before any callback runs
    (:func:`edt_dynamics.sundials.direct_path_problem`).
    """
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        i64p = context.get_value_type(types.CPointer(types.int64))
        content = builder.inttoptr(builder.load(builder.bitcast(args[0], i64p)), i64p)
        return builder.load(builder.gep(content, [context.get_constant(types.intp, 1)]))

    return sig, codegen
