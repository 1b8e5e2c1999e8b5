"""The one place that configures numba for the compiled kernels.

``jit`` compiles with ``cache=True``, so only the first run of a release on a
machine pays the compile time, ``nogil`` and
numpy's error model: a float division by zero gives inf or nan instead of
raising (the check on every division costs about a tenth of a residual, and
an exception cannot leave a C callback anyway; a non-finite residual makes
IDA cut its step and, if it persists, fail with a named flag).
``jit_reassociate`` also lets LLVM reorder sums (and fuse multiply-adds) so
that dot products vectorise: only for the Newton solve, whose rounding does
not reach the solution (IDA's error test decides the accuracy), never for
the model.
Setting ``EDT_NO_JIT=1`` runs everything as plain Python, e.g. to debug.

**Compiled code that cannot go stale.** numba checks a cached function
against its own source file only: a ``cfunc`` in one module that calls
kernels of another would keep running the old kernels after an edit there.
So the cache lives in a directory named after the project's version and a
hash of every source file of ``edt_dynamics`` (:func:`cache_directory`):
any edit or upgrade starts from an empty cache and recompiles everything.
It is under ``NUMBA_CACHE_DIR`` if that is set, else under the user's cache
directory; this module sets numba's cache directory before any kernel is
decorated (every compiled module imports it first).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from importlib import metadata
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def source_hash() -> str:
    """SHA-256 of the package's Python sources (relative path and bytes of each, in a fixed order)."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _version() -> str:
    try:
        return metadata.version("edt-sim")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown"


def _user_cache_root() -> Path:
    """The platform's per-user cache directory (falls back to the temporary directory)."""
    if sys.platform == "win32":
        root = os.environ.get("LOCALAPPDATA")
    elif sys.platform == "darwin":
        root = str(Path.home() / "Library" / "Caches")
    else:
        root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root or tempfile.gettempdir()) / "edt-sim"


def cache_directory() -> Path:
    """Where numba keeps this build's compiled kernels: ``<root>/numba-<version>-<source hash>``.

    Created if missing; if the root cannot be written, the temporary directory is the root.
    """
    root = Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else _user_cache_root()
    name = f"numba-{_version()}-{source_hash()[:16]}"
    try:
        (root / name).mkdir(parents=True, exist_ok=True)
    except OSError:
        root = Path(tempfile.gettempdir()) / "edt-sim"
        (root / name).mkdir(parents=True, exist_ok=True)
    return root / name

#: False when ``EDT_NO_JIT=1``: then C callbacks must be plain ctypes functions too
ENABLED = os.environ.get("EDT_NO_JIT") != "1"

if not ENABLED:
    def jit(func):
        return func

    jit_reassociate = jit
else:
    import numba
    from numba import njit

    numba.config.CACHE_DIR = str(cache_directory())

    jit = njit(cache=True, nogil=True, error_model="numpy")
    jit_reassociate = njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
