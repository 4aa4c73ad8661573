"""
snake-adapt --bag and --from-bag: a recorded run rebuilds its adapt.csv.

Model engine: the rebuilt CSV equals the live one within float formatting (the times
go through integer nanoseconds). ROS engine: the cycles, ω, slip and states are the
live ones, the times within the cycle-cutting tolerance (the latency with which a
cycle's slip_factor reaches a subscriber, see the test).
Every bag is read with rosbags and mcap (test/bag_readers.py).
"""

import csv
import math

from bag_readers import metadata, read_both
import numpy as np
import pytest
from snake_ros.tools import adapt, ros_engine
from snake_ros.tools.closed_loop import CSV_COLUMNS
from snake_ros.tools.output import format_float
from snake_ros.tools.scenario import load_scenario
from std_msgs.msg import Float64


REAL_TIME_FACTOR = 1.0   # ros engine; sim time per wall time
CUT_TOLERANCE = 0.5      # s of sim time between the live and the rebuilt cycle times


def read_rows(path):
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


@pytest.mark.parametrize('scenario, cycles', [('step', 30), ('fastest_step', 40)])
def test_model_run_rebuilds_from_its_bag(tmp_path, capsys, scenario, cycles):
    """
    The rows again from the bag; with fastest_step, the winding angle it tuned too.

    fastest_gait steers by the CoM speed of each cycle, which the model engine takes at
    every step and a bag holds at 100 Hz (as the ROS engine has it live): the speeds
    rebuilt differ by up to 1 %, and so can the rebuilt twin's decisions. So every
    column is compared for the step scenario (ground_adaptive: ω and slip only), and
    for fastest_step the winding angles: each one the run used is in the bag, and
    the rebuilt rows carry them.
    """
    live, bag, rebuilt = tmp_path / 'live', tmp_path / 'bag', tmp_path / 'rebuilt'
    assert adapt.main(['--scenario', scenario, '--engine', 'model', '--cycles', str(cycles),
                       '--out', str(live), '--bag', str(bag), '--no-reference',
                       '--no-progress']) == 0
    assert adapt.main(['--from-bag', str(bag), '--out', str(rebuilt),
                       '--no-reference']) == 0
    assert (rebuilt / 'adapt.png').stat().st_size > 0
    a, b = read_rows(live / 'adapt.csv'), read_rows(rebuilt / 'adapt.csv')
    assert len(a) == len(b) == cycles
    windings = {r['winding_angle_rad'] for r in a}
    if scenario == 'step':
        for row_a, row_b in zip(a, b):
            assert row_a['state'] == row_b['state']
            # the measured columns and the winding angle (state compared above)
            for column in CSV_COLUMNS[:6] + ['winding_angle_rad']:
                assert format_float(float(row_a[column])) == format_float(
                    float(row_b[column])), (column, row_a, row_b)
        states = {r['state'] for r in a}
        assert len(states) >= 2          # the run did adapt, so the state column is tested
    else:
        assert len(windings) >= 2, windings       # fastest_gait tuned it (from cycle 32)
        assert windings <= {r['winding_angle_rad'] for r in b}, (windings, b)

    # The bag: the nodes' topics and types, at their rates, monotonic sim-time stamps.
    info = metadata(str(bag))
    assert info['custom_data']['snake_adapt.scenario'] == scenario
    topics = {t['topic_metadata']['name']: t['topic_metadata']['type']
              for t in info['topics_with_message_count']}
    assert topics == {'/joint_states': 'sensor_msgs/msg/JointState',
                      '/odom': 'nav_msgs/msg/Odometry', '/com': 'geometry_msgs/msg/PointStamped',
                      '/gait/omega': 'std_msgs/msg/Float64',
                      '/gait/celerity': 'std_msgs/msg/Float64',
                      '/gait/winding_angle': 'std_msgs/msg/Float64',
                      '/slip_factor': 'std_msgs/msg/Float64'}
    messages = read_both(str(bag))
    end = float(a[-1]['time_s'])
    for topic, rate in (('/joint_states', 100.0), ('/odom', 100.0), ('/com', 100.0),
                        ('/gait/omega', 10.0), ('/gait/celerity', 10.0),
                        ('/gait/winding_angle', 10.0)):
        times = np.array([t for t, _ in messages[topic]]) * 1e-9
        assert times[0] == pytest.approx(1.0 / rate)
        assert np.all(np.diff(times) > 0), topic
        assert len(times) == math.floor(end * rate + 1e-6), (topic, len(times), end)
    slips = [t for t, _ in messages['/slip_factor']]
    assert len(slips) == cycles
    from rclpy.serialization import deserialize_message
    recorded = {format_float(deserialize_message(raw, Float64).data)
                for _, raw in messages['/gait/winding_angle']}
    assert {format_float(float(w)) for w in windings} <= recorded
    # the CSV holds 12 significant digits (output.format_float), the bag every bit
    assert [format_float(deserialize_message(raw, Float64).data)
            for _, raw in messages['/slip_factor']] \
        == [format_float(float(r['slip_percent'])) for r in a]


