"""
Bad joint_trajectory messages (issue 3, process test 4; docs/model.md §8 rules).

The simulator runs alone; the test drives its joints to a known posture with a valid
trajectory, then sends each bad message. Each bad message would move the joints
elsewhere if it were applied; the simulator must keep publishing finite state, keep
the posture, and stay alive. A final valid trajectory shows it still obeys.
"""

import math

from builtin_interfaces.msg import Duration
from nav_msgs.msg import Odometry
import pytest
from ros_harness import (assert_clean_exit, joint_positions, joint_state_is_finite,
                         odom_is_finite, ros_session, stamp_seconds)
from sensor_msgs.msg import JointState
from snake_ros.model.params import RobotParams
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

TIMEOUT = 120.0          # s wall
REAL_TIME_FACTOR = 2.0   # a bad message is delivered long before OBSERVE has passed
OBSERVE = 0.6            # s of sim time watched after each bad message (> its 0.3 s)
NAMES = RobotParams().joint_names
COUNT = len(NAMES)
GOOD = [0.2 * math.sin(0.7 * j) for j in range(COUNT)]       # rad
BAD = [-value - 0.1 for value in GOOD]                        # where a bad message points
FINAL = [0.5 * value for value in GOOD]
TOLERANCE = 1e-6         # rad: a held joint


def duration(seconds):
    return Duration(sec=int(seconds), nanosec=int(round((seconds % 1.0) * 1e9)))


def point(positions, seconds, velocities=None, accelerations=None):
    return JointTrajectoryPoint(
        positions=list(positions),
        velocities=list(velocities if velocities is not None else [0.0] * len(positions)),
        accelerations=list(accelerations if accelerations is not None
                           else [0.0] * len(positions)),
        time_from_start=duration(seconds))


def trajectory(names, points):
    msg = JointTrajectory()   # header.stamp 0 = now
    msg.joint_names = list(names)
    msg.points = list(points)
    return msg


def hold(positions):
    """
    Return a valid trajectory: go to ``positions`` and stay.

    Two points, strictly increasing times.
    """
    return trajectory(NAMES, [point(positions, 0.2), point(positions, 0.3)])


def bad_messages():
    wrong_names = NAMES[:-1] + ['joint_99']
    nan = list(BAD)
    nan[3] = math.nan
    inf_velocity = [0.0] * COUNT
    inf_velocity[2] = math.inf
    return {
        'wrong joint names': trajectory(wrong_names, [point(BAD, 0.2), point(BAD, 0.3)]),
        'missing joint name': trajectory(NAMES[:-1], [point(BAD[:-1], 0.2),
                                                      point(BAD[:-1], 0.3)]),
        'mismatched positions length': trajectory(NAMES, [point(BAD[:-1], 0.2, [0.0] * COUNT,
                                                                [0.0] * COUNT)]),
        'mismatched velocities length': trajectory(NAMES, [point(BAD, 0.2, [0.0] * 3)]),
        'NaN position': trajectory(NAMES, [point(nan, 0.2), point(BAD, 0.3)]),
        'inf velocity': trajectory(NAMES, [point(BAD, 0.2, inf_velocity), point(BAD, 0.3)]),
        'non-increasing time_from_start': trajectory(NAMES, [point(BAD, 0.2),
                                                             point(BAD, 0.2)]),
        'decreasing time_from_start': trajectory(NAMES, [point(BAD, 0.3), point(BAD, 0.1)]),
        'empty message': JointTrajectory(),
        '1e6 rad': trajectory(NAMES, [point([1e6] * COUNT, 0.2), point([1e6] * COUNT, 0.3)]),
    }


def test_bad_trajectories_change_nothing():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=REAL_TIME_FACTOR)
        states = ros.subscribe('joint_states', JointState)
        odom = ros.subscribe('odom', Odometry)
        command = ros.publisher('joint_trajectory', JointTrajectory)
        ros.spin_until(lambda: states.count > 0, TIMEOUT, 'joint_states')

        def sim_now():
            return stamp_seconds(states.last.header.stamp)

        def settled_at(target, since):
            recent = [m for m in states.messages if stamp_seconds(m.header.stamp) > since]
            return len(recent) >= 5 and all(
                abs(a - b) < TOLERANCE for m in recent[-5:]
                for a, b in zip(joint_positions(m, NAMES), target))

        sent = sim_now()
        command.publish(hold(GOOD))
        ros.spin_until(lambda: settled_at(GOOD, sent + 0.3), TIMEOUT,
                       'the joints to reach the valid posture')

        for label, msg in bad_messages().items():
            sent = sim_now()
            first = states.count
            command.publish(msg)
            ros.spin_until(lambda: sim_now() > sent + OBSERVE, TIMEOUT,
                           f'{OBSERVE} s of sim time after the {label}')
            after = states.messages[first:]
            assert len(after) >= 10, f'simulator stopped publishing after the {label}'
            for m in after:
                assert joint_state_is_finite(m), f'non-finite joint_states after the {label}'
                moved = max(abs(a - b) for a, b in zip(joint_positions(m, NAMES), GOOD))
                assert moved < TOLERANCE, (
                    f'the {label} moved joint positions by {moved:.3g} rad '
                    f'(at sim time {stamp_seconds(m.header.stamp):.3f} s)')
            assert odom_is_finite(odom.last), f'non-finite odom after the {label}'
            assert sim.alive(), f'simulator died on the {label}:\n{sim.output()}'

        # Still in service: a valid trajectory is followed.
        sent = sim_now()
        command.publish(hold(FINAL))
        ros.spin_until(lambda: settled_at(FINAL, sent + 0.3), TIMEOUT,
                       'the joints to follow a valid trajectory after the bad ones')
        assert 'WARN' in sim.output(tail=200000), 'no warning logged for rejected trajectories'

        assert_clean_exit(sim)
