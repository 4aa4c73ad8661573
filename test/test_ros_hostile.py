"""
Hostile clients against the running nodes (separate processes, own ROS_DOMAIN_ID).

- Finite but hostile trajectories (100 and 1e300 rad/s), parameters the model cannot
  integrate (friction_zones mu 1e300, friction_velocity_eps 1e-20 and 1e-300,
  max_phase_step 5e-324), a wall-clock-stamped trajectory: refused; odom and
  joint_states stay finite, the physics keeps going and the robot keeps moving.
- A stream of single-point trajectories at time_from_start 0 no longer stalls it.
- A 1 kHz gait/omega_cmd stream (half of the values invalid): consecutive
  trajectories join to < 1e-6 rad and joint_states do not jump.
- At real_time_factor 0: a reliable subscriber with the recorder QoS receives every
  odom, and slip_factor comes once per cycle.
"""

import math
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_harness import (assert_clean_exit, joint_positions, joint_state_is_finite,
                         odom_is_finite, ros_session, stamp_seconds)
from sensor_msgs.msg import JointState
from snake_ros.model.params import RobotParams
from snake_ros.model.trajectory import Trajectory, validate_trajectory
from snake_ros.nodes.messages import duration_msg, odometry_stamp_and_forward_speed, time_msg
from snake_ros.nodes.qos import STATE_RECORDER_QOS
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

TIMEOUT = 120.0
NAMES = RobotParams().joint_names
N = len(NAMES)


def hostile(velocity):
    msg = JointTrajectory(joint_names=list(NAMES))
    for k in range(1, 11):
        msg.points.append(JointTrajectoryPoint(
            positions=[0.5 * (-1) ** k] * N, velocities=[velocity * (-1) ** k] * N,
            accelerations=[0.0] * N, time_from_start=duration_msg(0.1 * k)))
    return msg


def single_point(position):
    msg = JointTrajectory(joint_names=list(NAMES))
    msg.points.append(JointTrajectoryPoint(
        positions=[position] * N, velocities=[0.0] * N, accelerations=[0.0] * N,
        time_from_start=duration_msg(0.0)))
    return msg


def last_stamp(recorder):
    return stamp_seconds(recorder.last.header.stamp) if recorder.last else -1.0


def test_hostile_trajectories_and_parameters_leave_the_state_finite():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=2.0)
        gait = ros.start('gait', use_sim_time=True)
        odom = ros.subscribe('odom', Odometry)
        joints = ros.subscribe('joint_states', JointState)
        ros.spin_until(lambda: last_stamp(odom) > 1.0, TIMEOUT, 'odom past 1 s')
        trajectories = ros.publisher('joint_trajectory', JointTrajectory)
        for velocity in (100.0, 1e300):
            for _ in range(5):
                trajectories.publish(hostile(velocity))
        # A trajectory stamped with wall time (a gait without use_sim_time).
        wall = hostile(1.0)
        wall.points = wall.points[:1]
        wall.header.stamp = time_msg(time.time())
        trajectories.publish(wall)

        sim_params = ros.parameters('snake_simulator')
        assert sim_params.set('friction_zones.x_bounds', [100.0]).successful
        for name, value in (('friction_zones.mu_s', [0.6, 1e300]),
                            ('friction_velocity_eps', 1e-20),
                            ('friction_velocity_eps', 1e-300),
                            ('mu_s', 1e300)):
            result = sim_params.set(name, value)
            assert not result.successful, f'{name}={value} accepted'
            assert name in result.reason, result.reason
        # The README's example works on the default config: mu_k follows mu_s.
        result = sim_params.set('mu_s', 0.3)
        assert result.successful, result.reason
        assert sim_params.get('mu_s', 'mu_k') == [0.3, 0.24]
        gait_params = ros.parameters('snake_gait')
        result = gait_params.set('max_phase_step', 5e-324)
        assert not result.successful and 'max_phase_step' in result.reason

        mark = last_stamp(odom)
        start_pose = odom.last.pose.pose.position
        ros.spin_until(lambda: last_stamp(odom) > mark + 3.0, TIMEOUT, '3 s more of odom')
        moved = math.hypot(odom.last.pose.pose.position.x - start_pose.x,
                           odom.last.pose.pose.position.y - start_pose.y)
        assert moved > 0.02, f'the robot moved only {moved} m in 3 s after the attack'
        assert all(odom_is_finite(m) for m in odom.messages)
        assert all(joint_state_is_finite(m) for m in joints.messages)
        assert max(abs(v) for m in joints.messages for v in m.velocity) < 50.0
        assert sim.alive() and gait.alive()
        for proc in (gait, sim):
            assert_clean_exit(proc)
        log = sim.output(200000)
        assert 'max_joint_velocity' in log
        assert 'use_sim_time' in log, 'no warning about the wall-clock stamp'


