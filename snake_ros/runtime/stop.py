"""
Stopping the snake_ros tools and children, without rclpy.

- :class:`StopFlag`: the stop handler of the tools (sweep, snake-study, snake-adapt) and
  the node executables. Inside ``with StopFlag() as stop:`` SIGINT or SIGTERM sets the
  flag; long loops check it (``stop.requested``, or :func:`check_stop`, which raises
  :class:`Stopped`), keep what finished and exit with ``stop.exit_code``, 128 + the
  signal number (a node: 0). A second signal raises KeyboardInterrupt: stop at once
  (``at_once=False``: it is ignored).
- :func:`stop_with_parent`: a child started with ``SNAKE_ROS_STOP_WITH_PARENT`` in its
  environment (:func:`child_environment`) gets SIGTERM when that parent dies, even by
  SIGKILL (Linux ``prctl(PR_SET_PDEATHSIG)``), so the nodes that ``snake-adapt --engine
  ros`` starts never outlive it.

The node executables spin until the flag is set (snake_ros.nodes.ros_process), so that
rclpy's context goes down only after the executor has stopped running callbacks.
"""

import os
import signal
import sys
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Environment variable that a parent sets to its pid to make a snake_ros child stop with it.
PARENT_PID_ENV = 'SNAKE_ROS_STOP_WITH_PARENT'


class Stopped(BaseException):
    """
    A stop signal ended the work; ``signum`` is the signal.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` lets it through.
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


_ACTIVE = []            # the StopFlag in force (innermost last)


class StopFlag:
    """Set by SIGINT or SIGTERM while in force (``with``); see the module docstring."""

    def __init__(self, at_once: bool = True):
        self.signal = None          # the first stop signal received, or None
        self._at_once = at_once     # a second signal raises KeyboardInterrupt
        self.interrupt = False      # the first signal raises KeyboardInterrupt too
        self._previous = {}

    @property
    def requested(self) -> bool:
        return self.signal is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name if self.signal else ''

    @property
    def exit_code(self) -> int:
        return 128 + (self.signal or signal.SIGINT)

    def check(self) -> None:
        """Raise :class:`Stopped` if a stop signal came."""
        if self.signal is not None:
            raise Stopped(self.signal)

    def _handle(self, signum, frame):
        again = self.signal is not None
        if not again:
            self.signal = signum
        # A second signal stops at once; so does the first one while ``interrupt`` is
        # true (a blocking call that cannot look at the flag, e.g. connecting).
        if self.interrupt or (again and self._at_once):
            raise KeyboardInterrupt

    def install(self) -> 'StopFlag':
        """Put the handlers in (main thread only); ``restore`` puts the old ones back."""
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        _ACTIVE.append(self)
        return self

    def restore(self) -> None:
        """Put back the handlers that were there before ``install``."""
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}

    def __enter__(self):
        return self.install()

    def __exit__(self, *exc):
        self.restore()


def active_flag() -> StopFlag:
    """Return the StopFlag in force (a fresh one, never set, when none is)."""
    return _ACTIVE[-1] if _ACTIVE else StopFlag()


def check_stop() -> None:
    """Raise :class:`Stopped` if a stop signal came while a StopFlag is in force."""
    active_flag().check()


def worker_ignores_stop_signals() -> None:
    """In a worker process: SIGINT is left to the parent, SIGTERM ends the worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_with_parent(environ=None) -> None:
    """
    Get SIGTERM when the parent named in ``SNAKE_ROS_STOP_WITH_PARENT`` dies.

    Without the variable nothing is done; exits at once (0) if that parent is already
    gone. Linux only (prctl PR_SET_PDEATHSIG); elsewhere it does nothing.
    """
    text = (os.environ if environ is None else environ).get(PARENT_PID_ENV)
    if not text or not sys.platform.startswith('linux'):
        return
    try:
        parent = int(text)
        import ctypes
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    except (ValueError, OSError, AttributeError):
        return
    if os.getppid() != parent:          # the parent died before prctl took effect
        sys.exit(0)


def child_environment(environ=None) -> dict:
    """Return a copy of ``environ`` that makes a snake_ros child stop with this process."""
    env = dict(os.environ if environ is None else environ)
    env[PARENT_PID_ENV] = str(os.getpid())
    return env


__all__ = ['STOP_SIGNALS', 'PARENT_PID_ENV', 'Stopped', 'StopFlag', 'active_flag', 'check_stop',
           'worker_ignores_stop_signals', 'stop_with_parent', 'child_environment']
