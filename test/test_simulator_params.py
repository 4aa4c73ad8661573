"""
snake_simulator in-process: parameter callbacks, trajectory intake, services, pacing.

The node is built in this process on its own ROS_DOMAIN_ID with LOCALHOST discovery.
Its wall timer is stopped; the tests call set_parameters (which runs the same
callbacks as a SetParameters request) and drive the physics one tick at a time.
"""

import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.nodes.qos import CLOCK_SUBSCRIBER_QOS
from snake_ros.nodes.ros_common import duration_msg, time_msg, to_seconds
from snake_ros.nodes.simulator_node import SimulatorNode
from std_srvs.srv import Empty
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

pytestmark = pytest.mark.ros

ROBOT = RobotParams()
NAMES = ROBOT.joint_names


def set_one(node, name, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


def value(node, name):
    return node.get_parameter(name).value


def timer_period_ns(node):
    """Wall period (ns) of the node's physics timer (the one that calls the pacer's tick)."""
    (timer,) = [t for t in node.timers if t.callback == node.pacer.tick]
    return timer.timer_period_ns


def call(client_node, executor, service, timeout=20.0):
    """Call the std_srvs/Empty ``service`` from ``client_node``, spinning ``executor``."""
    client = client_node.create_client(Empty, service)
    try:
        assert client.wait_for_service(timeout_sec=timeout), service
        future = client.call_async(Empty.Request())
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), service
        return future.result()
    finally:
        client_node.destroy_client(client)


# ---------------------------------------------------------------- parameters


def test_declares_spec_parameters_with_descriptors(make_node):
    node = make_node()
    expected = {
        'num_modules': 10, 'module_mass': 0.5, 'module_length': 0.1, 'contact_offset': 0.05,
        'module_inertia': 0.5 * 0.1 ** 2 / 3, 'gravity': 9.81, 'mu_s': 0.6, 'mu_k': 0.48,
        'friction_velocity_eps': 1e-3, 'dt': 1e-3, 'publish_rate': 100.0,
        'real_time_factor': 1.0, 'publish_clock': True, 'joint_limit': math.pi / 2,
        'trajectory_wait': 1.0, 'initial_x': 0.0, 'initial_y': 0.0, 'initial_yaw': math.pi,
    }
    for name, default in expected.items():
        assert value(node, name) == pytest.approx(default), name
        descriptor = node.describe_parameter(name)
        assert descriptor.description, name
    for name in ('num_modules', 'module_mass', 'module_length', 'contact_offset',
                 'module_inertia', 'gravity', 'dt', 'publish_rate'):
        assert node.describe_parameter(name).read_only, name
    for name in ('mu_s', 'mu_k', 'friction_velocity_eps', 'real_time_factor'):
        assert not node.describe_parameter(name).read_only, name
        assert node.describe_parameter(name).floating_point_range, name
    assert '[m]' in node.describe_parameter('friction_zones.x_bounds').description
    for name in ('friction_zones.x_bounds', 'friction_zones.mu_s', 'friction_zones.mu_k'):
        assert not value(node, name)        # empty by default (uniform friction)
    assert node.simulation.zones.is_uniform


def test_live_mu_changes_the_model(make_node):
    node = make_node()
    assert set_one(node, 'mu_k', 0.16).successful
    assert set_one(node, 'mu_s', 0.2).successful
    assert node.simulation.robot.mu_s == 0.2 and node.simulation.robot.mu_k == 0.16
    assert set_one(node, 'friction_velocity_eps', 2e-3).successful
    assert node.simulation.robot.friction_velocity_eps == 2e-3
    # Both at once (set_parameters_atomically), lowering mu_s below the old mu_k.
    node2 = make_node()
    result = node2.set_parameters_atomically([Parameter('mu_s', value=0.3),
                                              Parameter('mu_k', value=0.24)])
    assert result.successful, result.reason
    assert (node2.simulation.robot.mu_s, node2.simulation.robot.mu_k) == (0.3, 0.24)


