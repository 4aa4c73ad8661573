"""
Executable ``bringup``: snake_simulator, snake_gait and snake_adaptation in one process.

    bringup [--record DIR] [--console [--port N]] [--status-period S]
            [--ros-args --params-file other.yaml -p snake_gait:omega:=3.0 ...]

Parameters: config/snake.yaml of the installed share directory (the source tree's when
the package is not installed) gives the nodes' defaults; every value on the command
line (``-p NAME:=VALUE`` for every node that declares NAME, ``-p NODE:NAME:=VALUE``,
``--params-file``) wins over it. The gait and the adaptation run on sim time
(use_sim_time true) from the /clock that the simulator publishes (publish_clock true).
A parameter that no node declares, or a parameter-file section that names no node, is
warned about with the nearest name; the settings in force are logged at start.

``--status-period S`` prints a status line every S s of wall time (default 10, 0 = off)
and a summary on stop (snake_ros.nodes.status_line). In a namespace (``-r __ns:=/a``)
/clock goes into the namespace too (snake_ros.nodes.sharing), so that robots in two
namespaces run side by side on one domain.

``--record DIR`` writes a rosbag2 bag (MCAP) of all of the package's topics into DIR,
which must not exist. The bag writer is in this process: the simulator hands it the
bytes of each message it publishes (from the first period on), and a recorder node,
snake_recorder, subscribes to the other nodes' topics. The adaptation takes odom and com
from the simulator in-process too (SimOutputs.deliver): one executor serves the nodes,
and it takes one message per subscription per turn while the simulator publishes many
periods per turn at real_time_factor 0. ``--console`` serves the live
page of snake-console (snake_ros.nodes.console) from this process, on 127.0.0.1
and ``--port``.

One SingleThreadedExecutor serves the nodes (ros_process.spin: the simulator's stepping
services are coroutines, which rclpy's EventsExecutor cannot run).

SIGINT and SIGTERM end the process with exit code 0, the bag closed; a node that refuses
its start-up parameters ends it with one line naming the parameter, the value and the
allowed range, and exit code 1.
"""

import math
import sys

import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter import parameter_dict_from_yaml_file

from . import sharing
from . import status_line
from .parameters import default_config_path
from .ros_process import build, init, parse_args, report_start_up, spin
from ..runtime.bag import BagError, check_new_bag_dir
from ..runtime.cli import fail
from ..runtime.stop import StopFlag

NODE_NAMES = ('snake_simulator', 'snake_gait', 'snake_adaptation')
# Topics of the simulator (as it names them), which it hands to the bag itself when
# recording.
SIMULATOR_TOPICS = ('/clock', 'joint_states', 'odom', 'com', 'module_poses', 'markers',
                    'robot_description', '/tf')


def config_defaults(path: str, node_name: str) -> dict:
    """Return {name: value} of ``node_name`` in a parameter file (its section and ``/**``)."""
    try:
        entries = parameter_dict_from_yaml_file(path, True, [node_name])
    except RuntimeError:                # no section of its own
        entries = parameter_dict_from_yaml_file(path, True, [])
    return {name: Parameter.from_parameter_msg(msg).value for name, msg in entries.items()}


def node_factories(config_path: str, record=None):
    """
    Builders of the nodes, in start order (the recorder, then the clock source first).

    ``record`` (a bag directory that does not exist yet) adds the recorder and gives the
    simulator its ``record``.
    """
    from .adaptation_node import AdaptationNode
    from .gait_node import GaitNode
    from .simulator_node import SimulatorNode
    built = {}

    def defaults(name):
        return config_defaults(config_path, name)

    def forced(name, value):
        return [Parameter(name, value=value)]

    def simulator():
        recorder = built.get('recorder')
        built['simulator'] = SimulatorNode(
            defaults=defaults('snake_simulator'),
            parameter_overrides=forced('publish_clock', True),
            record=recorder.record if recorder is not None else None)
        return built['simulator']

    def adaptation():
        node = AdaptationNode(defaults=defaults('snake_adaptation'), state_in_process=True,
                              parameter_overrides=forced('use_sim_time', True))
        node.take_state(built['simulator'].outputs)
        return node

    def recorder():
        from .recorder_node import RecorderNode
        built['recorder'] = RecorderNode(tapped=SIMULATOR_TOPICS, parameter_overrides=[
            Parameter('use_sim_time', value=True), Parameter('output', value=record)])
        return built['recorder']

    factories = [simulator,
                 lambda: GaitNode(defaults=defaults('snake_gait'),
                                  parameter_overrides=forced('use_sim_time', True)),
                 adaptation]
    return ([recorder] if record is not None else []) + factories


def _add_arguments(parser):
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


def main(args=None):
    argv = list(sys.argv if args is None else args)
    prog, options = parse_args(
        argv, 'snake_simulator, snake_gait and snake_adaptation in one process, with '
        'config/snake.yaml; node parameters go after --ros-args, e.g. bringup --ros-args '
        '-p mu_s:=0.3 (every node that declares mu_s takes it) or -p '
        'snake_gait:omega:=3.0 (that node only)', _add_arguments)
    if not (math.isfinite(options.status_period) and options.status_period >= 0.0):
        fail(prog, f'error: --status-period {options.status_period:g} is not allowed: must '
             f'be a number of seconds >= 0 (0 = off) (see {prog} --help)', 2)
    if options.port is not None and not options.console:
        fail(prog, f'error: --port needs --console (see {prog} --help)', 2)
    record = None
    if options.record is not None:
        try:
            record = check_new_bag_dir(options.record, '--record')
        except BagError as error:
            fail(prog, f'error: {error} (see {prog} --help)', 2)
    console = None
    if options.console:
        from . import console_server
        console = console_server.open_or_exit(
            console_server.DEFAULT_HOST, console_server.DEFAULT_PORT
            if options.port is None else options.port, False, prog)
    namespace = sharing.namespace_of(argv)
    init(prog, argv + sharing.clock_args(argv, namespace))
    nodes, status = [], None
    try:
        with StopFlag(at_once=False) as stop:
            for factory in node_factories(default_config_path(), record):
                if not stop.requested:
                    nodes.append(build(prog, factory))
            report_start_up(nodes)
            if not stop.requested:
                status = status_line.StatusLine(nodes, options.status_period, prog)
                if console is not None:     # read in place, spun on bringup's executor
                    from .console import Console
                    console = Console(console).start(None, nodes[-1].get_namespace(),
                                                     nodes=nodes)
            spin(nodes + ([console.node] if getattr(console, 'node', None) else []), stop)
    except KeyboardInterrupt:       # a signal before the flag was in place
        pass
    finally:
        if console is not None:
            console.stop()          # the page's server (and its node once started)
        if status is not None:
            status.finish()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
