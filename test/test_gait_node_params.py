"""
snake_gait in-process: parameter validation, trajectory content, ω changes, omega_cmd.

The node runs on sim time driven by a /clock publisher in the test, on its own
ROS_DOMAIN_ID with LOCALHOST discovery; every wait polls spin_once until a deadline.
"""

import math
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_harness import Harness
from rosgraph_msgs.msg import Clock
from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.nodes.gait_node import GaitNode
from snake_ros.nodes.qos import COMMAND_QOS, TRAJECTORY_QOS
from snake_ros.nodes.ros_common import time_msg, to_seconds
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

OMEGA_0 = math.radians(100.0)
SERPENOID = SerpenoidGait(RobotParams(), GaitParams())
A = SERPENOID.amplitude
OFFSETS = SERPENOID.joint_offsets


class GaitHarness(Harness):
    """The gait node, a /clock publisher and recorders of its three outputs."""

    def __init__(self, context, **overrides):
        params = [Parameter('use_sim_time', value=True)]
        params += [Parameter(name, value=value) for name, value in overrides.items()]
        super().__init__(context, GaitNode(context=context, parameter_overrides=params),
                         'gait_tester')
        self.gait = self.node
        self.cmd_pub = self.tester.create_publisher(Float64, 'gait/omega_cmd', COMMAND_QOS)
        self.trajectories, self.omegas, self.celerities = [], [], []
        self.tester.create_subscription(
            JointTrajectory, 'joint_trajectory', self.trajectories.append, TRAJECTORY_QOS)
        self.tester.create_subscription(
            Float64, 'gait/omega', lambda m: self.omegas.append(m.data), COMMAND_QOS)
        self.tester.create_subscription(
            Float64, 'gait/celerity', lambda m: self.celerities.append(m.data), COMMAND_QOS)
        self.sim_time = 0.0

    def gait_time(self):
        return self.gait.get_clock().now().nanoseconds * 1e-9

    def set_clock(self, seconds, timeout=10.0):
        """Publish /clock = seconds until the gait node's clock shows it."""
        self.sim_time = seconds
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.clock_pub.publish(Clock(clock=time_msg(seconds)))
            self.executor.spin_once(timeout_sec=0.01)
            if abs(self.gait_time() - seconds) < 1e-9:
                return
        raise AssertionError(f'gait clock never reached {seconds} s')

    def step_clock(self, until, step=0.01):
        """Tick /clock in ``step`` increments up to ``until`` (s)."""
        t = self.sim_time
        while t < until - 1e-12:
            t = round(t + step, 9)
            self.set_clock(t)
        # Let the timer and the recorders catch up with the last tick.
        self.run_until(lambda: False, timeout=0.05)


@pytest.fixture
def harness(context):
    h = GaitHarness(context)
    try:
        yield h
    finally:
        h.close()


def stamp(msg):
    return to_seconds(msg.header.stamp)


def arrays(msg):
    times = np.array([to_seconds(p.time_from_start) for p in msg.points])
    q = np.array([p.positions for p in msg.points])
    qd = np.array([p.velocities for p in msg.points])
    qdd = np.array([p.accelerations for p in msg.points])
    return times, q, qd, qdd


def phase_of(q, qd, omega):
    """φ of a serpenoid state: q_2 = A sin(φ + offset_2), q̇_2 = A ω cos(φ + offset_2)."""
    return math.atan2(q[0] / A, qd[0] / (A * omega)) - OFFSETS[0]


def wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------ parameters


@pytest.mark.parametrize('value', [math.nan, math.inf, 0.0, -1.0, math.radians(3000.0) * 1.01])
def test_invalid_omega_is_rejected_naming_parameter_value_and_range(harness, value):
    result = harness.gait.set_parameters([Parameter('omega', value=value)])[0]
    assert not result.successful
    assert 'omega' in result.reason
    assert ('nan' in result.reason or 'inf' in result.reason or repr(value) in result.reason
            or str(value) in result.reason)
    assert '52.3' in result.reason           # omega_max, the top of the allowed range
    assert harness.gait.get_parameter('omega').value == pytest.approx(OMEGA_0)