@pytest.mark.parametrize('name, bad, words', [
    ('mu_k', 0.7, 'mu_k'),                    # mu_k > mu_s
    ('mu_s', 11.0, 'mu_s'),                   # above the largest mu the model takes
    ('friction_velocity_eps', 1e-20, 'friction_velocity_eps'),   # made a step singular
    ('friction_velocity_eps', 1e-300, 'friction_velocity_eps'),
    ('max_joint_velocity', 0.0, 'max_joint_velocity'),
    ('visualization_rate', 150.0, 'publish rate'),             # above publish_rate
    ('visualization_rate', 30.0, 'divided by a whole number'),  # not in effect as such
    ('mu_s', -0.1, 'mu_s'),
    ('mu_s', math.nan, 'mu_s'),
    ('mu_k', math.inf, 'mu_k'),
    ('friction_velocity_eps', 0.0, 'friction_velocity_eps'),
    ('real_time_factor', -1.0, 'real_time_factor'),
    ('joint_limit', 10.0, 'joint_limit'),
])
def test_invalid_set_is_refused_with_a_reason_and_old_value_stays(make_node, name, bad, words):
    node = make_node()
    before = value(node, name)
    robot_before = node.simulation.robot
    result = set_one(node, name, bad)
    assert not result.successful
    assert words in result.reason
    assert value(node, name) == before
    assert node.simulation.robot == robot_before


def test_geometry_is_read_only(make_node):
    node = make_node()
    for name, new in (('module_length', 0.2), ('num_modules', 5), ('dt', 2e-3)):
        result = set_one(node, name, new)
        assert not result.successful and 'read-only' in result.reason
    assert node.simulation.robot.module_length == 0.1


def test_default_inertia_follows_mass_and_length(make_node):
    node = make_node(module_mass=0.3, module_length=0.2, contact_offset=0.1)
    assert value(node, 'module_inertia') == pytest.approx(0.3 * 0.2 ** 2 / 3)
    assert node.simulation.robot.module_inertia == pytest.approx(0.3 * 0.2 ** 2 / 3)
    explicit = make_node(module_inertia=2e-3)
    assert explicit.simulation.robot.module_inertia == 2e-3


def test_bad_parameter_file_values_fail_at_start(context):
    with pytest.raises(ValueError, match='mu_k'):
        SimulatorNode(context=context, parameter_overrides=[
            Parameter('mu_s', value=0.3), Parameter('mu_k', value=0.5)])


def test_friction_zones_live_and_validated(make_node):
    node = make_node()
    zones = [Parameter('friction_zones.x_bounds', value=[-1.0, 1.0]),
             Parameter('friction_zones.mu_s', value=[0.8, 0.3, 0.9]),
             Parameter('friction_zones.mu_k', value=[0.64, 0.24, 0.72])]
    assert node.set_parameters_atomically(zones).successful
    assert node.simulation.zones.x_bounds == (-1.0, 1.0)
    assert node.simulation.zones.lookup(0.0) == (0.3, 0.24)

    bad_sets = [
        ([Parameter('friction_zones.x_bounds', value=[1.0, -1.0])], 'strictly increasing'),
        ([Parameter('friction_zones.mu_s', value=[0.8, 0.3])], 'one more'),
        ([Parameter('friction_zones.mu_k', value=[0.64, 0.5, 0.72])], 'friction_zones.mu_k[1]'),
        ([Parameter('friction_zones.mu_s', value=['a', 'b', 'c'])], 'array of numbers'),
        ([Parameter('friction_zones.x_bounds', value=[math.nan, 1.0])], 'x_bounds[0]'),
        ([Parameter('friction_zones.x_bounds')], 'cannot be unset'),
    ]
    for parameters, words in bad_sets:
        result = node.set_parameters_atomically(parameters)
        assert not result.successful, parameters
        assert words in result.reason, (words, result.reason)
        assert node.simulation.zones.lookup(0.0) == (0.3, 0.24)

    # Integer arrays (as `ros2 param set ... "[0, 1]"` sends) are taken as numbers.
    assert node.set_parameters_atomically([
        Parameter('friction_zones.x_bounds', value=[0]),
        Parameter('friction_zones.mu_s', value=[1, 0]),
        Parameter('friction_zones.mu_k', value=[1, 0])]).successful
    assert node.simulation.zones.lookup(0.5) == (0.0, 0.0)
    # Back to uniform with empty arrays, whatever type the client gives [].
    assert node.set_parameters_atomically([
        Parameter('friction_zones.x_bounds', value=[]),
        Parameter('friction_zones.mu_s', Parameter.Type.DOUBLE_ARRAY, []),
        Parameter('friction_zones.mu_k', Parameter.Type.BOOL_ARRAY, [])]).successful
    assert node.simulation.zones.is_uniform


