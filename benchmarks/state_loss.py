"""
What a reliable odom subscriber loses at real_time_factor 0 (state topic history).

Starts the installed simulator alone at real_time_factor 0 and reads odom for
DURATION s of wall time with snake_ros.nodes.qos.STATE_RECORDER_QOS on rclpy's
EventsExecutor, which it spins for 2 ms every POLL_S s (0 = all the time, a reader that
keeps up; 0.15 or 1.0 a starved one). Prints samples received and lost (gaps in the
100 Hz stamps), the reader's worst poll gap and the simulator's RSS.

    . scripts/ros_env.sh
    ROS_DOMAIN_ID=121 python benchmarks/state_loss.py POLL_S DURATION
"""

import os
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from nav_msgs.msg import Odometry  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402

from rclpy.experimental.events_executor import EventsExecutor  # noqa: E402
from snake_ros.nodes.messages import odometry_stamp_and_forward_speed  # noqa: E402
from snake_ros.nodes.qos import STATE_RECORDER_QOS  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(poll, duration):
    simulator = os.path.join(ROOT, 'install', 'snake_ros', 'lib', 'snake_ros', 'simulator')
    sim = subprocess.Popen([simulator, '--ros-args', '-p', 'real_time_factor:=0.0'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('state_loss')
    stamps, worst, rss = [], 0.0, 0
    node.create_subscription(
        Odometry, 'odom', lambda data: stamps.append(odometry_stamp_and_forward_speed(data)[0]),
        STATE_RECORDER_QOS, raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + duration
    last = time.monotonic()
    try:
        while time.monotonic() < end:
            spin_end = time.monotonic() + 0.002
            while time.monotonic() < spin_end:
                executor.spin_once(timeout_sec=0.001)
            now = time.monotonic()
            worst, last = max(worst, now - last), now
            time.sleep(poll)
            with open(f'/proc/{sim.pid}/status') as status:
                rss = max(rss, int(status.read().split('VmRSS:')[1].split()[0]))
    finally:
        sim.send_signal(2)
        code = sim.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    s = np.array(stamps)
    gaps = np.diff(s)
    lost = int(np.sum(np.round(gaps[gaps > 0.0105] / 0.01) - 1))
    print(f'depth {STATE_RECORDER_QOS.depth}, poll every {(poll or 0.002) * 1e3:.0f} ms '
          f'(worst gap {worst * 1e3:.0f} ms): {len(s)} received, {lost} lost '
          f'({100 * lost / max(1, len(s) + lost):.2f} %) in {int(np.sum(gaps > 0.0105))} gaps, '
          f'largest {gaps.max():.2f} s of sim time; {s[-1] - s[0]:.0f} s of sim time in '
          f'{duration:g} s; simulator RSS {rss / 1024:.0f} MB, exit {code}')
    return 0 if code == 0 else 1


if __name__ == '__main__':
    sys.exit(main(float(sys.argv[1]), float(sys.argv[2])))
