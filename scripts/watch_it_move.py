#!/usr/bin/env python3
"""
Watch it move without RViz.

Record ``module_poses`` from a running bringup for a few undulation cycles and render
them to a PNG (default ./watch_it_move.png).

    . scripts/ros_env.sh
    install/snake_ros/lib/snake_ros/bringup &          # or the launch file
    python scripts/watch_it_move.py [--cycles 3] [--out FILE]
    python scripts/watch_it_move.py --start-bringup    # starts (and stops) its own bringup

It listens on the ROS_DOMAIN_ID of the environment (0 if unset, as every ROS 2 tool),
with localhost-only discovery.  ``--start-bringup`` runs the installed ``bringup`` on
that domain (or, when ROS_DOMAIN_ID is unset, on a free one from domain_coordinator)
and stops it before it exits.  ``--out`` is checked before anything starts, and the
figure is written atomically.  Ctrl-C (SIGINT) or SIGTERM stops the recording:
what arrived so far is drawn, exit code 0.  On a machine with RViz, ``markers``
(visualization_msgs/MarkerArray in frame ``odom``) draws the same robot live.
"""

import math
import os
import subprocess
import sys
import time

from snake_ros.runtime.stop import check_stop, StopFlag, Stopped

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

PROG = 'watch_it_move'


def yaw(orientation) -> float:
    return 2.0 * math.atan2(orientation.z, orientation.w)


def parse_args(argv=None):
    from snake_ros.runtime.cli import OneLineArgumentParser
    parser = OneLineArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument('--cycles', type=float, default=3.0,
                        help='undulation cycles to record (default 3)')
    parser.add_argument('--out', default='watch_it_move.png',
                        help='PNG to write (default ./watch_it_move.png)')
    parser.add_argument('--start-bringup', action='store_true',
                        help='start the installed bringup (real_time_factor 4) instead of '
                        'recording from one that runs')
    parser.add_argument('--wait', type=float, default=20.0,
                        help='wall seconds to wait for the first module_poses (default 20)')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='wall-time limit of the recording (s, default 120)')
    args = parser.parse_args(argv)
    if not args.cycles > 0 or not math.isfinite(args.cycles):
        parser.error(f'--cycles = {args.cycles!r} is not allowed: must be > 0')
    for name in ('wait', 'timeout'):
        if not getattr(args, name) > 0:
            parser.error(f'--{name} = {getattr(args, name)!r} is not allowed: must be > 0')
    return parser, args


def check_out(parser, path: str) -> str:
    """Return the absolute PNG path; refuse it in one line if it cannot be written."""
    from snake_ros.tools.output import OutputError, check_output_dir
    absolute = os.path.abspath(path)
    if os.path.isdir(absolute):
        parser.error(f'--out = {path!r} is not allowed: it is a directory; give a file name')
    if not absolute.endswith('.png'):
        parser.error(f'--out = {path!r} is not allowed: must end in .png')
    try:
        check_output_dir(os.path.dirname(absolute), option='--out (its directory)')
    except OutputError as error:
        parser.error(str(error))
    return absolute


def main(argv=None) -> int:
    with StopFlag():
        return _main(argv)


def _main(argv=None) -> int:
    parser, args = parse_args(argv)
    out = check_out(parser, args.out)
    samples = []
    state = {'omega': None, 'bringup_code': None}
    try:
        return record_and_draw(args, out, samples, state)
    except Stopped as stop:
        if len(samples) >= 2:
            draw(out, samples, state, args.cycles)
            print(f'{PROG}: stopped by {stop.name}; wrote {out} from the {len(samples)} '
                  'module_poses messages recorded', file=sys.stderr)
        else:
            print(f'{PROG}: stopped by {stop.name}; nothing recorded, nothing written',
                  file=sys.stderr)
        return 0


