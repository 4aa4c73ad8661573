"""Ctrl-C and SIGTERM for the batch command-line tools: one line, no traceback.

A tool's entry point calls :func:`hold_stop_signals` as early as it can (before its heavy
imports); from then on SIGINT and SIGTERM are only noted.  Inside ``with raising():`` a
stop signal (or one noted before) raises :class:`Stopped` in the main thread, once; the
tool catches it, keeps what finished and exits with 128 + the signal number.  No rclpy,
nothing heavy imported here.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stopped(BaseException):
    """A stop signal arrived; ``signum`` is its number (BaseException, like Ctrl-C)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        """'SIGINT' or 'SIGTERM'."""
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process ended by it."""
        return 128 + self.signum


class _State:
    installed = False
    raising = False
    received: int | None = None      # the first stop signal noted
    previous: dict = {}


_STATE = _State()


def _handler(signum, frame):
    if _STATE.received is None:
        _STATE.received = signum
    if _STATE.raising:
        _STATE.raising = False       # raise once; later signals are only noted
        raise Stopped(signum)


def launched_as(*names: str) -> bool:
    """True when this process runs one of the executables ``names`` (sys.argv[0])."""
    import sys
    script = sys.argv[0] if sys.argv else ""
    return os.path.basename(script) in names


def hold_stop_signals() -> bool:
    """Note SIGINT and SIGTERM from now on (main thread only; False elsewhere). Idempotent."""
    if _STATE.installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    _STATE.previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    for signum in STOP_SIGNALS:
        signal.signal(signum, _handler)
    _STATE.installed = True
    return True


def release_stop_signals() -> None:
    """Put back the handlers that were there before :func:`hold_stop_signals`."""
    if not _STATE.installed or threading.current_thread() is not threading.main_thread():
        return
    for signum, handler in _STATE.previous.items():
        signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
    _STATE.installed = False
    _STATE.raising = False
    _STATE.received = None


def received() -> int | None:
    """The first stop signal noted (its number), or None."""
    return _STATE.received


@contextlib.contextmanager
def raising():
    """Within the block a stop signal raises :class:`Stopped`, at once if one was noted."""
    if not _STATE.installed:
        yield
        return
    if _STATE.received is not None:
        raise Stopped(_STATE.received)
    _STATE.raising = True
    try:
        yield
    finally:
        _STATE.raising = False


@contextlib.contextmanager
def blocked():
    """Stop signals held back inside the block, e.g. while forking workers.

    The calling thread blocks them (pthread_sigmask, which a forked child inherits, so it
    never starts with the parent's handler armed), and a signal that another thread
    takes meanwhile is only noted; if one came, :class:`Stopped` is raised on leaving
    the block (inside ``raising()``).
    """
    was_raising = _STATE.raising
    _STATE.raising = False
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        if was_raising and _STATE.received is not None:
            raise Stopped(_STATE.received)
        _STATE.raising = was_raising


def worker_ignores_stop_signals() -> None:
    """For a worker process: the parent handles stop signals and terminates the workers.

    SIGINT (a terminal sends it to the whole process group) is ignored, SIGTERM has its
    default action (the pool's terminate), and both are unblocked.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