def test_a_bag_rebuilds_without_its_scenario_and_params_files(tmp_path):
    """The texts of --scenario FILE and --params FILE travel in the bag's custom_data."""
    scenario = tmp_path / 'mine.yaml'
    scenario.write_text('name: mine\nmu_s: 0.4\nomega_start_deg_s: 60.0\ncycles: 40\n'
                        'schedule:\n  - {time_s: 15.0, mu_s: 0.9}\n'
                        'strategy: ground_adaptive\n')
    params = tmp_path / 'params.yaml'
    params.write_text('snake_gait:\n  ros__parameters:\n    winding_angle: 0.4\n')
    live, bag, rebuilt = tmp_path / 'live', tmp_path / 'bag', tmp_path / 'rebuilt'
    assert adapt.main(['--scenario', str(scenario), '--params', str(params), '--engine',
                       'model', '--cycles', '12', '--out', str(live), '--bag', str(bag),
                       '--no-reference', '--no-progress']) == 0
    scenario.unlink()
    params.unlink()
    assert adapt.main(['--from-bag', str(bag), '--out', str(rebuilt), '--no-reference']) == 0
    a, b = read_rows(live / 'adapt.csv'), read_rows(rebuilt / 'adapt.csv')
    assert len(a) == len(b) == 12
    assert {r['winding_angle_rad'] for r in a} == {format_float(0.4)}     # the params file's
    assert {r['mu_s_head'] for r in a} == {format_float(0.4), format_float(0.9)}
    columns = CSV_COLUMNS[:-1]      # all but the CoM speed (the bag's com is at 100 Hz)
    for row_a, row_b in zip(a, b):
        assert [row_a[c] for c in columns] == [row_b[c] for c in columns], (row_a, row_b)


def test_from_bag_refuses_a_directory_without_a_bag(tmp_path):
    with pytest.raises(SystemExit) as error:
        adapt.main(['--from-bag', str(tmp_path), '--out', str(tmp_path / 'out')])
    assert error.value.code == 2
    with pytest.raises(SystemExit):
        adapt.main(['--scenario', 'constant', '--bag', str(tmp_path), '--out',
                    str(tmp_path / 'out')])     # exists already


@pytest.mark.ros
@pytest.mark.slow
def test_ros_run_rebuilds_from_its_bag(tmp_path):
    from domain_coordinator import domain_id
    from snake_ros.tools.adapt_bag import custom_data, rows_from_bag

    # The constant scenario from 80°/s rather than 20°/s: 8 cycles in 18 s of sim time
    # rather than 57 s, and still the plateau's two cycles, then the ramp. At real time
    # its first reading comes after 8.5 s of wall time, as from 20°/s at 2x did: the
    # recorder's reader is matched by the adaptation's writer by
    # then even on a loaded machine (a reading sent before that match is not recorded,
    # as with ros2 bag record).
    path = tmp_path / 'fast_start.yaml'
    path.write_text('name: fast_start\nmu_s: 0.6\nomega_start_deg_s: 80.0\ncycles: 40\n'
                    'strategy: ground_adaptive\n')
    scenario = load_scenario(str(path))
    bag = tmp_path / 'bag'
    options = adapt.build_parser().parse_args(['--scenario', str(path), '--engine', 'ros',
                                               '--cycles', '8'])
    info = {}
    with domain_id() as domain:
        live = ros_engine.run_ros(scenario, cycles=8, domain=int(domain), info=info,
                                  real_time_factor=REAL_TIME_FACTOR,
                                  bag=str(bag), bag_custom_data=custom_data(options, 'ros'))
    assert all(code == 0 for code in info['exit_codes'].values()), info
    assert len(live) == 8
    _, _, rebuilt = rows_from_bag(str(bag))
    assert len(rebuilt) == len(live)
    # slip_factor carries no stamp: live, the time of a cycle is the latest odom stamp
    # snake-adapt has when the reading arrives, in the bag the recorder's /clock then;
    # each lags the cycle's end by its own delivery latency, 5-75 ms of wall on this
    # loaded machine. Tolerance: CUT_TOLERANCE s of sim time (500 ms of wall).
    for a, b in zip(live, rebuilt):
        assert b.slip_percent == a.slip_percent
        assert b.omega_rad_s == a.omega_rad_s and b.state == a.state
        assert b.winding_angle_rad == a.winding_angle_rad
        period = 2.0 * math.pi / a.omega_rad_s
        print(f'cycle end live {a.time_s:.3f} s, from the bag {b.time_s:.3f} s '
              f'(period {period:.3f} s)')
        assert abs(b.time_s - a.time_s) <= CUT_TOLERANCE, (a.time_s, b.time_s, period)
        assert b.mu_s_head == a.mu_s_head
    messages = read_both(str(bag))
    assert len(messages['/slip_factor']) >= 8
    odom = np.array([t for t, _ in messages['/odom']]) * 1e-9
    assert np.allclose(np.diff(odom), 0.01, atol=1e-6)            # none lost