def test_real_time_factor_sets_the_timer_period(make_node):
    node = make_node(stop_timer=False)
    assert timer_period_ns(node) == 10_000_000          # 10 ms at RTF 1
    assert set_one(node, 'real_time_factor', 4.0).successful
    assert timer_period_ns(node) == 2_500_000
    assert set_one(node, 'real_time_factor', 0.0).successful
    assert timer_period_ns(node) == 0                   # back to back


# ---------------------------------------------------------------- trajectories


def gait_message(start=0.0, horizon=1.0, step=0.05, stamp=0.0):
    serpenoid = SerpenoidGait(ROBOT, GaitParams())
    omega = math.radians(100.0)
    times = np.arange(0.0, horizon + 1e-9, step)
    q, qd, qdd = serpenoid.joint_motion(omega * (start + times), omega)
    msg = JointTrajectory(joint_names=list(NAMES))
    msg.header.stamp = time_msg(stamp)
    for i, t in enumerate(times):
        msg.points.append(JointTrajectoryPoint(
            positions=q[i].tolist(), velocities=qd[i].tolist(), accelerations=qdd[i].tolist(),
            time_from_start=duration_msg(t)))
    return msg, serpenoid, omega


def bad_messages():
    good, _, _ = gait_message()
    out = []

    def copy():
        msg, _, _ = gait_message()
        return msg
    m = copy()
    m.joint_names = list(reversed(NAMES))[:-1] + ['joint_99']
    out.append(m)
    m = copy()
    m.points[3].positions = list(m.points[3].positions)[:-1]
    out.append(m)
    m = copy()
    m.points[2].velocities = [math.nan] * len(NAMES)
    out.append(m)
    m = copy()
    m.points[1].accelerations = [math.inf] * len(NAMES)
    out.append(m)
    m = copy()
    m.points[4].time_from_start = m.points[3].time_from_start
    out.append(m)
    out.append(JointTrajectory())
    m = copy()
    m.points[5].positions = [1e6] * len(NAMES)
    out.append(m)
    return good, out


def test_bad_trajectories_are_rejected_whole_and_counted(make_node):
    node = make_node()
    good, bad = bad_messages()
    node.receive_trajectory(good)
    assert node.accepted_trajectories == 1
    in_force = node.pacer.trajectory
    for count, msg in enumerate(bad, start=1):
        node.receive_trajectory(msg)
        assert node.rejected_trajectories == count
        assert node.pacer.trajectory is in_force
    for _ in range(10):
        node.pacer.step_period()
    assert np.all(np.isfinite(node.simulation.pose))
    assert node.simulation.unconverged_steps == 0


def test_plays_the_trajectory_and_stamp_zero_means_now(make_node):
    node = make_node()
    for _ in range(20):
        node.pacer.step_period()                       # t = 0.2 s, joints held straight
    np.testing.assert_array_equal(node.simulation.q, 0.0)
    received = node.simulation.t
    msg, serpenoid, omega = gait_message(start=0.0, stamp=0.0)
    node.receive_trajectory(msg)
    assert node.pacer.trajectory.start_time == pytest.approx(received)
    for _ in range(30):
        node.pacer.step_period()
    elapsed = node.simulation.t - received
    expected, _, _ = serpenoid.joint_motion(omega * elapsed, omega)
    np.testing.assert_allclose(node.simulation.q, expected, atol=1e-6)
    # An old message (ends before now) is refused like JTC refuses it.
    stale, _, _ = gait_message(stamp=0.1, horizon=0.2)
    node.receive_trajectory(stale)
    assert node.rejected_trajectories == 1


def test_holds_at_rest_when_the_trajectory_runs_out(make_node):
    node = make_node()
    msg, _, _ = gait_message(horizon=0.2)
    node.receive_trajectory(msg)
    for _ in range(40):
        node.pacer.step_period()
    q_end = np.array(msg.points[-1].positions)
    np.testing.assert_allclose(node.simulation.q, q_end, atol=1e-12)
    np.testing.assert_array_equal(node.simulation.qd, 0.0)


