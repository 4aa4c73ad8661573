#!/usr/bin/env python3
"""
Speed of the ROS nodes: real-time factor and CPU share per node.

Runs the installed ``lib/snake_ros/bringup`` (three nodes in one process) and then
``simulator`` + ``gait`` + ``adaptation`` as three processes, each time with
``real_time_factor: 0`` (as fast as the machine allows; ``--real-time-factor``
sets another target), p = 10 and 100 Hz publishing, for a fixed wall time on a ROS
domain of its own (localhost discovery).

- real-time factor: sim time from ``/clock`` over wall time (time.monotonic()), read
  once per second from a depth-1 best-effort subscription (so the probe costs little);
- CPU share: utime + stime from /proc/<pid>/stat over the same window, in % of one
  core, and the sim time per CPU second (less sensitive to the machine's load than
  the real-time factor, which also depends on how much of a core the nodes get);
- motion check: share of ``joint_states`` samples (over ~1 s at the end) whose joint
  velocities are not all zero, i.e. the gait kept the simulator supplied;
- the load average before and after each mode: other processes share the 2 cores.

Mode ``record`` is ``bringup --record DIR`` (the recorder node in the same process, all
topics): besides the above it prints the speed against plain ``bringup`` when both ran,
the bag's size per simulated minute, and whether messages were lost, counted from the
bag (joint_states, odom and com against sim time x publish rate, from the first period).

``--tree DIR`` runs the nodes from the source tree DIR (``python -m
snake_ros.<node>``, DIR first on the path) instead of the installed executables,
e.g. to compare with an older version exported by ``git archive``. Mode ``old``
(with ``--old-tree DIR``) is bringup from DIR in the same run, for a ratio of this
version against that one (e.g. ``git worktree add /tmp/old358 358dc6b``).

Usage:  .venv/bin/python benchmarks/bench_bringup.py [--duration 20] [--warmup 5]
        [--modes bringup,record,separate,old] [--old-tree DIR]
        [--real-time-factor 0] [--tree DIR]
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'test'))

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import (node_environment, NodeProcess, reserved_domain,  # noqa: E402
                         stamp_seconds, TestNode)
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from snake_ros.tools.node_process import format_parameter, STOP_TIMEOUT  # noqa: E402

PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
STATE_PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
STARTUP_TIMEOUT = 120.0
MODULES = {'bringup': 'snake_ros.nodes.bringup', 'simulator': 'snake_ros.nodes.simulator_node',
           'gait': 'snake_ros.nodes.gait_node', 'adaptation': 'snake_ros.nodes.adaptation_node'}


class TreeProcess:
    """A node run as ``python -m snake_ros.<module>`` from a source tree (see --tree)."""

    def __init__(self, executable, domain, parameters, tree, extra_args=()):
        self.label = executable
        command = [sys.executable, '-m', MODULES[executable], *extra_args, '--ros-args']
        for name, value in parameters.items():
            command += ['-p', f'{name}:={format_parameter(value)}']
        env = node_environment(domain)
        env['PYTHONPATH'] = os.pathsep.join([tree, env.get('PYTHONPATH', '')])
        self._log = tempfile.NamedTemporaryFile(prefix=f'snake_{executable}_', suffix='.log',
                                                delete=False)
        # cwd = the tree: python -m puts the working directory first on the path.
        self.process = subprocess.Popen(command, env=env, cwd=tree, stdin=subprocess.DEVNULL,
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        start_new_session=True)
        self.pid = self.process.pid

    def alive(self):
        return self.process.poll() is None

    def stop(self, timeout=STOP_TIMEOUT):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
        code = self.process.wait()
        self._log.close()
        return code

    def cpu_seconds(self):
        with open(f'/proc/{self.pid}/stat') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf(os.sysconf_names['SC_CLK_TCK'])


def fresh_clock(test_node, recorder, timeout=10.0):
    """(wall, sim) of a /clock message received now (not the one waiting in the cache)."""
    target = recorder.count + 2
    test_node.spin_until(lambda: recorder.count >= target, timeout, 'a fresh /clock')
    return recorder.received[-1], stamp_seconds(recorder.last.clock)


def cpu_times(processes):
    return {p.label: p.cpu_seconds() for p in processes}


def warm_numba(tree):
    """Compile (or load from the cache) the model's kernels as the nodes of ``tree`` will."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([tree, os.environ.get('PYTHONPATH', '')]))
    subprocess.run([sys.executable, '-c', 'from snake_ros.model import protocols\n'
                    'from snake_ros.model.params import GaitParams, RobotParams\n'
                    'run = protocols.CycleRun(RobotParams(), GaitParams())\n'
                    'run.hold(1.0)\nrun.cycle()\n'], env=env, cwd=tree, check=True)


