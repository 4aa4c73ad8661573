"""
Console-script entry points of snake_ros: the stop signals first, then the imports.

Importing rclpy, numpy and a node module takes a large part of a second; a SIGINT,
SIGTERM or SIGHUP in that time used to end the process with a KeyboardInterrupt
traceback (or kill it without clean-up). Each entry point here installs the stop
signals (``snake_ros.nodes.stop_signals``, which imports nothing slow) and only then imports
the module that does the work:

- ``simulator``, ``gait``, ``adaptation``, ``bringup``, ``recorder``: a stop signal is noted
  and the node exits with 0 once rclpy is up;
- ``snake-adapt``: the first stop signal raises ``Stopped``; ``adapt.main`` keeps what
  finished, stops its child processes and exits with 128 + the signal number.
- ``sweep`` / ``snake-sweep``: SIGINT and SIGTERM are noted while the sweep starts;
  ``sweep.main`` turns them into ``Stopped`` where it can stop cleanly, writes the
  mu_s values that completed and exits with 128 + the signal number.

A process started with ``SNAKE_ROS_STOP_WITH_PARENT`` set (``snake-adapt --engine
ros`` does so for its nodes) also gets SIGTERM when that parent dies.
"""

import importlib
import sys

from .nodes.stop_signals import hold_stop_signals
from .nodes.stop_signals import hold_tool_signals
from .nodes.stop_signals import ignore_stop_signals
from .nodes.stop_signals import ignore_tool_signals
from .nodes.stop_signals import raise_on_stop_signals
from .nodes.stop_signals import stop_with_parent
from .nodes.stop_signals import Stopped


def _run_node(module_name: str):
    hold_stop_signals()
    stop_with_parent()
    return importlib.import_module(module_name).main()


def simulator():
    """Run ``simulator``: node snake_simulator."""
    return _run_node('snake_ros.nodes.simulator_node')


def gait():
    """``gait``: node snake_gait."""
    return _run_node('snake_ros.nodes.gait_node')


def adaptation():
    """``adaptation``: node snake_adaptation."""
    return _run_node('snake_ros.nodes.adaptation_node')


def bringup():
    """``bringup``: the three nodes in one process."""
    return _run_node('snake_ros.nodes.bringup')


def recorder():
    """Run ``recorder``: node snake_recorder."""
    return _run_node('snake_ros.nodes.recorder_node')


def adapt():
    """``snake-adapt`` / ``adapt``: the closed-loop run."""
    raise_on_stop_signals()
    stop_with_parent()
    try:
        from .tools.adapt import main
    except Stopped as stop:
        sys.stderr.write(f'snake-adapt: stopped by {stop.name} while starting; nothing was '
                         'run or written\n')
        return stop.exit_code
    try:
        return main()
    finally:
        # As for the sweep: a stop signal during Python's shutdown must not turn a
        # finished (or cleanly stopped) run into one ended by the signal.
        ignore_stop_signals()


def sweep():
    """``sweep`` / ``snake-sweep``: the friction x frequency sweep."""
    hold_tool_signals()
    from .tools.sweep import main
    try:
        return main()
    finally:
        ignore_tool_signals()


__all__ = ['simulator', 'gait', 'adaptation', 'bringup', 'recorder', 'adapt', 'sweep']
