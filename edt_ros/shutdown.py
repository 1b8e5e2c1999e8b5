"""How the simulation node stops on SIGINT, SIGTERM or SIGHUP, at any moment: exit 0, the log finished (no rclpy).

rclpy's default handlers (what ``rclpy.init`` installs unless told otherwise)
shut the context down from inside the signal and leave SIGINT's
``KeyboardInterrupt`` to land wherever the main thread is: in the middle of a
publish ("publisher's context is invalid", exit 1 with a traceback) or between
a sample's publish and its log record (a sample on the wire that the log lacks).
So the node starts rclpy with ``signal_handler_options=SignalHandlerOptions.NO``
and installs :data:`signals` instead. Its handler has two modes:

deferred (the default)
    The signal is recorded (:attr:`Signals.received`) and nothing is
    interrupted. The spin loop looks at it between callbacks, i.e. within one
    tick (20 ms at full speed) or the spin timeout (0.1 s); the node then
    finishes its log and shuts rclpy down. A sample is published and logged,
    or neither.
interruptible (``with signals.interruptible():``)
    Around start-up work that is long and writes nothing (the imports,
    ``rclpy.init``, reading the parameters, the Simulation build with its
    numba compilation: 40 s on a first run), the first signal raises
    :class:`Interrupted` at once. Entering the block raises it too if a signal
    came before. The handler raises once; later signals are only recorded,
    so the clean-up that follows (finishing the log) is not interrupted.

A stop by signal is a normal end of the run: exit code 0 for each of the
three signals (3 if the run had left physics, as at any end).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator

#: The signals that end a run cleanly.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(BaseException):
    """A stop signal arrived during interruptible start-up work (a BaseException, like KeyboardInterrupt)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


class Signals:
    """The stop signals' state: which came first, and whether start-up work may be interrupted now."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._interruptible = False
        self._raised = False
        self.installed = False

    @property
    def name(self) -> str:
        """Name of the first signal received (``SIGINT``), or ``""``."""
        return signal.Signals(self.received).name if self.received else ""

    def install(self) -> None:
        """Handle :data:`STOP_SIGNALS` (main thread only; idempotent)."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._handle)
        self.installed = True

    def _handle(self, signum: int, frame) -> None:
        if self.received is None:
            self.received = signum
        if self._interruptible and not self._raised:
            if _in_finaliser(frame):
                # raised inside a __del__, the exception would be printed ("Exception ignored in ...") and
                # lost; the signal is sent again shortly, to land outside the finaliser
                threading.Timer(0.01, os.kill, (os.getpid(), signum)).start()
                return
            self._interruptible, self._raised = False, True
            raise Interrupted(self.received)

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        """Let the first stop signal raise :class:`Interrupted` inside the block (at once if one came already)."""
        if self.received is not None and not self._raised:
            self._raised = True
            raise Interrupted(self.received)
        self._interruptible = not self._raised
        try:
            yield
        finally:
            self._interruptible = False


def _in_finaliser(frame) -> bool:
    """Whether the main thread was running an object's ``__del__`` (or something it called) when the signal came."""
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


#: The process's stop-signal state (the node's ``main`` and the ``edt-sim`` entry point install it).
signals = Signals()
