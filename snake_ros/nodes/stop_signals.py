"""
Stop signals (SIGINT, SIGTERM, SIGHUP) of the snake_ros executables, without rclpy.

Imported first by the console-script entry points (``snake_ros.entry``), before any
slow import, so that a signal that lands while rclpy, numpy or the nodes are still
being imported is handled like one that lands later:

- node executables (:func:`hold_stop_signals`): the signal is noted; once rclpy is
  up, ``ros_common.start_ros`` shuts the context down and the process exits with 0;
- tools that do work and then write results (:func:`raise_on_stop_signals`): the
  first signal raises :class:`Stopped` in the main thread, so the tool can keep what
  finished, stop its children and say so in one line; later signals are ignored
  while it does that;
- batch tools that manage worker processes, such as ``sweep``
  (:func:`hold_tool_signals`): SIGINT and SIGTERM are noted; inside ``with
  raising():`` one raises :class:`Stopped` in the main thread, once; :func:`blocked`
  holds them back while workers fork and :func:`worker_ignores_stop_signals` leaves
  them to the parent in a worker.

:func:`stop_with_parent` makes a child process receive SIGTERM when the process that
started it dies, even by SIGKILL (Linux ``prctl(PR_SET_PDEATHSIG)``), so that the
nodes ``snake-adapt --engine ros`` starts never outlive it.
"""

import contextlib
import os
import signal
import sys
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

# Environment variable that a parent sets to its pid to make a snake_ros child stop with it.
PARENT_PID_ENV = 'SNAKE_ROS_STOP_WITH_PARENT'


class _StopSignals:
    """Stop-signal state of this process (one per process, main thread only)."""

    def __init__(self):
        self.installed = False
        self.read_fd = None          # end of the signal wakeup pipe that the watcher reads
        self.received = []           # signal numbers noted by the Python handler
        self.requested = threading.Event()   # a stop signal arrived (set before shutdown)
        self.watcher = None


_STOP = _StopSignals()


def _note_stop_signal(signum, frame):
    # Runs on the main thread between two bytecodes, maybe long after the signal;
    # the watcher thread of ros_common (woken through the wakeup fd) does the work.
    _STOP.received.append(signum)
    _STOP.requested.set()


def hold_stop_signals() -> bool:
    """
    From now on stop signals are noted, not acted upon, until ``ros_common.start_ros``.

    Installs Python handlers for SIGINT, SIGTERM and SIGHUP and a non-blocking wakeup
    pipe (signal.set_wakeup_fd), which the thread started by ``start_ros`` reads. Only
    the main thread can do this; returns False elsewhere (then rclpy's own handlers are
    used). Idempotent.
    """
    if _STOP.installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    for signum in STOP_SIGNALS:
        signal.signal(signum, _note_stop_signal)
    _STOP.read_fd = read_fd
    _STOP.installed = True
    return True


class Stopped(BaseException):
    """
    Raised in the main thread by the first stop signal (see raise_on_stop_signals).

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` blocks let it
    through. ``signum`` is the signal; ``exit_code`` is 128 + signum, as a shell reports a
    process that a signal ended.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _raise_stopped(signum, frame):
    if _STOP.requested.is_set():
        _STOP.received.append(signum)     # already stopping: finish that first
        return
    _STOP.received.append(signum)
    _STOP.requested.set()
    raise Stopped(signum)


def raise_on_stop_signals() -> bool:
    """
    Make the first SIGINT, SIGTERM or SIGHUP raise :class:`Stopped` in the main thread.

    Later ones are ignored (noted in ``received``) so that the clean-up is not cut short.

    Returns False (nothing installed) off the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        return False
    for signum in STOP_SIGNALS:
        signal.signal(signum, _raise_stopped)
    return True


def stop_requested() -> bool:
    """Tell whether a stop signal arrived."""
    return _STOP.requested.is_set()


def stop_with_parent(environ=None) -> None:
    """
    Get SIGTERM when the parent named in the environment dies.

    The parent pid is ``SNAKE_ROS_STOP_WITH_PARENT``; without it nothing is done. Exits at
    once (0) if that parent is already gone.

    Linux only (prctl PR_SET_PDEATHSIG); elsewhere it does nothing. Runs in the child
    itself, so the parent needs no pre-exec hook (unsafe in a threaded parent).
    """
    environ = os.environ if environ is None else environ
    text = environ.get(PARENT_PID_ENV)
    if not text or not sys.platform.startswith('linux'):
        return
    try:
        parent = int(text)
    except ValueError:
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:          # the parent died before prctl took effect
        sys.exit(0)