def record_and_draw(args, out, samples, state) -> int:
    import numpy as np
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from snake_ros.model.params import gait_params_from
    from snake_ros.nodes.parameters import default_config_path, load_param_file
    from snake_ros.nodes.qos import COMMAND_QOS, STATE_SUBSCRIBER_QOS

    state['omega'] = gait_params_from(load_param_file(default_config_path())).omega
    holder, process = None, None
    domain = os.environ.get('ROS_DOMAIN_ID')
    try:
        if args.start_bringup and not domain:
            from domain_coordinator import domain_id
            holder = domain_id()
            domain = str(holder.__enter__())
        domain = domain or '0'
        os.environ['ROS_DOMAIN_ID'] = domain
        if args.start_bringup:
            process = start_bringup(domain)
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(domain),
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node('watch_it_move', context=context)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def on_poses(msg: PoseArray):
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            centres = np.array([[p.position.x, p.position.y] for p in msg.poses])
            # module poses are oriented like head_link: F_j turned by π
            headings = np.array([yaw(p.orientation) - math.pi for p in msg.poses])
            samples.append((t, centres, headings))

        def on_omega(msg: Float64):
            if msg.data > 0 and math.isfinite(msg.data):
                state['omega'] = msg.data

        node.create_subscription(PoseArray, 'module_poses', on_poses, STATE_SUBSCRIBER_QOS)
        node.create_subscription(Float64, 'gait/omega', on_omega, COMMAND_QOS)
        start = time.monotonic()
        try:
            while True:
                check_stop()
                executor.spin_once(timeout_sec=0.05)
                if process is not None and process.poll() is not None:
                    print(f'{PROG}: bringup exited with code {process.returncode} before '
                          f'{len(samples)} module_poses messages covered {args.cycles:g} '
                          'cycles', file=sys.stderr)
                    return 1
                elapsed = time.monotonic() - start
                if not samples and elapsed > args.wait:
                    print(f'{PROG}: no module_poses on ROS_DOMAIN_ID={domain} within '
                          f'{args.wait:g} s: start bringup first '
                          '(install/snake_ros/lib/snake_ros/bringup) or pass --start-bringup',
                          file=sys.stderr)
                    return 1
                if samples and samples[-1][0] - samples[0][0] >= args.cycles * period(state):
                    break
                if elapsed > args.timeout:
                    print(f'{PROG}: only {len(samples)} module_poses messages in '
                          f'{args.timeout:g} s', file=sys.stderr)
                    return 1
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    finally:
        if process is not None:
            state['bringup_code'] = stop_bringup(process)
        if holder is not None:
            holder.__exit__(None, None, None)
    draw(out, samples, state, args.cycles)
    code = state['bringup_code']
    print(f'wrote {out} from {len(samples)} module_poses messages'
          + ('' if code is None else f'; bringup exit code {code}'))
    return 0 if code in (None, 0) else 1


def period(state) -> float:
    return 2.0 * math.pi / state['omega']


def start_bringup(domain: str):
    from ament_index_python.packages import get_package_prefix

    from snake_ros.runtime.stop import child_environment
    bringup = os.path.join(get_package_prefix('snake_ros'), 'lib', 'snake_ros', 'bringup')
    env = dict(child_environment(), ROS_DOMAIN_ID=domain)   # bringup dies with this script
    return subprocess.Popen([bringup, '--ros-args', '-p',
                             'snake_simulator:real_time_factor:=4.0'], env=env,
                            start_new_session=True)


def stop_bringup(process) -> int:
    import signal
    # SIGTERM, which bringup takes as it takes Ctrl-C; one that comes while bringup's
    # interpreter still starts (a stop right after --start-bringup) ends it silently,
    # where SIGINT would print a KeyboardInterrupt traceback.
    for sig, wait in ((signal.SIGTERM, 30.0), (signal.SIGKILL, 10.0)):
        if process.poll() is not None:
            break
        process.send_signal(sig)
        try:
            process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return process.wait()


def draw(out, samples, state, cycles) -> None:
    import numpy as np

    from snake_ros.model.params import robot_params_from
    from snake_ros.nodes.parameters import default_config_path, load_param_file
    from snake_ros.tools.render import render_snapshots

    robot = robot_params_from(load_param_file(default_config_path()))
    half = period(state) / 2
    t0 = samples[0][0]
    snapshots, times, com, next_snap = [], [], [], t0
    for t, centres, headings in samples:
        com.append(centres.mean(axis=0))
        if t >= next_snap:
            snapshots.append((centres, headings))
            times.append(t - t0)
            next_snap += half
    span = samples[-1][0] - t0
    render_snapshots(out, snapshots, robot.module_length, robot.contact_offset,
                     com_path=np.array(com), times=times,
                     title=f'module_poses from bringup ({len(samples)} messages, '
                     f'{span / period(state):.3g} of {cycles:g} cycles; time since the first '
                     'message)')


if __name__ == '__main__':
    sys.exit(main())
