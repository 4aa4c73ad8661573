"""
Executable ``bringup``: snake_simulator, snake_gait and snake_adaptation in one process.

    bringup [--executor {single,threads,multi}] [--record DIR] [--console [--port N]]
            [--status-period S]
            [--ros-args --params-file other.yaml -p snake_gait:omega:=3.0 ...]

``--status-period S`` prints a status line every S s of wall time (default 10, 0 = off)
and a summary on stop (snake_ros.nodes.status_line). In a namespace (``-r __ns:=/a``)
/clock goes into the namespace too (snake_ros.nodes.sharing), so that robots in two
namespaces run side by side on one domain.

``--record DIR`` adds the recorder node (snake_recorder, all of the package's topics) to
the process and writes a rosbag2 bag (MCAP) into DIR, which must not exist; the physics
starts once the recorder is subscribed to the simulator's outputs, so the bag begins
at the first publish period. ``--console`` serves the live page of snake-console
(snake_ros.nodes.console_node) from this process, on 127.0.0.1 and ``--port``.

Parameters come from config/snake.yaml of the installed share directory (the source
tree's when the package is not installed), then from the command line, which wins.
The gait and the adaptation run on sim time (use_sim_time true) from the /clock that
the simulator publishes (publish_clock true).

Executors (``--executor``; benchmarks/bench_bringup.py on the 2-core development
machine, lightly loaded: real-time factor at real_time_factor 0, and CPU at 1):
- ``single`` (default): one SingleThreadedExecutor for the three nodes, 240-260x
  at 0; 18-25 % of a core at 1.  The nodes' callbacks are all short (the simulator's
  as-fast-as-possible tick returns to the executor every 5 ms), so one thread
  serves them all, and it is by far the fastest here.
- ``multi``: the three nodes on one MultiThreadedExecutor (a pool of 2 worker
  threads, one mutually exclusive callback group per node), 75-85x at 0; 23-31 % at 1.
  It is rclpy_compat.MultiThreadedExecutor: rclpy's own spins on a task it has
  submitted but not started (0.2x at 1 and 0.7x at 0 here, each at a full core).
  Even without that, the GIL lets one thread run Python at a time, and handing it
  between the tick, the other nodes' callbacks and the thread that waits for work
  costs more than it gains.
- ``threads``: each node on a SingleThreadedExecutor of its own thread, as
  independent as three processes, 65-100x at 0; 19-22 % at 1; the GIL makes them
  take turns anyway.

A global ``-p NAME:=VALUE`` (no node prefix) goes to every node that declares NAME and
wins over config/snake.yaml; a parameter that no node declares, or a parameter-file
section that names no node, is warned about with the nearest name. The settings in
force (mu, omega, real_time_factor, ...) are logged at start.

SIGINT, SIGTERM and SIGHUP end the process with exit code 0; a node that refuses its
start-up parameters ends it with one line naming the parameter, the value and the
allowed range, and exit code 1.
"""

import math
import sys
import threading

from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from snake_ros.nodes import ros_common

from . import sharing
from . import startup
from . import status_line
from .parameters import default_config_path
from .rclpy_compat import MultiThreadedExecutor
from .ros_process import declared_parameters

EXECUTORS = ('single', 'threads', 'multi')
DEFAULT_EXECUTOR = 'single'


def bringup_args(argv, config_path, namespace='/'):
    """
    Return the rclpy arguments: the config file first, so that the user's own --ros-args win.

    In a namespace other than /, /clock goes into it last (sharing.clock_args), so that
    two robots on one domain keep their clocks apart and a user's /clock rule wins.
    """
    return [argv[0] if argv else 'bringup', '--ros-args', '--params-file', config_path, '--',
            *argv[1:], *sharing.clock_args(argv, namespace)]


