"""
snake_adaptation in-process: slip factor per cycle from synthetic odometry, commands.

The test plays the simulator and the gait: it publishes /clock, odom (a forward speed
with a known cycle mean), gait/omega and gait/celerity, on its own ROS_DOMAIN_ID with
LOCALHOST discovery, and polls spin_once until a deadline.
"""

import math

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.parameter import Parameter
from ros_harness import Harness
from rosgraph_msgs.msg import Clock
from snake_ros.nodes.adaptation_node import AdaptationNode
from snake_ros.nodes.qos import COMMAND_QOS, STATE_QOS
from snake_ros.nodes.ros_common import time_msg
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

OMEGA = 2.0 * math.pi        # rad/s: one cycle per second of sim time
CELERITY = 0.26              # m/s
MEAN_SPEED = 0.25            # m/s, cycle mean of the synthetic forward speed
SLIP = (CELERITY - MEAN_SPEED) / CELERITY * 100.0   # Eq. 21: 3.846 %


class AdaptationHarness(Harness):
    """The adaptation node, fed /clock, odom, gait/omega and gait/celerity by the test."""

    def __init__(self, context, **overrides):
        params = [Parameter('use_sim_time', value=True)]
        params += [Parameter(name, value=value) for name, value in overrides.items()]
        super().__init__(context, AdaptationNode(context=context, parameter_overrides=params),
                         'adaptation_tester', spin_step=0.005)
        self.odom_pub = self.tester.create_publisher(Odometry, 'odom', STATE_QOS)
        self.omega_pub = self.tester.create_publisher(Float64, 'gait/omega', COMMAND_QOS)
        self.celerity_pub = self.tester.create_publisher(Float64, 'gait/celerity', COMMAND_QOS)
        self.slips, self.commands = [], []
        self.tester.create_subscription(
            Float64, 'slip_factor', lambda m: self.slips.append(m.data), COMMAND_QOS)
        self.tester.create_subscription(
            Float64, 'gait/omega_cmd', lambda m: self.commands.append(m.data), COMMAND_QOS)
        self.t = 0.0
        self.omega = OMEGA
        self.celerity = CELERITY
        self.speed_offset = 0.0
        assert self.run_until(lambda: self.odom_pub.get_subscription_count() > 0
                              and self.omega_pub.get_subscription_count() > 0)

    def play(self, seconds, gait=True, dt=0.01):
        """``seconds`` of sim time at 100 Hz; the gait topics at 10 Hz when ``gait``."""
        steps = int(round(seconds / dt))
        for _ in range(steps):
            self.t = round(self.t + dt, 9)
            stamp = time_msg(self.t)
            self.clock_pub.publish(Clock(clock=stamp))
            if gait and int(round(self.t / dt)) % 10 == 0:
                self.omega_pub.publish(Float64(data=self.omega))
                self.celerity_pub.publish(Float64(data=self.celerity))
            odom = Odometry()
            odom.header.stamp = stamp
            # Forward speed oscillating at twice the gait frequency, as the snake's does.
            odom.twist.twist.linear.x = (MEAN_SPEED + self.speed_offset
                                         + 0.05 * math.sin(2.0 * self.omega * self.t))
            self.odom_pub.publish(odom)
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.0)
        # Everything published has been taken: the node's clock shows the last tick.
        assert self.run_until(
            lambda: abs(self.node.get_clock().now().nanoseconds * 1e-9 - self.t) < 1e-9)
        self.run_until(lambda: False, timeout=0.05)


@pytest.fixture
def harness(context):
    h = AdaptationHarness(context)
    try:
        yield h
    finally:
        h.close()


def test_slip_factor_once_per_cycle_and_no_command_when_disabled(harness):
    harness.play(4.55)
    # The gait is first seen at t = 0.1 s; cycles of 1 s end at 1.1, 2.1, 3.1, 4.1 s.
    assert harness.node.cycles == 4
    assert harness.run_until(lambda: len(harness.slips) == 4)
    assert harness.slips == pytest.approx([SLIP] * 4, abs=1e-3)
    assert harness.commands == []