def test_repeated_single_point_trajectory_does_not_stall_the_physics():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=1.0, trajectory_wait=1.0)
        odom = ros.subscribe('odom', Odometry)
        joints = ros.subscribe('joint_states', JointState)
        ros.spin_until(lambda: odom.count > 0, TIMEOUT, 'odom')
        trajectories = ros.publisher('joint_trajectory', JointTrajectory)
        first = last_stamp(odom)
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            trajectories.publish(single_point(math.pi / 2))
            ros.spin_for(0.02)
        advanced = last_stamp(odom) - first
        print(f'single-point stream: sim time advanced {advanced:.3f} s in 4 s of wall time')
        # Stalled, it advanced one period per trajectory_wait (~0.04 s in 4 s).
        assert advanced > 2.0, f'sim time advanced {advanced:.3f} s in 4 s of wall time'
        assert np.allclose(joint_positions(joints.last, NAMES), math.pi / 2, atol=1e-6)
        assert all(odom_is_finite(m) for m in odom.messages)
        assert_clean_exit(sim)


def test_trajectory_seams_under_a_1khz_omega_cmd_stream():
    rng = np.random.default_rng(3)
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=1.0)
        gait = ros.start('gait', use_sim_time=True)
        trajectories = ros.subscribe('joint_trajectory', JointTrajectory, depth=10000)
        joints = ros.subscribe('joint_states', JointState, depth=10000)
        ros.spin_until(lambda: trajectories.count > 5, TIMEOUT, 'joint_trajectory')
        commands = ros.publisher('gait/omega_cmd', Float64)
        invalid = [-1.0, 0.0, math.nan, math.inf, 1e9]
        sent = 0
        # 3000 commands at 1 kHz: 3 s when the test gets its core, longer (up to 9 s)
        # when the machine is loaded and this loop cannot keep the pace.
        end = time.monotonic() + 9.0
        next_send = time.monotonic()
        while sent < 3000 and time.monotonic() < end:
            now = time.monotonic()
            if now >= next_send:
                value = (float(rng.uniform(1.0, 3.5)) if rng.random() < 0.5
                         else invalid[int(rng.integers(len(invalid)))])
                commands.publish(Float64(data=value))
                sent += 1
                next_send += 1e-3
            ros.node.executor.spin_once(timeout_sec=0.0)
        ros.spin_for(1.0)
        assert sent > 1500, f'only {sent} commands in 9 s'
        plans = []
        for msg in trajectories.messages:
            points = validate_trajectory(msg.joint_names, msg.points, NAMES)
            plans.append(Trajectory(points, stamp_seconds(msg.header.stamp)))
        assert len(plans) > 100, f'only {len(plans)} trajectories'
        seams = [float(np.max(np.abs(a.sample(b.start_time)[0] - b.points.positions[0])))
                 for a, b in zip(plans, plans[1:])]
        print(f'{sent} commands, {len(plans)} trajectories, worst seam {max(seams):.3g} rad')
        # Without the stream the seams are ~6.5e-8 rad (the quintic's error between
        # points); before the schedule kept its pending ramps they reached 0.64 rad.
        assert max(seams) < 1e-6, f'worst seam {max(seams):.3g} rad'
        # Samples from the first trajectory in force on: before it the simulator holds its
        # initial pose (all zeros), and the first trajectory puts the joints on the gait.
        # Under load that is later than the first trajectory this test received (the
        # simulator's reader can match the gait after this test's), so the samples start
        # at the first one off the initial pose.
        q = np.array([joint_positions(m, NAMES) for m in joints.messages
                      if stamp_seconds(m.header.stamp) > plans[0].start_time + 0.01])
        moved = np.flatnonzero(np.any(np.abs(q) > 0.0, axis=1))
        assert moved.size, 'the joints never left the initial pose'
        q = q[moved[0]:]
        assert len(q) > 200, f'only {len(q)} joint_states under the trajectories'
        steps = np.max(np.abs(np.diff(q, axis=0)), axis=1)
        print(f'largest joint_states step {steps.max():.3g} rad over {len(q)} samples')
        assert steps.max() < 0.05
        for proc in (gait, sim):
            assert_clean_exit(proc)


