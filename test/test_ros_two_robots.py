"""
Two robots on one ROS domain: namespaced bringups side by side, and a second simulator by mistake.

Every check is on sim time (odom stamps) with wall-clock deadlines only.
"""

import math

from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from ros_harness import assert_clean_exit, ros_session, stamp_seconds
from snake_ros.nodes import sharing
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

TIMEOUT = 180.0
# Fast enough to cover the spans soon, slow enough for one Python test node to read
# both odoms (at real_time_factor 0 one robot's odom starves the other's subscription).
REAL_TIME_FACTOR = 5.0
START_AHEAD = 5.0
# Sim time each robot must cover with the other one running (s).
SIM_SPAN = 20.0
# Head displacement per second of sim time that the default gait (c = 0.28 m/s, slip
# ~4 %) keeps from rest over SIM_SPAN: ~0.25 m/s alone. Two robots whose gaits take
# each other's /clock were measured at 0.18 m/s for one of them, with rejected
# trajectories.
MIN_SPEED = 0.2
CONFLICT = 'also publishes on'
HINT = 'Probable cause: another /snake_simulator publishes on this graph too'


class Track:
    """First and last (t, x, y) of one odom topic, and how often its stamps went back."""

    def __init__(self):
        self.restart()

    def restart(self):
        self.first = None
        self.last = None
        self.went_back = 0

    def __call__(self, msg):
        sample = (stamp_seconds(msg.header.stamp), msg.pose.pose.position.x,
                  msg.pose.pose.position.y)
        if self.last is not None and sample[0] < self.last[0]:
            self.went_back += 1
        if self.first is None:
            self.first = sample
        self.last = sample

    def span(self):
        return 0.0 if self.first is None else self.last[0] - self.first[0]

    def distance(self):
        return math.hypot(self.last[1] - self.first[1], self.last[2] - self.first[2])


def test_clock_args_move_clock_into_a_namespace_unless_the_user_remaps_it():
    assert sharing.clock_args(['bringup'], '/') == []
    assert sharing.clock_args(['bringup', '--ros-args', '-r', '__ns:=/a'], '/a') == [
        '--ros-args', '-r', '/clock:=clock']
    for rule in ('/clock:=/clock', 'snake_gait:/clock:=/other'):
        argv = ['bringup', '--ros-args', '-r', '__ns:=/a', '--remap', rule]
        assert sharing.remaps_clock(argv)
        assert sharing.clock_args(argv, '/a') == []
    assert not sharing.remaps_clock(['bringup', '--ros-args', '-r', 'odom:=x'])


def test_two_namespaced_bringups_run_side_by_side_on_one_domain():
    # Robot b starts when robot a is START_AHEAD s of sim time ahead, so two clocks on one
    # topic would differ by more than the gait's horizon.
    with ros_session() as ros:
        robots, tracks = {}, {}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        for ns in ('a', 'b'):
            robots[ns] = ros.start('bringup', label=f'bringup_{ns}', ros_args=(
                '-r', f'__ns:=/{ns}'), real_time_factor=REAL_TIME_FACTOR)
            ros.spin_until(lambda ns=ns: ros.node.publishers_of(f'/{ns}/odom'), TIMEOUT,
                           f'a publisher on /{ns}/odom')
            tracks[ns] = Track()
            ros.node.node.create_subscription(Odometry, f'/{ns}/odom', tracks[ns], qos)
            ros.spin_until(lambda ns=ns: tracks[ns].span() >= START_AHEAD, TIMEOUT,
                           f'/{ns}/odom to cover {START_AHEAD} s')
        tracks['a'].restart()
        ros.spin_until(lambda: all(t.span() >= SIM_SPAN for t in tracks.values()),
                       TIMEOUT, f'both odoms to cover {SIM_SPAN} s of sim time')
        for ns, track in tracks.items():
            assert track.went_back == 0, f'/{ns}/odom stamps went back {track.went_back} times'
            speed = track.distance() / track.span()
            assert speed >= MIN_SPEED, (
                f'robot {ns} moved {track.distance():.3f} m in {track.span():.1f} s of sim '
                f'time ({speed:.3f} m/s < {MIN_SPEED})')
        # Each robot's clock is its own, in its namespace; the global /clock is not used.
        for ns in robots:
            names = {(i.node_namespace, i.node_name)
                     for i in ros.node.publishers_of(f'/{ns}/clock')}
            assert names == {(f'/{ns}', 'snake_simulator')}, names
        assert ros.node.publishers_of('/clock') == []
        for ns, proc in robots.items():
            assert_clean_exit(proc)
            log = proc.output(tail=10 ** 7)
            assert 'joint_trajectory rejected' not in log, log[-3000:]
            assert CONFLICT not in log, log[-3000:]


def test_a_second_simulator_on_the_graph_is_named_in_one_warning():
    with ros_session() as ros:
        first = ros.start('simulator', label='simulator_1', publish_clock=True)
        second = ros.start('simulator', label='simulator_2', publish_clock=True)
        ros.spin_until(lambda: all(CONFLICT in p.output(tail=10 ** 6) for p in (first, second)),
                       TIMEOUT, 'the warning of both simulators')
        # A trajectory either one rejects names the other as the probable cause.
        trajectories = ros.publisher('joint_trajectory', JointTrajectory)
        ros.spin_until(lambda: trajectories.get_subscription_count() == 2, TIMEOUT,
                       'both simulators matched')
        trajectories.publish(JointTrajectory(joint_names=['no_such_joint'], points=[
            JointTrajectoryPoint(positions=[0.0])]))
        ros.spin_until(lambda: all(HINT in p.output(tail=10 ** 6) for p in (first, second)),
                       TIMEOUT, 'the rejections with the probable cause')
        # It stays one warning, however long they both run.
        ros.spin_for(3.0 * sharing.CHECK_PERIOD_S)
        for proc in (first, second):
            assert_clean_exit(proc)
            lines = [line for line in proc.output(tail=10 ** 7).splitlines()
                     if CONFLICT in line]
            assert len(lines) == 1, lines
            assert 'another /snake_simulator' in lines[0]
            assert '/odom' in lines[0] and '/clock' in lines[0]
            assert 'ROS_DOMAIN_ID' in lines[0] and '__ns:=' in lines[0]
