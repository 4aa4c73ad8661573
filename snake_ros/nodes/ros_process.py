"""
Start, spin and end of a snake_ros executable: rclpy.init, the stop signals, main().

Every executable ends the same way: the demos' shutdown block, made safe against the
shutdown races seen here (exit code 0 on SIGINT, SIGTERM and SIGHUP, see the comment
below), and a bad start-up ends it in one line (spin_node, build_or_exit).
"""

import os
import sys
import threading
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.context import Context
from rclpy.exceptions import NotInitializedException
from rclpy.executors import Executor
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .rclpy_compat import RCLError
from .stop_signals import _STOP
from .stop_signals import hold_stop_signals
from .stop_signals import STOP_SIGNALS

# SIGINT, SIGTERM and SIGHUP end every executable with exit code 0.  rclpy's own handlers
# (SignalHandlerOptions.ALL) were seen to fail here in two ways under load: their
# thread wakes the executors first and shuts the context down afterwards, so an
# executor with nothing else to do can test the context, find it still ok, and wait
# again for good (the gait ignored a SIGTERM); and that shutdown does not take
# rclpy's context lock, so the try_shutdown() of the demos' block can run into it
# ("rcl_shutdown already called").  So the executables use their own handlers
# (rclpy.init with SignalHandlerOptions.NO; stop_signals.hold_stop_signals, which the
# entry points call before any slow import, or start_ros at the latest): a watcher thread,
# woken at once through signal.set_wakeup_fd whatever the main thread is doing,
# shuts the context down through rclpy's Context.try_shutdown, under rclpy's lock,
# whose on-shutdown callbacks then wake every executor; spin() ends with
# ExternalShutdownException.  A signal that lands before rclpy.init is noted and
# acted upon as soon as the context exists.
#
# A callback that is running when the context goes down may fail inside rclpy
# (RCLError from publish, "Unable to convert call argument" from take_message,
# InvalidHandle, NotInitializedException from a node still being built): such
# errors are part of the shutdown and are swallowed, but only once a stop was
# requested or the context is no longer ok.  Any other error propagates, so the
# exit code is non-zero and the traceback says why; a refused start-up parameter
# (ValueError, rclpy's ParameterException) ends the process with one line instead.

SHUTDOWN_RACE_ERRORS = (RuntimeError, NotInitializedException)   # RCLError, InvalidHandle


def _watch_stop_signals(context: Context, read_fd: int) -> None:
    """Thread: shut ``context`` down when a stop-signal byte comes through the pipe."""
    while True:
        try:
            data = os.read(read_fd, 64)
        except OSError:
            return
        if not data:
            return
        if any(byte in STOP_SIGNALS for byte in data):
            _STOP.requested.set()
            try:
                try_shutdown(context)
            except Exception as error:      # noqa: B902 - a thread; the next signal retries
                sys.stderr.write(f'[snake_ros] shutdown on signal failed: {error!r}\n')


def start_ros(args: Optional[Sequence[str]] = None) -> Context:
    """
    rclpy.init for an executable with this module's stop-signal handling.

    Returns the (default) context. Must run on the main thread for the handlers; on
    another thread it falls back to rclpy's own handlers.
    """
    if not hold_stop_signals():
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.ALL)
        return rclpy.get_default_context()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    if _STOP.watcher is None:
        _STOP.watcher = threading.Thread(
            target=_watch_stop_signals, args=(context, _STOP.read_fd),
            name='stop_signals', daemon=True)
        _STOP.watcher.start()
    if _STOP.requested.is_set():       # a signal came before the context existed
        try_shutdown(context)
    return context


def stopping(context: Context) -> bool:
    """Tell whether a stop signal asked this process to stop or ``context`` is shut down."""
    return _STOP.requested.is_set() or not context.ok()


def try_shutdown(context: Context) -> None:
    """Shut ``context`` down unless it already is; tolerates another shutdown racing it."""
    try:
        context.try_shutdown()
    except RCLError:
        if context.ok():
            raise


def spin(executor: Executor, context: Context) -> None:
    """
    Spin ``executor`` until the context is shut down.

    An error raised while the process is stopping (see :data:`SHUTDOWN_RACE_ERRORS`)
    ends the spin like a shutdown; any other error propagates.
    """
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise


def spin_node(node_factory: Callable[[], Node], args: Optional[Sequence[str]] = None,
              *, node_name: str = '', description: str = '') -> None:
    """
    Run the main() body of a single-node executable: the demos' shutdown block, race-proof.

    ``node_factory`` builds the node after rclpy.init (e.g. the Node subclass). The
    command line is checked first (``snake_ros.nodes.startup``): ``--help`` prints the usage,
    anything else outside ``--ros-args`` and an unreadable ``--params-file`` end the
    process with one line and exit code 2 or 1, before rclpy starts. A bad parameter
    value (refused by the node's constructor with ValueError, or by its descriptor)
    ends it with one line naming the parameter, the value and the allowed range, exit
    code 1, no traceback. Parameters given for the node that it does not declare are
    warned about, with the nearest declared name, and the settings in force (μ, ω,
    real_time_factor) are logged. SIGINT, SIGTERM and SIGHUP end the process with exit
    code 0, whenever they land (see the comment above).
    """
    from . import startup
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv else 'node'
    line = _checked_command_line(argv, prog, description, node_name)
    context = start_ros_or_exit(argv, prog)
    node = None
    executor = None
    try:
        node = build_or_exit(node_factory, prog, context)
        if node is None:
            return
        for text in startup.unknown_parameter_warnings(
                node.get_name(), declared_parameters(node), line.assignments, line.namespace):
            node.get_logger().warning(text)
        node.get_logger().info(effective_settings_line(node))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spin(executor, context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise
    finally:
        if executor is not None:
            tear_down(executor.shutdown, context)
        if node is not None:
            tear_down(node.destroy_node, context)
        try_shutdown(context)


def fail(prog: str, message: str, code: int = 1) -> None:
    """End the process with one line ``prog: message`` on stderr and exit ``code``."""
    text = '; '.join(part.strip() for part in str(message).splitlines() if part.strip())
    sys.stderr.write(f'{prog}: {text}\n')
    sys.stderr.flush()
    raise SystemExit(code)


def _checked_command_line(argv, prog, description, node_name):
    """
    startup.parse_command_line for a single-node executable.

    --help, usage errors and unusable parameter files end the process here (one line).
    """
    from . import startup
    try:
        line = startup.parse_command_line(argv, prog)
        usage = startup.check_user_args(line, startup.node_usage(
            prog, node_name or 'the node', description or f'snake_ros {prog} node'))
    except startup.UsageError as error:
        fail(prog, error, 2)
    except startup.StartupError as error:
        fail(prog, error, 1)
    if usage is not None:
        sys.stdout.write(usage)
        raise SystemExit(0)
    for text in line.warnings:
        sys.stderr.write(f'{prog}: warning: {text}\n')
    return line


def start_ros_or_exit(argv, prog) -> Context:
    """start_ros(argv); an argument rcl refuses ends the process with one line."""
    try:
        return start_ros(argv)
    except RCLError as error:
        fail(prog, f'ROS arguments refused: {error}'.split(', at ')[0], 1)
    except ValueError as error:            # e.g. UnknownROSArgsError
        fail(prog, f'ROS arguments refused: {error}', 2)


def build_or_exit(factory, prog, context):
    """
    Call factory(); a refused start-up parameter ends the process with one line, exit 1.

    Returns None when a stop signal cut the construction short.
    """
    from rclpy.exceptions import ParameterException
    try:
        return factory()
    except (ValueError, ParameterException) as error:
        if stopping(context):
            return None
        try_shutdown(context)
        fail(prog, error, 1)


def effective_settings_line(node: Node) -> str:
    """One line of the node's μ, ω, real_time_factor, ... in force (startup)."""
    from . import startup
    values = {name: parameter.value for name, parameter in declared_parameters(node).items()}
    return startup.effective_settings(node.get_name(), values)


def declared_parameters(node: Node) -> dict:
    """Return the parameters ``node`` has declared, {name: rclpy Parameter}."""
    return node.get_parameters_by_prefix('')


def tear_down(step: Callable[[], object], context: Context) -> None:
    """
    Run a clean-up ``step`` (executor.shutdown, node.destroy_node).

    An error of the shutdown race (see above) is ignored while stopping.
    """
    try:
        step()
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise


__all__ = [
    'STOP_SIGNALS', 'SHUTDOWN_RACE_ERRORS', 'hold_stop_signals', 'start_ros', 'stopping',
    'try_shutdown', 'tear_down', 'spin', 'spin_node', 'fail', 'effective_settings_line',
    'declared_parameters', 'start_ros_or_exit', 'build_or_exit',
]