def test_every_odom_and_every_cycle_at_real_time_factor_0():
    """
    A reliable odom reader loses nothing; one slip_factor per cycle of sim time.

    A reliable reader with the recorder QoS on rclpy's EventsExecutor (as the adaptation
    node and a recorder run) loses nothing while it keeps within the publisher's history
    (STATE_HISTORY_DEPTH samples, 100 s of sim time); and the adaptation publishes one
    slip_factor per cycle of sim time.
    """
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=0.0)
        gait = ros.start('gait', use_sim_time=True)
        adaptation = ros.start('adaptation', enabled=False, use_sim_time=True)
        stamps = []
        lags = [0.0]                   # sim time between the newest stamps of two polls
        reader = rclpy.create_node('odom_reader', context=ros.node.node.context)
        reader.create_subscription(
            Odometry, 'odom', lambda data: stamps.append(
                odometry_stamp_and_forward_speed(data)[0]), STATE_RECORDER_QOS, raw=True)
        executor = EventsExecutor(context=reader.context)
        executor.add_node(reader)
        newest = [None]

        def take():
            """Hand the reader what came for 2 ms of wall time."""
            end = time.monotonic() + 0.002
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.001)
            if newest[0] is not None and stamps and stamps[-1] > newest[0]:
                lags.append(stamps[-1] - newest[0])
            newest[0] = stamps[-1] if stamps else None
            return stamps

        slips = ros.subscribe('slip_factor', Float64, depth=1000)
        omega = 1.7453292519943295
        period = 2.0 * math.pi / omega

        def poll_until(condition, timeout, what):
            """Take odom every ~2 ms (a reader that keeps up) until ``condition``."""
            deadline = time.monotonic() + timeout
            while not condition():
                assert time.monotonic() < deadline, f'timed out waiting for {what}'
                for proc in (sim, gait, adaptation):
                    assert proc.alive(), proc.output()
                take()
                ros.node.executor.spin_once(timeout_sec=0.002)
                take()

        poll_until(lambda: stamps and slips.count > 0, TIMEOUT, 'a first slip_factor')
        first_slip_at = stamps[-1]
        count_at = slips.count
        poll_until(lambda: stamps[-1] > first_slip_at + 60 * period, TIMEOUT * 3,
                   '60 cycles of odom')
        end_stamp = stamps[-1]
        cycles = (end_stamp - first_slip_at) / period
        wanted = math.floor(cycles) - 1
        poll_until(lambda: slips.count - count_at >= wanted, 30.0,
                   f'{wanted} slip_factor messages')
        slip_count = slips.count - count_at
        executor.shutdown()
        reader.destroy_node()
        gaps = np.diff(np.array(stamps))
        lost = int(np.sum(np.round(gaps[gaps > 0.0105] / 0.01) - 1))
        print(f'{len(stamps)} odom, {lost} lost, worst reader lag {max(lags):.2f} s of sim '
              f'time; {slip_count} slip_factor in {cycles:.1f} cycles of sim time')
        # Kept up: never more than half the history behind (50 s of sim time).
        assert max(lags) < 50.0, f'the test reader itself fell {max(lags):.1f} s behind'
        assert lost == 0, f'{lost} odom lost by a reliable reader that kept up'
        assert slip_count >= wanted, (slip_count, cycles)
        for proc in (adaptation, gait, sim):
            assert_clean_exit(proc)