def test_valid_omega_is_accepted_and_read_back(harness):
    assert harness.gait.set_parameters([Parameter('omega', value=3.0)])[0].successful
    assert harness.gait.get_parameter('omega').value == 3.0
    upper = harness.gait.get_parameter('omega_max').value
    assert harness.gait.set_parameters([Parameter('omega', value=upper)])[0].successful


@pytest.mark.parametrize('name, value', [
    ('wave_number', 2.0), ('direction', -1), ('num_modules', 5),
    ('module_length', 0.2), ('omega_max', 10.0), ('publish_period', 0.01),
])
def test_gait_shape_and_geometry_are_read_only(harness, name, value):
    before = harness.gait.get_parameter(name).value
    result = harness.gait.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and name in result.reason
    assert harness.gait.get_parameter(name).value == before


@pytest.mark.parametrize('name, value, fragment', [
    ('horizon', 0.1, 'publish_period'), ('horizon', math.nan, 'horizon'),
    ('num_points', 1, 'num_points'), ('max_phase_step', 0.0, 'max_phase_step'),
    ('omega_ramp_time', -0.1, 'omega_ramp_time'),
])
def test_invalid_live_settings_are_rejected(harness, name, value, fragment):
    before = harness.gait.get_parameter(name).value
    result = harness.gait.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and fragment in result.reason
    assert harness.gait.get_parameter(name).value == before


def test_bad_initial_value_raises(context):
    with pytest.raises(ValueError, match='omega'):
        GaitNode(context=context, parameter_overrides=[Parameter('omega', value=0.0)])


# ------------------------------------------------------------------ trajectory


def test_trajectory_follows_eqs_16_to_18_over_the_horizon(harness):
    harness.set_clock(1.0)
    harness.step_clock(1.6)
    assert len(harness.trajectories) >= 4
    msg = harness.trajectories[-1]
    assert list(msg.joint_names) == [f'joint_{j}' for j in range(2, 11)]
    assert 1.0 < stamp(msg) <= harness.sim_time + 1e-9
    times, q, qd, qdd = arrays(msg)
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    assert times[-1] == pytest.approx(harness.gait.get_parameter('horizon').value)
    assert len(times) >= 11                                      # num_points
    # One phase explains every point: φ(τ) = φ_0 + ω τ at constant ω.
    phi = phase_of(q[0], qd[0], OMEGA_0) + OMEGA_0 * times
    q_e, qd_e, qdd_e = SERPENOID.joint_motion(phi, OMEGA_0)
    np.testing.assert_allclose(q, q_e, atol=1e-12)
    np.testing.assert_allclose(qd, qd_e, atol=1e-12)
    np.testing.assert_allclose(qdd, qdd_e, atol=1e-12)
    # Head-first: joint j lags joint j-1 by β (docs/model.md §4, direction +1).
    assert OFFSETS[1] - OFFSETS[0] == pytest.approx(-SERPENOID.beta)
    # Published every publish_period of sim time, and gait/omega, gait/celerity with it.
    stamps = [stamp(m) for m in harness.trajectories]
    assert np.allclose(np.diff(stamps[1:]), 0.1, atol=0.011)
    assert harness.omegas[-1] == pytest.approx(OMEGA_0)
    assert harness.celerities[-1] == pytest.approx(SERPENOID.celerity(OMEGA_0))


def test_consecutive_trajectories_agree(harness):
    harness.set_clock(2.0)
    harness.step_clock(2.5)
    first, second = harness.trajectories[-2], harness.trajectories[-1]
    lag = stamp(second) - stamp(first)
    times, q, qd, _ = arrays(first)
    phi = phase_of(q[0], qd[0], OMEGA_0) + OMEGA_0 * lag
    q2 = arrays(second)[1][0]
    np.testing.assert_allclose(q2, A * np.sin(phi + OFFSETS), atol=1e-9)


def test_points_stay_dense_in_phase_at_high_omega(context):
    h = GaitHarness(context, omega=math.radians(3000.0))
    try:
        h.set_clock(1.0)
        h.step_clock(1.2)
        times = arrays(h.trajectories[-1])[0]
        assert times[-1] == pytest.approx(h.gait.get_parameter('horizon').value)
        assert np.max(np.diff(times)) * math.radians(3000.0) <= 0.5 + 1e-9   # max_phase_step
    finally:
        h.close()