def node_factories(overrides=None, record=None):
    """
    Builders of the three nodes, in start order (the clock source first).

    ``overrides`` maps a node name to extra parameter values ({name: value}) that win
    over the command line and the parameter files (the user's global ``-p``, see
    ``startup.global_overrides``). With ``record`` (a bag directory that does not exist
    yet) the recorder, snake_recorder, is built first, so it hears every first message.
    """
    from .adaptation_node import AdaptationNode
    from .gait_node import GaitNode
    from .simulator_node import SimulatorNode

    overrides = overrides or {}

    def extra(node_name, own):
        values = dict(own)
        values.update(overrides.get(node_name, {}))
        try:
            return [Parameter(name, value=value) for name, value in values.items()]
        except (TypeError, ValueError) as error:
            raise ValueError(f'{node_name}: a value given with -p cannot be a ROS '
                             f'parameter ({error})') from None

    factories = [
        lambda: SimulatorNode(parameter_overrides=extra('snake_simulator',
                                                        {'publish_clock': True})),
        lambda: GaitNode(parameter_overrides=extra('snake_gait', {'use_sim_time': True})),
        lambda: AdaptationNode(parameter_overrides=extra('snake_adaptation',
                                                         {'use_sim_time': True})),
    ]
    if record is not None:
        from .recorder_node import RecorderNode
        factories.insert(0, lambda: RecorderNode(
            parameter_overrides=[Parameter('use_sim_time', value=True),
                                 Parameter('output', value=record)]))
    return factories


# Wall time bringup --record waits for the recorder to be matched to the simulator.
RECORD_MATCH_TIMEOUT_S = 10.0


def _wait_for_recorder(nodes, context):
    """Block until the simulator's outputs count the recorder's subscriptions."""
    import time
    from .recorder_node import RecorderNode
    recorders = [n for n in nodes if isinstance(n, RecorderNode)]
    if not recorders:
        return
    simulator = next(n for n in nodes if n.get_name() == 'snake_simulator')
    topics = [t for t in recorders[0].received if t in (
        simulator.resolve_topic_name(name) for name in
        ('joint_states', 'odom', 'com', 'module_poses', 'markers', '/clock'))]
    deadline = time.monotonic() + RECORD_MATCH_TIMEOUT_S
    while time.monotonic() < deadline and not ros_common.stopping(context):
        if all(simulator.count_subscribers(t) >= 1 for t in topics):
            return
        time.sleep(0.01)


NODE_NAMES = ('snake_simulator', 'snake_gait', 'snake_adaptation')


def _spin_thread(executor, context, errors):
    """Spin on a worker thread; an error ends the whole process, not just this thread."""
    try:
        ros_common.spin(executor, context)
    except BaseException as error:   # re-raised by run() on the main thread
        errors.append(error)
        ros_common.try_shutdown(context)


