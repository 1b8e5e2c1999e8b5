"""The one place that configures numba for the compiled kernels.

``jit`` compiles with ``cache=True`` (compiled code is kept in ``__pycache__``,
so only the first run on a machine pays the compile time), ``nogil`` and
numpy's error model: a float division by zero gives inf or nan instead of
raising (the check on every division costs about a tenth of a residual, and
an exception cannot leave a C callback anyway; a non-finite residual makes
IDA cut its step and, if it persists, fail with a named flag).
``jit_reassociate`` also lets LLVM reorder sums (and fuse multiply-adds) so
that dot products vectorise: only for the Newton solve, whose rounding does
not reach the solution (IDA's error test decides the accuracy), never for
the model.
Setting ``EDT_NO_JIT=1`` runs everything as plain Python, e.g. to debug.
"""

from __future__ import annotations

import os

#: False when ``EDT_NO_JIT=1``: then C callbacks must be plain ctypes functions too
ENABLED = os.environ.get("EDT_NO_JIT") != "1"

if not ENABLED:
    def jit(func):
        return func

    jit_reassociate = jit
else:
    from numba import njit

    jit = njit(cache=True, nogil=True, error_model="numpy")
    jit_reassociate = njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