def test_a_change_of_omega_starts_a_new_cycle(harness):
    harness.play(1.55)
    assert harness.node.cycles == 1
    harness.omega = 4.0 * math.pi      # T = 0.5 s from the next gait/omega, at t = 1.6 s
    harness.play(1.0)
    # The partial cycle at the old ω is dropped: one cycle ends at 2.1 s, none at 2.6 s.
    assert harness.node.cycles == 2
    assert harness.run_until(lambda: len(harness.slips) == 2)
    assert harness.slips[-1] == pytest.approx(SLIP, abs=1e-3)


def test_no_cycles_without_the_gait(harness):
    # (The default gait_timeout is 5 s, for real_time_factor 0; the mechanism is the same.)
    assert harness.node.set_parameters([Parameter('gait_timeout', value=0.5)])[0].successful
    harness.play(1.5)
    cycles = harness.node.cycles
    # The gait dies at 1.5 s: with gait_timeout = 0.5 s the cycle that would end at
    # 2.1 s is dropped, and none is counted while it is away.
    harness.play(3.0, gait=False)
    assert harness.node.cycles == cycles
    harness.play(1.6)                   # back at 4.6 s: one cycle, ending at 5.6 s
    assert harness.node.cycles == cycles + 1


def test_enabled_commands_omega_start_then_ramps(harness):
    omega_start = harness.node.get_parameter('omega_start').value
    assert harness.node.set_parameters([Parameter('enabled', value=True)])[0].successful
    assert harness.run_until(lambda: harness.commands == [pytest.approx(omega_start)])
    harness.omega = omega_start
    harness.celerity = omega_start / (2 * math.pi)     # k = 2π 1/m
    period = 2 * math.pi / omega_start                 # 18 s
    # ramp_and_hold: a settle cycle, then the plateau cycle, then one step up (20°/s).
    harness.play(2.0 * period + 0.5)
    assert harness.node.cycles == 2
    assert harness.run_until(lambda: len(harness.commands) >= 3)
    assert harness.commands[-1] == pytest.approx(omega_start + math.radians(20.0))
    # Disabled again: measuring goes on, commanding stops.
    assert harness.node.set_parameters([Parameter('enabled', value=False)])[0].successful
    count = len(harness.commands)
    harness.play(period)
    assert len(harness.commands) == count
    assert len(harness.slips) == 3


@pytest.mark.parametrize('name, value, fragment', [
    ('omega_start', math.radians(4000.0), 'omega_start'),
    ('omega_start', math.radians(10.0), 'omega_start'),     # below omega_min
    ('omega_min', 0.0, 'omega_min'),
    ('omega_max', math.nan, 'omega_max'),
    ('strategy', 'bogus', 'bogus'),
    ('gait_timeout', 0.0, 'gait_timeout'),
])
def test_invalid_settings_are_rejected_and_old_value_kept(harness, name, value, fragment):
    before = harness.node.get_parameter(name).value
    result = harness.node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert fragment in result.reason
    assert harness.node.get_parameter(name).value == before


def test_strategy_can_be_switched_live(harness):
    for name in ('ground_adaptive', 'fixed', 'ramp_and_hold'):
        assert harness.node.set_parameters([Parameter('strategy', value=name)])[0].successful
        assert harness.node.get_parameter('strategy').value == name


def test_slip_after_a_drop_of_omega_uses_the_odom_timeline(harness):
    """
    At real_time_factor 0 odom stamped before a change of ω can arrive after the new gait/omega.

    Those samples belong to the old ω (and its celerity): the first cycle at the new ω must not
    contain them (it came out at -43 % to -52 %).
    """
    harness.play(2.55)
    assert harness.node.cycles == 2
    # The gait halves ω (and c); the robot's speed halves with it from t_change on.
    start = harness.t
    t_change = round(start + 0.5, 9)
    harness.omega, harness.celerity = OMEGA / 2.0, CELERITY / 2.0
    harness.clock_pub.publish(Clock(clock=time_msg(t_change)))
    assert harness.run_until(
        lambda: abs(harness.node.get_clock().now().nanoseconds * 1e-9 - t_change) < 1e-9)
    harness.omega_pub.publish(Float64(data=harness.omega))
    harness.celerity_pub.publish(Float64(data=harness.celerity))
    assert harness.run_until(lambda: harness.node.gait_omega == harness.omega)
    # Now the late odom of (start, t_change], at the old ω and speed.
    t = start
    while t < t_change - 1e-9:
        t = round(t + 0.01, 9)
        odom = Odometry()
        odom.header.stamp = time_msg(t)
        odom.twist.twist.linear.x = MEAN_SPEED + 0.05 * math.sin(2.0 * OMEGA * t)
        harness.odom_pub.publish(odom)
        harness.executor.spin_once(timeout_sec=0.0)
    harness.t = t_change
    harness.speed_offset = -MEAN_SPEED / 2.0
    cycles = harness.node.cycles
    harness.play(2.0 * 2.0 + 0.3)        # T = 2 s at the new ω: two whole cycles
    assert harness.node.cycles >= cycles + 2
    assert harness.run_until(lambda: len(harness.slips) == harness.node.cycles)
    assert harness.slips[cycles:] == pytest.approx([SLIP] * (harness.node.cycles - cycles),
                                                   abs=0.05)