def test_omega_change_keeps_q_and_qd_continuous_and_ramps(harness):
    harness.set_clock(1.0)
    harness.step_clock(1.45)
    before = harness.trajectories[-1]
    count = len(harness.trajectories)
    assert harness.gait.set_parameters([Parameter('omega', value=5.0)])[0].successful
    assert harness.gait.get_parameter('omega').value == 5.0
    # The change is published at once, stamped at the time of the change.
    assert harness.run_until(lambda: len(harness.trajectories) > count)
    after = harness.trajectories[count]
    lag = stamp(after) - stamp(before)
    _, q_b, qd_b, _ = arrays(before)
    phi = phase_of(q_b[0], qd_b[0], OMEGA_0) + OMEGA_0 * lag
    times, q, qd, qdd = arrays(after)
    np.testing.assert_allclose(q[0], A * np.sin(phi + OFFSETS), atol=1e-9)
    np.testing.assert_allclose(qd[0], A * OMEGA_0 * np.cos(phi + OFFSETS), atol=1e-9)
    # The ramp starts omega_lead_time = 0.2 s after the command (until then the new
    # trajectory repeats the old one) and is a smoothstep of omega_ramp_time = 0.1 s.
    lead, ramp_time, delta = 0.2, 0.1, 5.0 - OMEGA_0
    u = np.clip(times - lead, 0.0, ramp_time)
    s = u / ramp_time
    phis = (phi + OMEGA_0 * np.minimum(times, lead) + OMEGA_0 * u
            + delta * ramp_time * (s ** 3 - s ** 4 / 2)
            + 5.0 * np.maximum(times - lead - ramp_time, 0.0))
    omegas = OMEGA_0 + delta * (3 * s ** 2 - 2 * s ** 3)
    omega_dots = np.where((times > lead) & (times < lead + ramp_time),
                          delta * 6 * s * (1 - s) / ramp_time, 0.0)
    q_e, qd_e, qdd_e = SERPENOID.joint_motion(phis, omegas, omega_dots)
    np.testing.assert_allclose(q, q_e, atol=1e-9)
    np.testing.assert_allclose(qd, qd_e, atol=1e-9)
    np.testing.assert_allclose(qdd, qdd_e, atol=1e-7)
    # before the lead the published motion is unchanged: a late switch sees no jump
    early = times <= lead
    assert early.sum() >= 2
    np.testing.assert_allclose(q[early], SERPENOID.joint_motion(phi + OMEGA_0 * times[early],
                                                                OMEGA_0)[0], atol=1e-9)
    # gait/omega and gait/celerity reach the new ω once the ramp is over.
    harness.step_clock(harness.sim_time + 0.5)
    assert harness.omegas[-1] == 5.0
    assert harness.celerities[-1] == pytest.approx(SERPENOID.celerity(5.0))
    # And the motion carries on from where the ramp left it.
    last = harness.trajectories[-1]
    _, q_l, qd_l, _ = arrays(last)
    phi_last = phase_of(q_l[0], qd_l[0], 5.0)
    lag = stamp(last) - stamp(after)
    expected = (phi + OMEGA_0 * (lead + ramp_time) + delta * ramp_time / 2
                + 5.0 * (lag - lead - ramp_time))
    assert wrap(phi_last - expected) == pytest.approx(0.0, abs=1e-9)


def test_omega_cmd_sets_the_parameter_and_bad_commands_are_ignored(harness):
    harness.set_clock(1.0)
    harness.cmd_pub.publish(Float64(data=3.0))
    assert harness.run_until(lambda: harness.gait.get_parameter('omega').value == 3.0)
    for bad in (math.nan, -1.0, 0.0, 1000.0, math.inf):
        harness.cmd_pub.publish(Float64(data=bad))
    assert harness.run_until(lambda: harness.gait.rejected_commands == 5)
    assert harness.gait.get_parameter('omega').value == 3.0
    harness.step_clock(1.5)
    assert harness.omegas[-1] == 3.0


