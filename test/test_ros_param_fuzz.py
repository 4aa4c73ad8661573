"""
Every live double parameter of the three nodes, fuzzed through the parameter services.

Tiny, huge, subnormal, signed-zero and non-finite values go to the running simulator,
gait and adaptation node (separate processes, rclpy's AsyncParameterClient as ``ros2
param set`` uses). Each is refused with a reason and leaves the old value, or is taken
and read back; the nodes keep running and odom keeps flowing after each parameter.
(real_time_factor 1e-300 once made the timer period an integer of 300 digits and killed
the simulator.)
"""

import math

from nav_msgs.msg import Odometry
from ros_harness import assert_clean_exit, odom_is_finite, ros_session
from snake_ros.nodes.parameters import ADAPTATION, GAIT, SIMULATOR

TIMEOUT = 120.0
VALUES = (1e-300, 5e-324, -5e-324, 2.2250738585072014e-308, 1e300, -1e300,
          1.7976931348623157e308, -0.0, math.inf, -math.inf, math.nan)


def _live_doubles(table):
    return [row.name for row in table.rows if row.live and row.kind == 'double']


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float)
                      and math.isnan(a) and math.isnan(b))


def test_fuzzed_live_doubles_are_refused_or_survive_and_odom_keeps_flowing():
    with ros_session() as ros:
        processes = {
            'snake_simulator': ros.start('simulator', real_time_factor=1.0),
            'snake_gait': ros.start('gait', use_sim_time=True),
            'snake_adaptation': ros.start('adaptation', use_sim_time=True, enabled=True,
                                          strategy='ground_adaptive'),
        }
        odom = ros.subscribe('odom', Odometry, depth=10)
        ros.spin_until(lambda: odom.count > 10, TIMEOUT, 'odom')
        taken, refused = [], 0
        for table in (SIMULATOR, GAIT, ADAPTATION):
            params = ros.parameters(table.node)
            names = _live_doubles(table)
            assert names, table.node
            original = dict(zip(names, params.get(*names)))
            for name in names:
                for value in VALUES:
                    result = params.set(name, value)
                    now = params.get_one(name)
                    if not result.successful:
                        refused += 1
                        assert result.reason, (table.node, name, value)
                        assert _same(now, original[name]), (table.node, name, value, now)
                        continue
                    taken.append((table.node, name, value))
                    assert math.isfinite(value), (table.node, name, value)
                    assert now == value and math.copysign(1.0, now) == \
                        math.copysign(1.0, value), (table.node, name, value, now)
                    # Back to the values in force before, in table order (mu_s before
                    # mu_k: a lone mu_s below mu_k scales mu_k with it).
                    current = dict(zip(names, params.get(*names)))
                    for other in names:
                        if not _same(current[other], original[other]):
                            back = params.set(other, original[other])
                            assert back.successful, (table.node, other, back.reason)
                for label, proc in processes.items():
                    assert proc.returncode is None, (
                        f'{label} died after {table.node} {name}:\n{proc.output()}')
                mark = odom.count
                ros.spin_until(lambda: odom.count > mark + 5, TIMEOUT,
                               f'odom after fuzzing {table.node} {name}')
                assert odom_is_finite(odom.last), (table.node, name)
        # The fuzz exercised both outcomes: what is refused and what is taken.
        assert refused > len(VALUES) and taken, (refused, taken)
        assert ('snake_simulator', 'real_time_factor', 1e-300) not in taken
        for proc in processes.values():
            assert_clean_exit(proc)
