"""bringup's status line (--status-period) and its summary on stop."""

import re
import subprocess

from nav_msgs.msg import Odometry
from ros_harness import assert_clean_exit, executable_path, node_environment, ros_session
from ros_harness import stamp_seconds

TIMEOUT = 120.0
STATUS = re.compile(
    r'^bringup: status: sim time (?P<t>[\d.]+) s, real-time factor (?P<rtf>[\d.]+), '
    r'forward speed (?P<speed>-|-?[\d.]+ m/s), slip (?P<slip>-|-?[\d.]+ %), '
    r'omega (?P<omega>-|[\d.]+ rad/s), adaptation (?P<state>\w+)$', re.MULTILINE)
SUMMARY = re.compile(
    r'^bringup: summary: sim time (?P<t>[\d.]+) s in (?P<wall>[\d.]+) s of wall time, '
    r'real-time factor (?P<rtf>[\d.]+), (?P<cycles>\d+) cycles; last cycle: forward speed '
    r'(?P<speed>-?[\d.]+) m/s, slip (?P<slip>-?[\d.]+) %, omega (?P<omega>[\d.]+) rad/s, '
    r'adaptation (?P<state>\w+)$', re.MULTILINE)


def statuses(proc):
    return list(STATUS.finditer(proc.output(tail=10 ** 7)))


def test_status_lines_then_a_summary_on_stop():
    with ros_session() as ros:
        bringup = ros.start('bringup', ros_args=('--', '--status-period', '0.5'),
                            real_time_factor=0.0)
        # Until a status line carries the figures of a measured cycle, and two more follow.
        ros.spin_until(lambda: any(m['slip'] != '-' for m in statuses(bringup)), TIMEOUT,
                       'a status line with a measured cycle')
        seen = len(statuses(bringup))
        ros.spin_until(lambda: len(statuses(bringup)) >= seen + 2, TIMEOUT,
                       'two more status lines')
        assert_clean_exit(bringup)
        lines = statuses(bringup)
        times = [float(m['t']) for m in lines]
        assert times == sorted(times) and times[-1] > times[0]
        last = lines[-1]
        assert last['state'] == 'measuring' and last['omega'] == '1.745 rad/s'
        slip = float(last['slip'].split()[0])
        assert 0.0 < slip < 100.0
        summaries = list(SUMMARY.finditer(bringup.output(tail=10 ** 7)))
        assert len(summaries) == 1, bringup.output()
        summary = summaries[0]
        assert float(summary['t']) >= times[-1]
        assert int(summary['cycles']) >= 1
        assert summary['omega'] == '1.745' and summary['state'] == 'measuring'
        assert 0.0 < float(summary['slip']) < 100.0


def test_status_period_0_prints_neither():
    with ros_session() as ros:
        bringup = ros.start('bringup', ros_args=('--', '--status-period', '0'),
                            real_time_factor=0.0)
        odom = ros.subscribe('odom', Odometry, keep=1)
        ros.spin_until(lambda: odom.count and stamp_seconds(odom.last.header.stamp) > 20.0,
                       TIMEOUT, '20 s of sim time')
        assert_clean_exit(bringup)
        output = bringup.output(tail=10 ** 7)
        assert 'bringup: status:' not in output and 'bringup: summary:' not in output


def test_a_negative_status_period_is_refused_in_one_line():
    result = subprocess.run([executable_path('bringup'), '--status-period', '-1'],
                            env=node_environment(0), capture_output=True, text=True,
                            timeout=TIMEOUT)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and '--status-period -1 is not allowed' in lines[0], lines
