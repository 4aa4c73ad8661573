"""
Closed loop (issue 3, process test 1): simulator + gait, adaptation disabled.

At ω = 100°/s and μ_s = 0.6 the cycle mean of ``odom`` twist.linear.x matches the
model's v1x (snake_ros.model.measures.run_gait) within 2 %, and is forward (positive).
"""

import math

from nav_msgs.msg import Odometry
import pytest
from ros_harness import (assert_clean_exit, odom_is_finite, ros_session, stamp_seconds,
                         time_mean)
from snake_ros.model.measures import run_gait
from snake_ros.model.params import GaitParams, RobotParams
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

OMEGA = math.radians(100.0)         # rad/s
MU_S, MU_K = 0.6, 0.48
PERIOD = 2.0 * math.pi / OMEGA      # s of sim time
SETTLE_CYCLES = 2                   # cycles skipped after the motion starts
REAL_TIME_FACTOR = 5.0              # at 0 the gait's default 1 s horizon runs out
#                                     on this 2-core machine: joints hold mid-cycle
TIMEOUT = 120.0                     # s wall


@pytest.mark.slow
def test_closed_loop_odom_matches_model_v1x():
    model = run_gait(RobotParams(mu_s=MU_S, mu_k=MU_K), GaitParams(omega=OMEGA), OMEGA)
    with ros_session() as ros:
        sim = ros.start('simulator', mu_s=MU_S, mu_k=MU_K,
                        real_time_factor=REAL_TIME_FACTOR)
        gait = ros.start('gait', omega=OMEGA, use_sim_time=True)
        adaptation = ros.start('adaptation', enabled=False, use_sim_time=True)
        odom = ros.subscribe('odom', Odometry)
        omega_in_use = ros.subscribe('gait/omega', Float64)

        # Motion starts when the head first moves; measure one cycle after SETTLE_CYCLES.
        scan = {'index': 0, 'start': None}

        def motion_start():
            messages = odom.messages
            while scan['start'] is None and scan['index'] < len(messages):
                msg = messages[scan['index']]
                twist = msg.twist.twist
                if abs(twist.linear.x) > 1e-3 or abs(twist.angular.z) > 1e-3:
                    scan['start'] = stamp_seconds(msg.header.stamp)
                scan['index'] += 1
            return scan['start']

        ros.spin_until(lambda: motion_start() is not None, TIMEOUT, 'the head to move')
        start = motion_start() + SETTLE_CYCLES * PERIOD
        end = start + PERIOD
        ros.spin_until(lambda: stamp_seconds(odom.last.header.stamp) > end + 0.05, TIMEOUT,
                       f'odom up to sim time {end:.2f} s')

        window = [m for m in odom.messages
                  if start - 0.05 <= stamp_seconds(m.header.stamp) <= end + 0.05]
        times = [stamp_seconds(m.header.stamp) for m in window]
        speeds = [m.twist.twist.linear.x for m in window]
        assert all(odom_is_finite(m) for m in window)
        assert all(b > a for a, b in zip(times, times[1:])), 'odom stamps not increasing'
        largest_gap = max(b - a for a, b in zip(times, times[1:]))
        assert largest_gap < 0.05 * PERIOD, f'odom samples {largest_gap:.3f} s apart'
        mean_forward = time_mean(times, speeds, start, end)

        print(f'closed loop: cycle-mean twist.linear.x {mean_forward:.5f} m/s over '
              f'[{start:.2f}, {end:.2f}] s sim, model v1x {model.v1x:.5f} m/s '
              f'({100 * (mean_forward / model.v1x - 1):+.3f} %)')
        assert mean_forward > 0.0, f'head moves backwards: mean twist.linear.x {mean_forward}'
        assert abs(mean_forward - model.v1x) <= 0.02 * model.v1x, (
            f'cycle-mean odom twist.linear.x {mean_forward:.5f} m/s vs model v1x '
            f'{model.v1x:.5f} m/s ({100 * (mean_forward / model.v1x - 1):+.2f} %)')
        # Adaptation disabled: ω stays the commanded one.
        assert omega_in_use.count > 0
        assert all(abs(m.data - OMEGA) < 1e-9 for m in omega_in_use.messages)
        assert all(p.alive() for p in (sim, gait, adaptation))

        for proc in (adaptation, gait, sim):
            assert_clean_exit(proc)
