"""/diagnostics from the three nodes of bringup, read over DDS."""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ros_harness import assert_clean_exit, ros_session
from snake_ros.nodes import diagnostics
from std_msgs.msg import Float64
from std_srvs.srv import Empty
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

TIMEOUT = 120.0
KEYS = {
    'snake_simulator': {'sim time', 'achieved real-time factor', 'requested real-time factor',
                        'paused', 'refused steps', 'rejected trajectories',
                        'waiting for a trajectory', 'other publishers'},
    'snake_gait': {'omega', 'omega target', 'pending ramps', 'refused commands'},
    'snake_adaptation': {'slip of the last cycle', 'plateau', 'state', 'cycles measured',
                         'enabled'},
}


class Statuses:
    """Every status received, by name, with the wall time of its message."""

    def __init__(self):
        self.by_name = {}

    def __call__(self, msg):
        for status in msg.status:
            self.by_name.setdefault(status.name, []).append(status)

    def last(self, name):
        return self.by_name.get(name, [None])[-1]

    def values(self, name):
        status = self.last(name)
        return {} if status is None else {kv.key: kv.value for kv in status.values}

    def count(self, name):
        return len(self.by_name.get(name, []))

    def first_with(self, name, key):
        """Return the first status of ``name`` whose ``key`` is not 0 (the change's report)."""
        return next(status for status in self.by_name[name]
                    if {kv.key: kv.value for kv in status.values}.get(key, '0') != '0')


def test_text_of_values():
    assert [diagnostics.text(v) for v in (None, True, 0.1234567891, 3, 'x')] == [
        '-', 'true', '0.123457', '3', 'x']


def test_each_node_reports_once_a_second_of_wall_time_with_its_figures():
    with ros_session() as ros:
        bringup = ros.start('bringup', real_time_factor=0.0)
        statuses = Statuses()
        ros.node.node.create_subscription(DiagnosticArray, '/diagnostics', statuses, 100)
        # The adaptation's first complete cycle, and every node's keys.
        ros.spin_until(lambda: statuses.values('snake_adaptation').get(
            'cycles measured', '0') not in ('0', '-'), TIMEOUT, 'a measured cycle')
        for name, keys in KEYS.items():
            assert set(statuses.values(name)) == keys, (name, statuses.values(name))
        sim = statuses.values('snake_simulator')
        assert float(sim['achieved real-time factor']) > 0.0
        assert sim['requested real-time factor'] == '0'
        assert sim['other publishers'] == 'none'
        gait = statuses.values('snake_gait')
        assert float(gait['omega']) == float(gait['omega target'])
        assert math.isclose(float(gait['omega']), math.radians(100.0), rel_tol=1e-5)
        adaptation = statuses.values('snake_adaptation')
        assert 0.0 < float(adaptation['slip of the last cycle']) < 100.0
        assert adaptation['state'] == 'measuring' and adaptation['enabled'] == 'false'
        assert statuses.last('snake_adaptation').level == DiagnosticStatus.OK

        # Wall time paces it: with the physics paused, sim time stands still and each
        # node goes on reporting. Paused, the gait (on sim time) publishes nothing, so the
        # bad messages below do not queue behind its trajectories in the simulator's
        # depth-10 queue (at real_time_factor 0 it sends hundreds a second).
        ros.call(ros.service('pause_physics', Empty), Empty.Request(), repeatable=True)
        ros.spin_until(lambda: statuses.values('snake_simulator').get('paused') == 'true',
                       TIMEOUT, 'the simulator to report paused')
        mark = {name: statuses.count(name) for name in KEYS}
        paused_at = statuses.values('snake_simulator')['sim time']
        ros.spin_until(lambda: all(statuses.count(n) >= mark[n] + 3 for n in KEYS),
                       TIMEOUT, 'three more reports of each node')
        assert statuses.values('snake_simulator')['sim time'] == paused_at
        assert statuses.values('snake_simulator')['achieved real-time factor'] == '0'
        assert statuses.last('snake_simulator').level == DiagnosticStatus.OK

        # A rejected trajectory and a refused omega command turn their node's status to WARN.
        bad = JointTrajectory(joint_names=['no_such_joint'],
                              points=[JointTrajectoryPoint(positions=[0.0])])
        trajectories = ros.publisher('joint_trajectory', JointTrajectory)
        commands = ros.publisher('gait/omega_cmd', Float64)
        # Each is sent again every 2 s until its count moves: a writer can match before
        # the remote reader has matched it, and a sample it drops then is not the test's
        # subject. The reports are of counts, so these are at least 1, not exactly 1.
        sent = {'at': -math.inf}

        def counted(node, key, publisher, msg):
            if statuses.values(node).get(key, '0') not in ('0', '-'):
                return True
            if time.monotonic() > sent['at'] + 2.0:
                publisher.publish(msg)
                sent['at'] = time.monotonic()
            return False

        ros.spin_until(lambda: counted('snake_simulator', 'rejected trajectories',
                                       trajectories, bad),
                       TIMEOUT, 'the rejected trajectory counted')
        warned = statuses.first_with('snake_simulator', 'rejected trajectories')
        assert warned.level == DiagnosticStatus.WARN
        assert 'joint_trajectory rejected' in warned.message
        sent['at'] = -math.inf
        ros.spin_until(lambda: counted('snake_gait', 'refused commands', commands,
                                       Float64(data=-1.0)),
                       TIMEOUT, 'the refused command counted')
        assert statuses.first_with('snake_gait', 'refused commands').level == DiagnosticStatus.WARN
        assert_clean_exit(bringup)
