#!/usr/bin/env python3
"""
What the live console costs bringup: real-time factor and CPU with and without it.

Runs the installed ``lib/snake_ros/bringup`` alone and as ``bringup --console`` with a
client that fetches ``/api/state`` every 0.2 s of wall time, as the open page does,
at ``real_time_factor`` 0 (as fast as the machine allows) and 1, the modes of each
round in turn (``--rounds``) so that the machine's load falls on both alike.

- real-time factor: sim time from ``/clock`` over wall time, read from a depth-1
  best-effort subscription (the probe costs little);
- CPU: utime + stime of the bringup process from /proc/<pid>/stat over the same window,
  in % of one core;
- sim time per CPU second of the bringup process (less sensitive to the machine's load
  than the real-time factor, which also depends on how much of a core bringup gets);
- the console's ratios: with the console over without it, in one run.

Usage:  .venv/bin/python benchmarks/bench_console.py [--duration 15] [--warmup 5] [--rounds 2]
                                                     [--rtf 0 1]
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
import urllib.request

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'test'))

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import executable_path, node_environment, reserved_domain  # noqa: E402
from ros_harness import stamp_seconds, TestNode  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

PROBE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
STARTUP_TIMEOUT = 120.0
PAGE_PERIOD_S = 0.2


def cpu_seconds(pid):
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def fresh_clock(probe, clock):
    target = clock.count + 1
    probe.spin_until(lambda: clock.count >= target, 10.0, 'a fresh /clock')
    return time.monotonic(), stamp_seconds(clock.last.clock)


def page_client(url, stop, fetched):
    """Fetch the page's state as the page does, until ``stop`` is set."""
    while not stop.is_set():
        try:
            with urllib.request.urlopen(url.rstrip('/') + '/api/state', timeout=30.0) as reply:
                json.loads(reply.read())
        except OSError:          # still starting, or stopping
            pass
        else:
            fetched.append(time.monotonic())
        stop.wait(PAGE_PERIOD_S)


def run(domain, rtf, console, duration, warmup):
    """(real-time factor, CPU % of one core, page fetches) of one bringup run."""
    command = [executable_path('bringup')]
    if console:
        command += ['--console', '--port', '0']
    command += ['--ros-args', '-p', f'real_time_factor:={rtf}']
    proc = subprocess.Popen(command, env=node_environment(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    probe = TestNode(domain, 'bench_console_probe')
    stop, fetched, client = threading.Event(), [], None
    try:
        if console:
            url = proc.stdout.readline().decode().strip()
            client = threading.Thread(target=page_client, args=(url, stop, fetched),
                                      daemon=True)
            client.start()
        clock = probe.subscribe('/clock', Clock, qos=PROBE_QOS, keep=4)
        probe.spin_until(lambda: clock.count > 0, STARTUP_TIMEOUT, 'first /clock')
        probe.spin_for(warmup)
        wall0, sim0 = fresh_clock(probe, clock)
        cpu0 = cpu_seconds(proc.pid)
        probe.spin_for(duration)
        wall1, sim1 = fresh_clock(probe, clock)
        cpu1 = cpu_seconds(proc.pid)
        n = sum(1 for t in fetched if wall0 <= t <= wall1)
        return (sim1 - sim0) / (wall1 - wall0), 100.0 * (cpu1 - cpu0) / (wall1 - wall0), n
    finally:
        stop.set()
        probe.close()
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if client is not None:
            client.join(timeout=15.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=15.0, help='measured wall s per run')
    parser.add_argument('--warmup', type=float, default=5.0, help='wall s before measuring')
    parser.add_argument('--rounds', type=int, default=2, help='runs of each mode')
    parser.add_argument('--rtf', type=float, nargs='+', default=[0.0, 1.0],
                        help='real_time_factor values to run (default 0 1)')
    options = parser.parse_args()
    print(f'load average before: {os.getloadavg()[0]:.2f}; {options.rounds} rounds of '
          f'{options.duration:g} s (after {options.warmup:g} s)', flush=True)
    results = {}
    with reserved_domain() as domain:
        for _ in range(options.rounds):
            for rtf in options.rtf:
                for console in (False, True):
                    figures = run(domain, rtf, console, options.duration, options.warmup)
                    results.setdefault((rtf, console), []).append(figures)
                    print(f'  real_time_factor {rtf:g} {"with console" if console else "alone":12}'
                          f' achieved {figures[0]:8.2f}x  CPU {figures[1]:5.1f} %'
                          + (f'  page fetches {figures[2]}' if console else ''), flush=True)
    for rtf in options.rtf:
        def median(console, pick):
            return statistics.median(pick(f) for f in results[(rtf, console)])
        alone, joined = (median(c, lambda f: f[0]) for c in (False, True))
        cpu_alone, cpu_joined = (median(c, lambda f: f[1]) for c in (False, True))
        per_alone, per_joined = (median(c, lambda f: 100.0 * f[0] / max(f[1], 1e-9))
                                 for c in (False, True))
        print(f'real_time_factor {rtf:g}: alone {alone:.2f}x, with console {joined:.2f}x '
              f'(ratio {joined / alone:.3f}); CPU {cpu_alone:.1f} % -> {cpu_joined:.1f} % '
              f'of one core; sim s per CPU s {per_alone:.1f} -> {per_joined:.1f} (ratio '
              f'{per_joined / per_alone:.3f}) (medians)')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