def run(executor_kind, ros_args, command_line=None, prog='bringup', record=None,
        console=None, status_period=0.0):
    """
    Start the three nodes (and the recorder into ``record``); spin until SIGINT/SIGTERM/SIGHUP.

    ``command_line`` (startup.CommandLine of the user's arguments) gives the user's
    global ``-p`` values, which every node that declares them takes, and the
    parameters to check against what the nodes declare. A node that refuses its
    start-up parameters ends the process with one line and exit code 1. ``console``
    (a bound console_server.ConsoleServer) serves the live page from this process.
    Every ``status_period`` s of wall time (0 = never) a status line goes to standard
    output, and a summary on stop (status_line).
    """
    if executor_kind not in EXECUTORS:
        raise ValueError(f'executor={executor_kind!r} is not allowed: must be one of '
                         f'{", ".join(EXECUTORS)}')
    assignments = command_line.assignments if command_line is not None else []
    namespace = command_line.namespace if command_line is not None else '/'
    overrides = {name: startup.global_overrides(assignments, name, namespace)
                 for name in NODE_NAMES}
    # SIGINT, SIGTERM and SIGHUP shut the context down (ros_common.start_ros), which
    # ends every executor's spin.
    context = ros_common.start_ros_or_exit(ros_args, prog)
    nodes, executors, threads, errors = [], [], [], []
    status = None
    try:
        for factory in node_factories(overrides, record):
            node = ros_common.build_or_exit(factory, prog, context)
            if node is None:
                return
            nodes.append(node)
        _report_start_up(nodes, assignments, namespace)
        status = status_line.StatusLine(nodes, status_period, prog)
        _wait_for_recorder(nodes, context)
        if console is not None:
            from .console_node import Console
            console = Console(console).start(context, namespace, nodes=nodes)
        if executor_kind == 'threads':
            executors = [SingleThreadedExecutor(context=context) for _ in nodes]
            for executor, node in zip(executors, nodes):
                executor.add_node(node)
        else:
            executors = [MultiThreadedExecutor(context=context) if executor_kind == 'multi'
                         else SingleThreadedExecutor(context=context)]
            for node in nodes:
                executors[0].add_node(node)
        if console is not None:     # its timer and callbacks between the simulator's ticks
            executors[0].add_node(console.node)
        for executor, node in zip(executors[1:], nodes[1:]):
            thread = threading.Thread(target=_spin_thread, args=(executor, context, errors),
                                      name=f'spin_{node.get_name()}', daemon=True)
            thread.start()
            threads.append(thread)
        # The main thread spins the first executor (the simulator's, or the only one).
        ros_common.spin(executors[0], context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ros_common.SHUTDOWN_RACE_ERRORS:
        # e.g. a node still being built when the signal shut the context down
        if not ros_common.stopping(context):
            raise
    finally:
        if console is not None:
            console.stop()      # the page's server (and its node once started)
        ros_common.try_shutdown(context)     # wakes the other threads' executors
        for thread in threads:
            thread.join(timeout=10.0)
        if status is not None:
            status.finish()
        for executor in executors:
            ros_common.tear_down(executor.shutdown, context)
        for node in reversed(nodes):
            ros_common.tear_down(node.destroy_node, context)
    if errors:
        raise errors[0]


def _report_start_up(nodes, assignments, namespace='/'):
    """Warn about parameters no node takes (once each); log each node's settings in force."""
    declared = {node.get_name(): set(declared_parameters(node)) for node in nodes}
    every = set().union(*declared.values())
    own = [item for item in assignments if not item.is_global]
    for node in nodes:
        for text in startup.unknown_parameter_warnings(
                node.get_name(), declared[node.get_name()], own, namespace):
            node.get_logger().warning(text)
    for text in startup.unknown_parameter_warnings(
            'any node of bringup', every, [item for item in assignments if item.is_global]):
        nodes[0].get_logger().warning(text)
    for node in nodes:
        node.get_logger().info(ros_common.effective_settings_line(node))


def main(args=None):
    argv = list(sys.argv if args is None else args)
    prog = 'bringup'
    try:
        line = startup.parse_command_line(argv, prog)
        startup.refuse_ros_like_user_args(line)
    except startup.UsageError as error:
        ros_common.fail(prog, error, 2)
    except startup.StartupError as error:
        ros_common.fail(prog, error, 1)
    parser = startup.OneLineArgumentParser(
        prog=prog, description='snake_simulator, snake_gait and snake_adaptation in '
        'one process, with config/snake.yaml; node parameters go after --ros-args, '
        'e.g. bringup --ros-args -p mu_s:=0.3 (every node that declares mu_s takes it) '
        'or -p snake_gait:omega:=3.0 (that node only)')
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help='single: one SingleThreadedExecutor for all three (default); '
                        'threads: one executor thread per node; multi: a '
                        'MultiThreadedExecutor (2 worker threads)')
    parser.add_argument('--status-period', metavar='S', type=float,
                        default=status_line.DEFAULT_PERIOD_S,
                        help='print a status line every S s of wall time and a summary on '
                        f'stop (default {status_line.DEFAULT_PERIOD_S:g}; 0 = off)')
    parser.add_argument('--record', metavar='DIR', default=None,
                        help='also record all topics into a rosbag2 bag (MCAP) in DIR, '
                        'which must not exist')
    parser.add_argument('--console', action='store_true',
                        help='also serve the live console page on 127.0.0.1 (see snake-console)')
    parser.add_argument('--port', type=int, default=None,
                        help='port of the --console page (default 8080)')
    options = parser.parse_args(line.user_args)
    if not (math.isfinite(options.status_period) and options.status_period >= 0.0):
        parser.error(f'--status-period {options.status_period:g} is not allowed: must be a '
                     'number of seconds >= 0 (0 = off)')
    if options.port is not None and not options.console:
        parser.error('--port needs --console')
    for text in line.warnings:
        sys.stderr.write(f'{prog}: warning: {text}\n')
    record = None
    if options.record is not None:
        from .bag import BagError, check_new_bag_dir
        try:
            record = check_new_bag_dir(options.record, '--record')
        except BagError as error:
            parser.error(str(error))
    console = None
    if options.console:
        from . import console_server
        console = console_server.open_or_exit(
            console_server.DEFAULT_HOST, console_server.DEFAULT_PORT
            if options.port is None else options.port, False, prog)
    run(options.executor, bringup_args(argv, default_config_path(), line.namespace), line, prog,
        record, console, options.status_period)


if __name__ == '__main__':
    main()