def child_environment(environ=None) -> dict:
    """Return a copy of ``environ`` that makes a snake_ros child stop with this process."""
    env = dict(os.environ if environ is None else environ)
    env[PARENT_PID_ENV] = str(os.getpid())
    return env


# ----------------------------------------------------------- batch tools with workers

TOOL_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)   # held by hold_tool_signals


class _ToolSignals:
    """Stop-signal state of a batch tool (see hold_tool_signals; main thread only)."""

    def __init__(self):
        self.installed = False
        self.raising = False
        self.received = None         # the first stop signal noted (its number)
        self.previous = {}


_TOOL = _ToolSignals()


def _tool_handler(signum, frame):
    if _TOOL.received is None:
        _TOOL.received = signum
    if _TOOL.raising:
        _TOOL.raising = False        # raise once; later signals are only noted
        raise Stopped(signum)


def hold_tool_signals() -> bool:
    """
    Note SIGINT and SIGTERM from now on (main thread only; False elsewhere). Idempotent.

    For a batch tool: call it before the heavy imports; inside ``with raising():`` a stop
    signal (or one noted before) then raises :class:`Stopped`.
    """
    if _TOOL.installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    _TOOL.previous = {signum: signal.getsignal(signum) for signum in TOOL_STOP_SIGNALS}
    for signum in TOOL_STOP_SIGNALS:
        signal.signal(signum, _tool_handler)
    _TOOL.installed = True
    return True


def release_tool_signals() -> None:
    """Put back the handlers that were there before :func:`hold_tool_signals`."""
    if not _TOOL.installed or threading.current_thread() is not threading.main_thread():
        return
    for signum, handler in _TOOL.previous.items():
        signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
    _TOOL.installed = False
    _TOOL.raising = False
    _TOOL.received = None


def ignore_stop_signals() -> None:
    """
    Ignore SIGINT, SIGTERM and SIGHUP for the rest of the process (snake-adapt's set).

    See :func:`ignore_tool_signals`. Main thread only (does nothing elsewhere).
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def ignore_tool_signals() -> None:
    """
    Ignore SIGINT and SIGTERM for the rest of the process, once its work is written.

    Python's shutdown puts the default action back for every signal it handles (an ignored
    one stays ignored); a stop signal then would end the process by the signal instead of
    with its exit code. Main thread only (does nothing elsewhere).
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in TOOL_STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def tool_signals_held() -> bool:
    """Tell whether :func:`hold_tool_signals` is in force (e.g. the entry point's)."""
    return _TOOL.installed


def tool_signal_received():
    """Return the first stop signal noted since :func:`hold_tool_signals`, or None."""
    return _TOOL.received


@contextlib.contextmanager
def raising():
    """
    Within the block a stop signal raises :class:`Stopped`, at once if one was noted.

    Does nothing unless :func:`hold_tool_signals` is in force.
    """
    if not _TOOL.installed:
        yield
        return
    if _TOOL.received is not None:
        raise Stopped(_TOOL.received)
    _TOOL.raising = True
    try:
        yield
    finally:
        _TOOL.raising = False


@contextlib.contextmanager
def blocked():
    """
    Stop signals held back inside the block, e.g. while forking workers.

    The calling thread blocks them (pthread_sigmask, which a forked child inherits, so it
    never starts with the parent's handler armed), and a signal that another thread
    takes meanwhile is only noted; if one came, :class:`Stopped` is raised on leaving
    the block (inside ``raising()``).
    """
    was_raising = _TOOL.raising
    _TOOL.raising = False
    old = signal.pthread_sigmask(signal.SIG_BLOCK, TOOL_STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        if was_raising and _TOOL.received is not None:
            raise Stopped(_TOOL.received)
        _TOOL.raising = was_raising


def worker_ignores_stop_signals() -> None:
    """
    For a worker process: the parent handles stop signals and terminates the workers.

    SIGINT (a terminal sends it to the whole process group) is ignored, SIGTERM has its
    default action (the pool's terminate), and both are unblocked.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, TOOL_STOP_SIGNALS)


__all__ = ['STOP_SIGNALS', 'PARENT_PID_ENV', 'Stopped', 'hold_stop_signals',
           'raise_on_stop_signals', 'stop_requested', 'stop_with_parent', 'child_environment',
           'TOOL_STOP_SIGNALS', 'hold_tool_signals', 'release_tool_signals', 'tool_signals_held',
           'ignore_tool_signals',
           'tool_signal_received', 'raising', 'blocked', 'worker_ignores_stop_signals']