class FastestHarness(AdaptationHarness):
    """The harness as the gait of fastest_gait: follows omega_cmd, publishes com and α_o."""

    def __init__(self, context, com_growth):
        super().__init__(context)
        self.com_growth = com_growth     # 1/s: relative growth of the CoM speed with time
        self.com_pub = self.tester.create_publisher(PointStamped, 'com', STATE_QOS)
        self.winding_pub = self.tester.create_publisher(Float64, 'gait/winding_angle',
                                                        COMMAND_QOS)
        self.windings = []
        self.tester.create_subscription(
            Float64, 'gait/winding_angle_cmd', lambda m: self.windings.append(m.data),
            COMMAND_QOS)
        self.x = 0.0
        self.samples = []                # (t, x, y) of the com published

    def com_speed(self, t):
        return self.mean() * (1.0 + self.com_growth * t)

    def mean(self):
        return self.celerity * (1.0 - SLIP / 100.0)

    def follow(self, seconds, dt=0.01):
        """Play ``seconds``, taking each ω command at once (c = ω / 2π, slip SLIP)."""
        for _ in range(int(round(seconds / 0.1))):
            if self.commands and self.commands[-1] != self.omega:
                self.omega = self.commands[-1]
                self.celerity = self.omega / (2.0 * math.pi)
                self.speed_offset = self.mean() - MEAN_SPEED
            t = self.t
            for _ in range(10):     # the com of the next 0.1 s, then its clock and odom
                self.x += self.com_speed(t) * dt
                t = round(t + dt, 9)
                y = 0.01 * math.sin(self.omega * t)
                self.samples.append((t, self.x, y))
                com = PointStamped()
                com.header.stamp = time_msg(t)
                com.point.x, com.point.y = self.x, y
                self.com_pub.publish(com)
            self.play(0.1)
            self.winding_pub.publish(Float64(data=math.radians(30.0)))


@pytest.mark.parametrize('growth, searches', [(0.0, True), (0.5, False)])
def test_fastest_gait_gets_the_com_speed_and_sends_the_winding_angle(context, growth,
                                                                     searches):
    # CoM speed steady: the ramp stalls, the ω found at 30° settles, and the next α_o of the
    # search (30° x 0.7) goes out on gait/winding_angle_cmd.  CoM speed still growing
    # (the forward speed V1x is the same): nothing has settled, no new angle is sent.
    h = FastestHarness(context, growth)
    try:
        ok = h.node.set_parameters([Parameter('strategy', value='fastest_gait'),
                                    Parameter('omega_start', value=OMEGA),
                                    Parameter('enabled', value=True)])
        assert all(r.successful for r in ok)
        assert h.run_until(lambda: h.windings == [pytest.approx(math.radians(30.0))])
        h.follow(8.0)
        (t0, x0, y0), (t1, x1, y1) = h.samples[-100], h.samples[-50]
        # |CoM(t1) - CoM(t0)| / (t1 - t0) at two of the samples published
        assert h.node.com_speed(t0, t1) == pytest.approx(
            math.hypot(x1 - x0, y1 - y0) / (t1 - t0), rel=1e-9)
        assert math.isnan(h.node.com_speed(-5.0, -4.0))
        assert h.node.cycles >= 6
        sent = h.windings[1:]
        if searches:
            assert sent and sent[0] == pytest.approx(math.radians(21.0))
        else:
            assert sent == []
    finally:
        h.close()
