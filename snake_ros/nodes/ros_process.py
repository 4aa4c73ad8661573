"""
Start and end of the snake_ros node executables: the pattern of the ROS 2 demos.

The executable's own flags are read with ``remove_ros_args`` + argparse (``--help``, one
line for a bad flag, exit 2); ``rclpy.init`` reads the ROS arguments and rcl reports a
bad one (one line, exit 1); a node that refuses a start-up parameter ends the process
with one line naming parameter, value and allowed range (exit 1); then the nodes spin
until SIGINT or SIGTERM (exit 0, no traceback), and ``destroy_node`` +
``rclpy.try_shutdown`` end it. The signals set the stop flag of ``runtime.stop`` (rclpy's
own handlers are off): the executor stops between two callbacks and the context goes
down after it, so no callback is cut short in a publish on a dead context.
"""

import os
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from ..runtime.cli import effective_settings
from ..runtime.cli import fail
from ..runtime.cli import OneLineArgumentParser
from ..runtime.cli import section_warnings
from ..runtime.stop import stop_with_parent
from ..runtime.stop import StopFlag

# Wall time of one turn of the executor: how soon a stop signal is seen.
SPIN_STEP_S = 0.1

ROS_ARGS_HELP = ('Node parameters go after --ros-args: -p NAME:=VALUE, --params-file FILE '
                 '(-r __ns:=/NS, --log-level LEVEL, ...). A bad value ends the node with '
                 'one line naming it; a parameter the node does not declare is reported '
                 'with the nearest name.')


def parse_args(argv, description: str, add_arguments=None):
    """(prog, options) of the executable's own flags; ``add_arguments(parser)`` adds them."""
    prog = os.path.basename(argv[0]) if argv else 'node'
    parser = OneLineArgumentParser(prog=prog, description=description, epilog=ROS_ARGS_HELP)
    if add_arguments is not None:
        add_arguments(parser)
    try:
        own = remove_ros_args(argv)[1:]
    except RuntimeError as error:            # rcl's own message (RCLInvalidROSArgsError)
        fail(prog, f'ROS arguments refused: {str(error).split(", at ")[0]}', 2)
    return prog, parser.parse_args(own)


def init(prog: str, argv) -> None:
    """Start rclpy with ``argv``; what rcl refuses ends the process in one line, exit 1."""
    stop_with_parent()
    for text in section_warnings(argv):
        sys.stderr.write(f'{prog}: warning: {text}\n')
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except (RuntimeError, ValueError) as error:     # RCLError, UnknownROSArgsError
        fail(prog, f'ROS arguments refused: {str(error).split(", at ")[0]}', 1)


def build(prog: str, factory):
    """Call factory(); a refused start-up parameter ends the process with one line, exit 1."""
    try:
        return factory()
    except (ValueError, ParameterException) as error:
        rclpy.try_shutdown()
        fail(prog, error, 1)
    except Exception:       # noqa: B902 - a stop signal shut the context down meanwhile
        if rclpy.ok():
            raise
        raise SystemExit(0)


def unknown_parameter_warnings(nodes) -> list:
    """
    One line per start-up value that no node of ``nodes`` declares, with the nearest name.

    Each is named once (a ``/**`` value reaches every node); one that another node
    declares is that node's (a shared section), not a mistake.
    """
    import difflib
    declared = sorted(set().union(*(node.get_parameters_by_prefix('') for node in nodes)))
    unknown = sorted(set().union(*(getattr(node, 'unknown_parameters', list)()
                                   for node in nodes)) - set(declared))
    where = nodes[0].get_name() if len(nodes) == 1 else 'any node of this process'
    lines = []
    for name in unknown:
        close = difflib.get_close_matches(name, declared, n=1, cutoff=0.6)
        hint = f'; did you mean {close[0]!r}?' if close else ''
        lines.append(f'parameter {name!r} is not a parameter of {where} and is ignored{hint}')
    return lines


def report_start_up(nodes) -> None:
    """Warn about start-up values no node takes; log each node's settings in force."""
    for text in unknown_parameter_warnings(nodes):
        nodes[0].get_logger().warning(text)
    for node in nodes:
        values = {n: p.value for n, p in node.get_parameters_by_prefix('').items()}
        node.get_logger().info(effective_settings(node.get_name(), values))


def spin(nodes, stop: StopFlag) -> None:
    """
    Spin ``nodes`` on one executor until ``stop`` is set (SIGINT, SIGTERM).

    rclpy's EventsExecutor hands each message to its callback as it comes (the
    SingleThreadedExecutor takes one per subscription per wait: at real_time_factor 0 a
    separate adaptation node's odom would queue up), but it cannot run coroutine
    callbacks; with a node that ``uses_coroutines`` (the simulator's stepping services,
    which let the other nodes run between blocks of steps) it is a SingleThreadedExecutor.
    """
    coroutines = any(getattr(node, 'uses_coroutines', False) for node in nodes)
    executor = SingleThreadedExecutor() if coroutines else EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_STEP_S)
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()


def run_node(factory, args=None, description: str = '', add_arguments=None) -> None:
    """
    Run a single-node executable: parse, init, build, spin, destroy, shut down.

    ``factory()`` builds the node; with ``add_arguments(parser)`` (the executable's own
    flags) it is ``factory(options)``.
    """
    argv = list(sys.argv if args is None else args)
    prog, options = parse_args(argv, description, add_arguments)
    init(prog, argv)
    node = None
    try:
        with StopFlag(at_once=False) as stop:
            node = build(prog, factory if add_arguments is None else lambda: factory(options))
            report_start_up([node])
            spin([node], stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


__all__ = ['parse_args', 'init', 'build', 'unknown_parameter_warnings', 'report_start_up',
           'spin', 'run_node']