def test_waits_for_a_new_trajectory_then_holds(make_node):
    node = make_node(real_time_factor=0.0, trajectory_wait=0.3)
    msg, _, _ = gait_message(horizon=0.25)
    node.receive_trajectory(msg)
    end = node.pacer.trajectory.end_time
    started = time.monotonic()
    deadline = started + 20.0
    while time.monotonic() < deadline and node.pacer.wait_started is None:
        node.pacer.tick()
    assert node.pacer.wait_started is not None
    assert node.simulation.t <= end + 1e-9               # stopped before running out
    waited_at = node.simulation.t
    # A new trajectory ends the wait at once.
    # (3 s: more than one 2 ms tick can simulate, even at a few hundred times real time)
    msg2, _, _ = gait_message(start=waited_at, horizon=3.0, stamp=0.0)
    node.receive_trajectory(msg2)
    node.pacer.tick()
    assert node.pacer.wait_started is None and node.simulation.t > waited_at
    # With no new one, it waits about trajectory_wait of wall time, then holds and goes on.
    end2 = node.pacer.trajectory.end_time
    while time.monotonic() < deadline and node.pacer.wait_started is None:
        node.pacer.tick()
    wait_began = node.pacer.wait_started
    assert wait_began is not None and node.simulation.t <= end2 + 1e-9
    while time.monotonic() < deadline and node.simulation.t <= end2 + 0.1:
        node.pacer.tick()
    assert node.simulation.t > end2 + 0.1
    assert time.monotonic() - wait_began >= 0.3           # it did wait trajectory_wait
    assert node.pacer.waited_out is node.pacer.trajectory
    np.testing.assert_array_equal(node.simulation.qd, 0.0)


# ---------------------------------------------------------------- services and clock


def test_reset_returns_the_head_to_its_start_pose_and_keeps_time(make_node):
    node = make_node(real_time_factor=0.0)
    start_pose = node.simulation.pose
    np.testing.assert_allclose(start_pose, [0.0, 0.0, 0.0])   # initial_yaw pi = theta_1 0
    msg, _, _ = gait_message(horizon=3.0)
    node.receive_trajectory(msg)
    for _ in range(200):
        node.pacer.step_period()
    assert np.linalg.norm(node.simulation.pose[:2]) > 0.1
    t_before = node.simulation.t
    node.reset_robot()
    np.testing.assert_allclose(node.simulation.pose, start_pose)
    np.testing.assert_array_equal(node.simulation.eta, 0.0)
    assert node.simulation.t == t_before
    # The joints stay on the commanded motion.
    q_cmd, _, _ = node.pacer.trajectory.sample(t_before)
    np.testing.assert_allclose(node.simulation.q, q_cmd)


def test_initial_pose_parameters(make_node):
    node = make_node(initial_x=1.0, initial_y=-2.0, initial_yaw=0.0)
    np.testing.assert_allclose(node.simulation.pose, [1.0, -2.0, -math.pi])


def test_pause_keeps_clock_ticking_without_moving_time(make_node, context):
    node = make_node(stop_timer=False, real_time_factor=0.0)
    probe = rclpy.create_node('clock_probe', context=context)
    clocks = []
    probe.create_subscription(Clock, '/clock', lambda m: clocks.append(to_seconds(m.clock)),
                              CLOCK_SUBSCRIBER_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and node.simulation.t < 0.5:
            executor.spin_once(timeout_sec=0.05)
        assert node.simulation.t >= 0.5
        call(probe, executor, 'pause_physics')
        assert node.paused and timer_period_ns(node) == 10_000_000
        paused_at = node.simulation.t
        clocks.clear()
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and len(clocks) < 5:
            executor.spin_once(timeout_sec=0.05)
        assert len(clocks) >= 5                       # /clock still published ...
        assert node.simulation.t == paused_at         # ... and the robot does not move
        assert clocks[-1] == pytest.approx(paused_at, abs=1e-6)
        call(probe, executor, 'unpause_physics')
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and node.simulation.t < paused_at + 0.2:
            executor.spin_once(timeout_sec=0.05)
        assert node.simulation.t >= paused_at + 0.2
    finally:
        executor.shutdown()
        probe.destroy_node()