def start(executable, domain, parameters, args, extra_args=(), tree=None):
    tree = tree or args.tree
    if tree:
        return TreeProcess(executable, domain, parameters, tree, extra_args)
    # '--' ends the ROS arguments; what follows reaches bringup's own parser.
    return NodeProcess(executable, domain, parameters,
                       ros_args=('--', *extra_args) if extra_args else ())


def run_mode(mode, args):
    duration, warmup = args.duration, args.warmup
    sim_parameters = {'real_time_factor': args.real_time_factor, 'publish_rate': 100.0,
                      'num_modules': 10}
    load_before = os.getloadavg()
    bag_dir = None
    with reserved_domain() as domain:
        if mode in ('bringup', 'record', 'old'):
            # bringup loads config/snake.yaml; node-prefixed overrides reach one node only.
            parameters = {f'snake_simulator:{k}': v for k, v in sim_parameters.items()}
            extra = []
            if mode == 'record':
                bag_dir = os.path.join(tempfile.mkdtemp(prefix='bench_bag_'), 'bag')
                extra += ['--record', bag_dir]
                if args.record_topics:
                    parameters['snake_recorder:topics'] = args.record_topics.split(',')
            processes = [start('bringup', domain, parameters, args, extra,
                               tree=args.old_tree if mode == 'old' else None)]
        else:
            processes = [start('simulator', domain, sim_parameters, args),
                         start('gait', domain, {'use_sim_time': True}, args),
                         start('adaptation', domain, {'use_sim_time': True}, args)]
        probe = TestNode(domain, name='bench_probe')
        try:
            clock = probe.subscribe('/clock', Clock, qos=PROBE_QOS, keep=4)
            probe.spin_until(lambda: clock.count > 0, STARTUP_TIMEOUT, 'first /clock',
                             processes)
            # Warm-up: discovery, first trajectories, numba dispatch.
            warm_end = time.monotonic() + warmup
            while time.monotonic() < warm_end:
                time.sleep(0.2)
            probe_cpu0 = time.process_time()
            wall0, sim0 = fresh_clock(probe, clock)
            cpu0 = cpu_times(processes)
            samples = []
            previous = (wall0, sim0)
            end = wall0 + duration
            while time.monotonic() < end:
                time.sleep(max(0.0, min(1.0, end - time.monotonic())))
                now = fresh_clock(probe, clock)
                if now[0] > previous[0]:
                    samples.append((now[1] - previous[1]) / (now[0] - previous[0]))
                previous = now
            wall1, sim1 = previous
            cpu1 = cpu_times(processes)
            probe_cpu = time.process_time() - probe_cpu0
            elapsed = wall1 - wall0

            states = probe.subscribe('joint_states', JointState, qos=STATE_PROBE_QOS)
            probe.spin_for(1.0)
            moving = sum(1 for m in states.messages if any(abs(v) > 1e-9 for v in m.velocity))
            alive = all(p.alive() for p in processes)
        finally:
            codes = {p.label: p.stop() for p in processes}
            probe.close()

    rtf = (sim1 - sim0) / elapsed
    tree = args.old_tree if mode == 'old' else args.tree
    source = f'source tree {tree}' if tree else 'installed executables'
    print(f'\n== {mode}: {len(processes)} process(es) ({source}), real_time_factor '
          f'{args.real_time_factor:g}, p = 10, 100 Hz publishing, {elapsed:.1f} s wall '
          f'measured after {warmup:.0f} s warm-up')
    print(f'load average before: {" ".join(f"{x:.2f}" for x in load_before)}')
    print(f'real-time factor (sim/wall): {rtf:.1f}x overall; per second min '
          f'{min(samples):.1f}x, median {statistics.median(samples):.1f}x, max '
          f'{max(samples):.1f}x ({sim1 - sim0:.1f} s of sim time)')
    total = 0.0
    for label in cpu0:
        share = 100.0 * (cpu1[label] - cpu0[label]) / elapsed
        total += share
        print(f'CPU {label:>11s}: {share:6.1f} % of one core')
    if len(cpu0) > 1:
        print(f'CPU       total: {total:6.1f} % of one core')
    if total > 0:
        print(f'sim time per CPU second (all nodes): {rtf / (total / 100.0):.1f} s')
    print(f'CPU probe (this script): {100.0 * probe_cpu / elapsed:.1f} % of one core')
    print(f'motion check: {moving}/{states.count} joint_states samples in 1 s wall with '
          f'nonzero joint velocity')
    print(f'exit codes on SIGINT: {codes}; all alive at the end: {alive}')
    print(f'load average after: {" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    if bag_dir is not None:
        bag_report(bag_dir)
    return rtf


def bag_report(bag_dir):
    """Size per simulated minute and lost messages, counted from the bag (mcap reader)."""
    import glob
    import shutil

    from mcap.reader import make_reader
    path = glob.glob(os.path.join(bag_dir, '*.mcap'))[0]
    times = {}
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            times.setdefault(channel.topic, []).append(message.log_time)
    size = sum(os.path.getsize(f) for f in glob.glob(os.path.join(bag_dir, '*')))
    span = max(max(v) for v in times.values()) * 1e-9
    print(f'bag: {size / 1e6:.1f} MB for {span:.1f} s of sim time = '
          f'{size / 1e6 / (span / 60.0):.2f} MB per simulated minute; '
          f'{sum(len(v) for v in times.values())} messages on {len(times)} topics')
    for topic in ('/joint_states', '/odom', '/com'):
        stamps = sorted(times.get(topic, []))
        if not stamps:
            print(f'bag: {topic} not recorded')
            continue
        expected = round((stamps[-1] - 10_000_000) / 10_000_000) + 1   # from t = 0.01 s
        print(f'bag: {topic}: {len(stamps)} messages, {expected} publish periods from '
              f'0.01 s to {stamps[-1] * 1e-9:.2f} s -> {expected - len(stamps)} lost')
    shutil.rmtree(os.path.dirname(bag_dir), ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='wall s measured per mode')
    parser.add_argument('--warmup', type=float, default=5.0, help='wall s before measuring')
    parser.add_argument('--modes', default='bringup,separate',
                        help='comma list of bringup, record (bringup --record), separate')
    parser.add_argument('--real-time-factor', type=float, default=0.0,
                        help="the simulator's real_time_factor (0 = as fast as possible)")
    parser.add_argument('--old-tree', default=None,
                        help='mode old: run bringup from this source tree (another version)')
    parser.add_argument('--record-topics', default=None,
                        help='record mode: comma list of topics (default: all of them)')
    parser.add_argument('--tree', default=None,
                        help='run the nodes from this source tree instead of the installed '
                        'executables')
    args = parser.parse_args(argv)
    modes = [mode.strip() for mode in args.modes.split(',')]
    if 'old' in modes and not args.old_tree:
        parser.error('mode old needs --old-tree DIR')
    for option in ('tree', 'old_tree'):
        tree = getattr(args, option)
        if tree:
            tree = os.path.abspath(tree)
            if not os.path.isfile(os.path.join(tree, 'snake_ros', 'nodes', 'bringup.py')):
                parser.error(f'--{option.replace("_", "-")} {tree}: no '
                             'snake_ros/nodes/bringup.py there')
            setattr(args, option, tree)
            warm_numba(tree)
    print(f'machine: {os.cpu_count()} CPUs, load average {os.getloadavg()}')
    speeds = {}
    for mode in modes:
        speeds[mode] = run_mode(mode, args)
    if 'bringup' in speeds and 'old' in speeds:
        print(f'\nthis version against {args.old_tree}: {speeds["bringup"]:.1f}x against '
              f'{speeds["old"]:.1f}x = {speeds["bringup"] / speeds["old"]:.2f} of its speed')
    if 'bringup' in speeds and 'record' in speeds:
        print(f'\nrecording: {speeds["record"]:.1f}x against {speeds["bringup"]:.1f}x without = '
              f'{100.0 * (1.0 - speeds["record"] / speeds["bringup"]):.0f} % of the speed lost')
    print(f'\nload average at the end {os.getloadavg()}')


if __name__ == '__main__':
    main()