def test_clock_going_back_keeps_the_phase(harness):
    harness.set_clock(3.0)
    harness.step_clock(3.3)
    before = harness.trajectories[-1]
    count = len(harness.trajectories)
    harness.set_clock(0.5)       # a restarted simulator
    harness.step_clock(0.75)
    assert harness.run_until(lambda: any(
        stamp(m) < 1.0 for m in harness.trajectories[count:]))
    after = next(m for m in harness.trajectories[count:] if stamp(m) < 1.0)
    _, q_b, qd_b, _ = arrays(before)
    _, q_a, qd_a, _ = arrays(after)
    # The phase went on from where it was (no jump back to ω·t).
    advance = wrap(phase_of(q_a[0], qd_a[0], OMEGA_0) - phase_of(q_b[0], qd_b[0], OMEGA_0))
    # A phase recomputed as ω·t would have moved by wrap(ω·(0.5 - 3.3)) = ω·0.80.
    assert 0.0 <= advance <= OMEGA_0 * 0.4


def test_omega_below_omega_min_is_refused_by_parameter_and_command_alike(harness):
    """One bound for the parameter and gait/omega_cmd: [omega_min, omega_max]."""
    omega_min = harness.gait.get_parameter('omega_min').value
    assert omega_min == pytest.approx(0.01)
    harness.set_clock(1.0)
    for value in (1e-9, 0.5 * omega_min):
        result = harness.gait.set_parameters([Parameter('omega', value=value)])[0]
        assert not result.successful and 'omega' in result.reason
        assert '0.01' in result.reason, result.reason
    before = harness.gait.rejected_commands
    harness.cmd_pub.publish(Float64(data=1e-9))
    assert harness.run_until(lambda: harness.gait.rejected_commands == before + 1)
    assert harness.gait.get_parameter('omega').value == pytest.approx(OMEGA_0)
    harness.cmd_pub.publish(Float64(data=omega_min))          # the bound itself is allowed
    assert harness.run_until(lambda: harness.gait.get_parameter('omega').value == omega_min)


def test_omega_min_at_start_up_bounds_omega(context):
    with pytest.raises(ValueError, match=r'omega=0\.005 is out of range; allowed \[0\.01'):
        GaitNode(context=context, parameter_overrides=[Parameter('omega', value=0.005)])
    with pytest.raises(ValueError, match='omega_min'):
        GaitNode(context=context, parameter_overrides=[Parameter('omega_min', value=0.0)])


# ------------------------------------------------------------------ winding angle


def test_winding_angle_change_ramps_the_amplitude_with_q_and_qd_continuous(harness):
    windings = []
    harness.tester.create_subscription(Float64, 'gait/winding_angle',
                                       lambda m: windings.append(m.data), COMMAND_QOS)
    harness.set_clock(1.0)
    harness.step_clock(1.45)
    before = harness.trajectories[-1]
    count = len(harness.trajectories)
    alpha_0, alpha_1 = GaitParams().winding_angle, math.radians(10.0)
    assert harness.gait.set_parameters([Parameter('winding_angle', value=alpha_1)])[0] \
        .successful
    assert harness.run_until(lambda: len(harness.trajectories) > count)
    after = harness.trajectories[count]
    lag = stamp(after) - stamp(before)
    _, q_b, qd_b, _ = arrays(before)
    phi = phase_of(q_b[0], qd_b[0], OMEGA_0) + OMEGA_0 * lag
    times, q, qd, qdd = arrays(after)
    # The ramp (smootherstep over amplitude_ramp_time) starts omega_lead_time after the
    # command.
    lead = harness.gait.get_parameter('omega_lead_time').value
    ramp = harness.gait.get_parameter('amplitude_ramp_time').value
    s = np.clip((times - lead) / ramp, 0.0, 1.0)
    inside = (times > lead) & (times < lead + ramp)
    delta = alpha_1 - alpha_0
    alpha = alpha_0 + delta * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    alpha_dot = delta * 30 * s ** 2 * (1 - s) ** 2 / ramp
    alpha_ddot = delta * 60 * s * (1 - s) * (1 - 2 * s) / ramp ** 2
    # written out from Eqs. 16-18 with a time-varying amplitude A(t) = 2 α(t) sin(β/2)
    gain = 2.0 * math.sin(SERPENOID.beta / 2.0)
    arg = (phi + OMEGA_0 * times)[:, None] + OFFSETS
    a, a_d, a_dd = (gain * x[:, None] for x in (alpha, alpha_dot, alpha_ddot))
    np.testing.assert_allclose(q, a * np.sin(arg), atol=1e-9)
    np.testing.assert_allclose(qd, a * OMEGA_0 * np.cos(arg) + a_d * np.sin(arg), atol=1e-9)
    np.testing.assert_allclose(qdd, (a_dd - a * OMEGA_0 ** 2) * np.sin(arg)
                               + 2 * a_d * OMEGA_0 * np.cos(arg), atol=1e-7)
    # There are points through the ramp, so the simulator's quintic follows it: the
    # seams between points, sampled as the simulator does, stay within 1e-7 rad.
    from snake_ros.model.trajectory import TrajectoryPoints
    assert np.sum(inside) >= 8
    dense = np.linspace(0.0, times[-1], 3001)
    traj = TrajectoryPoints(times, q, qd, qdd)
    q_s = traj_positions(traj, dense)
    s_d = np.clip((dense - lead) / ramp, 0.0, 1.0)
    a_s = gain * (alpha_0 + delta * (10 * s_d ** 3 - 15 * s_d ** 4 + 6 * s_d ** 5))
    exact = a_s[:, None] * np.sin((phi + OMEGA_0 * dense)[:, None] + OFFSETS)
    assert np.max(np.abs(q_s - exact)) < 1e-7
    assert harness.gait.get_parameter('winding_angle').value == alpha_1
    harness.step_clock(harness.sim_time + 1.0)
    assert windings[-1] == pytest.approx(alpha_1, abs=1e-12)


