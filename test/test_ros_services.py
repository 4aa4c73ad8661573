"""
Simulator services (issue 3, process test 6): reset, pause and unpause the physics.

The services are reset_simulation, pause_physics and unpause_physics (std_srvs/Empty,
Gazebo's names).

- ``reset_simulation`` brings the head back to the pose it had before the gait started,
  with sim time still monotonic.
- While paused, ``/clock`` is still published but the robot does not move; after
  ``unpause_physics`` it moves again.
"""

import math
import time

from nav_msgs.msg import Odometry
import pytest
from ros_harness import (assert_clean_exit, odom_is_finite, ros_session, stamp_seconds,
                         wrap_angle, yaw_of)
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Empty

pytestmark = pytest.mark.ros

TIMEOUT = 120.0             # s wall
REAL_TIME_FACTOR = 2.0      # the pause must be observable over a useful wall time
MOVED = 0.05                # m: the head has left its start pose
AT_START = 0.01             # m: one publish period of motion (c = 0.28 m/s, 10 ms) is 3 mm
PAUSED_CLOCKS = 20          # /clock messages to see while paused
PAUSE_WALL = 0.5            # s wall of pause observed at least (1 s of sim at RTF 2)


def head(msg):
    p = msg.pose.pose
    return p.position.x, p.position.y, yaw_of(p.orientation)


def distance(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def test_reset_and_pause():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=REAL_TIME_FACTOR)
        odom = ros.subscribe('odom', Odometry)
        clock = ros.subscribe('/clock', Clock)
        ros.spin_until(lambda: odom.count > 5, TIMEOUT, 'odom at rest')
        start_pose = head(odom.last)
        # No gait yet: the robot is at rest on its start pose.
        assert all(distance(head(m), start_pose) < 1e-9 for m in odom.messages)

        gait = ros.start('gait', use_sim_time=True)
        ros.spin_until(lambda: distance(head(odom.last), start_pose) > MOVED, TIMEOUT,
                       f'the head to move {MOVED} m')
        reset = ros.service('reset_simulation', Empty)
        pause = ros.service('pause_physics', Empty)
        unpause = ros.service('unpause_physics', Empty)

        # Reset while running: the next odom is back on the start pose.
        before_reset = stamp_seconds(odom.last.header.stamp)
        asked = time.monotonic()
        ros.call(reset, Empty.Request())
        ros.spin_until(lambda: len(odom.since(asked)) > 0 and any(
            distance(head(m), start_pose) < AT_START for m in odom.since(asked)), TIMEOUT,
            'odom back at the start pose after reset_simulation')
        back = next(m for m in odom.since(asked) if distance(head(m), start_pose) < AT_START)
        assert abs(wrap_angle(head(back)[2] - start_pose[2])) < 0.05, 'heading not reset'
        print(f'reset: first odom after reset {distance(head(back), start_pose) * 1e3:.2f} mm '
              'from the start pose')
        stamps = [stamp_seconds(m.header.stamp) for m in odom.messages]
        assert all(b >= a for a, b in zip(stamps, stamps[1:])), 'sim time went backwards'
        assert stamp_seconds(back.header.stamp) >= before_reset
        ros.spin_until(lambda: distance(head(odom.last), start_pose) > MOVED, TIMEOUT,
                       'motion after the reset')

        # Pause: /clock keeps coming, the robot stays where it is.
        ros.call(pause, Empty.Request(), repeatable=True)
        paused = time.monotonic()
        pose_at_pause = head(odom.last)
        ros.spin_until(lambda: len(clock.since(paused)) >= PAUSED_CLOCKS
                       and time.monotonic() > paused + PAUSE_WALL, TIMEOUT,
                       f'{PAUSED_CLOCKS} /clock messages while paused')
        during = odom.since(paused)
        # Whatever odom came while paused (after the in-flight ones) shows one pose.
        if len(during) > 2:
            still = head(during[-1])
            assert all(distance(head(m), still) < 1e-9 for m in during[2:]), \
                'robot moved while paused'
        last_paused = head(odom.last)
        paused_clocks = len(clock.since(paused))
        clocks = [stamp_seconds(m.clock) for m in clock.messages]
        assert all(b >= a for a, b in zip(clocks, clocks[1:])), '/clock went backwards'
        unpause_asked = time.monotonic()
        ros.call(unpause, Empty.Request(), repeatable=True)
        ros.spin_until(lambda: len(odom.since(unpause_asked)) > 0, TIMEOUT,
                       'odom after unpause_physics')
        first_after = head(odom.since(unpause_asked)[0])
        # Over PAUSE_WALL wall s at RTF 2 the head would have moved ~0.28 m unpaused.
        assert distance(last_paused, pose_at_pause) < 3 * AT_START, (
            f'the head moved {distance(last_paused, pose_at_pause):.3f} m while paused')
        assert distance(first_after, last_paused) < AT_START, (
            f'the head jumped {distance(first_after, last_paused):.3f} m across the pause')
        print(f'pause: {paused_clocks} /clock while paused, {len(during)} odom; '
              f'moved {distance(first_after, pose_at_pause) * 1e3:.2f} mm across the pause')
        ros.spin_until(lambda: distance(head(odom.last), first_after) > MOVED, TIMEOUT,
                       'motion after unpause_physics')
        assert all(odom_is_finite(m) for m in odom.messages)

        assert_clean_exit(gait)
        assert_clean_exit(sim)