def traj_positions(traj, times):
    """Quintic Hermite positions between the points, as joint_trajectory_controller."""
    out = np.empty((len(times), traj.positions.shape[1]))
    index = np.clip(np.searchsorted(traj.times, times, side='right') - 1, 0,
                    len(traj.times) - 2)
    for k, (i, t) in enumerate(zip(index, times)):
        h = traj.times[i + 1] - traj.times[i]
        u = (t - traj.times[i]) / h
        p0, v0, a0 = traj.positions[i], traj.velocities[i] * h, traj.accelerations[i] * h * h
        p1, v1, a1 = (traj.positions[i + 1], traj.velocities[i + 1] * h,
                      traj.accelerations[i + 1] * h * h)
        h0 = 1 - 10 * u ** 3 + 15 * u ** 4 - 6 * u ** 5
        h1 = u - 6 * u ** 3 + 8 * u ** 4 - 3 * u ** 5
        h2 = 0.5 * u ** 2 - 1.5 * u ** 3 + 1.5 * u ** 4 - 0.5 * u ** 5
        h3 = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
        h4 = -4 * u ** 3 + 7 * u ** 4 - 3 * u ** 5
        h5 = 0.5 * u ** 3 - u ** 4 + 0.5 * u ** 5
        out[k] = h0 * p0 + h1 * v0 + h2 * a0 + h3 * p1 + h4 * v1 + h5 * a1
    return out


def test_winding_angle_cmd_and_refusals(harness):
    harness.set_clock(1.0)
    pub = harness.tester.create_publisher(Float64, 'gait/winding_angle_cmd', COMMAND_QOS)
    pub.publish(Float64(data=0.2))
    assert harness.run_until(lambda: harness.gait.get_parameter('winding_angle').value == 0.2)
    for bad in (math.nan, -0.1, 0.0, math.pi / 2, 2.0, math.inf):
        result = harness.gait.set_parameters([Parameter('winding_angle', value=bad)])[0]
        assert not result.successful and 'winding_angle' in result.reason
        pub.publish(Float64(data=bad))
    # At omega_max = 3000 deg/s a large angle needs joint speeds above the simulator's limit.
    assert harness.gait.set_parameters([Parameter('omega', value=math.radians(3000.0))])[0] \
        .successful
    result = harness.gait.set_parameters([Parameter('winding_angle', value=1.55)])[0]
    assert not result.successful and 'joint velocity' in result.reason
    rejected = harness.gait.rejected_commands
    pub.publish(Float64(data=1.55))
    assert harness.run_until(lambda: harness.gait.rejected_commands > rejected)
    harness.step_clock(harness.sim_time + 0.3)
    assert harness.gait.get_parameter('winding_angle').value == 0.2
