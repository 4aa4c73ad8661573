"""
snake_ros.runtime in-process: the stop flag, the one-line errors, the start-up values.

The tools' stop flag, the command-line helpers, and how the nodes (SnakeNode) take the
start-up values a user types.
"""

import os
import signal
import threading

import pytest
from rclpy.parameter import Parameter

from snake_ros.runtime import cli
from snake_ros.runtime.stop import check_stop, child_environment, PARENT_PID_ENV, Stopped
from snake_ros.runtime.stop import stop_with_parent, StopFlag


# ------------------------------------------------------------------ stop flag


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_stop_signal_sets_the_flag_and_check_raises_once_asked(signum):
    before = signal.getsignal(signum)
    with StopFlag() as stop:
        check_stop()                              # nothing yet: no effect
        os.kill(os.getpid(), signum)
        assert stop.requested and stop.signal == signum
        assert stop.exit_code == 128 + signum and stop.name == signal.Signals(signum).name
        with pytest.raises(Stopped) as raised:
            check_stop()
        assert raised.value.exit_code == 128 + signum
    assert signal.getsignal(signum) is before     # put back on leaving


def test_a_second_stop_signal_stops_at_once():
    with StopFlag() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
        assert stop.signal == signal.SIGINT


def test_without_a_flag_in_force_check_stop_does_nothing():
    check_stop()


def test_stopped_passes_through_except_exception():
    with pytest.raises(Stopped):
        try:
            raise Stopped(signal.SIGTERM)
        except Exception:                          # noqa: B902 - what the test is about
            pytest.fail('Stopped was caught by except Exception')


def test_off_the_main_thread_the_flag_installs_no_handler():
    seen = []

    def work():
        with StopFlag() as stop:
            seen.append(signal.getsignal(signal.SIGINT) is not stop._handle)
    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert seen == [True]


def test_stop_with_parent_exits_when_the_named_parent_is_gone():
    with pytest.raises(SystemExit) as raised:
        stop_with_parent({PARENT_PID_ENV: str(os.getppid() + 1_000_000)})
    assert raised.value.code == 0
    stop_with_parent({PARENT_PID_ENV: str(os.getppid())})     # alive: nothing happens
    stop_with_parent({})
    assert child_environment({})[PARENT_PID_ENV] == str(os.getpid())


# ------------------------------------------------------------------ command line


def test_argument_errors_are_one_line_with_a_hint_for_ros_arguments(capsys):
    parser = cli.OneLineArgumentParser(prog='bringup')
    parser.add_argument('--record')
    with pytest.raises(SystemExit) as raised:
        parser.parse_args(['-p', 'mu_s:=0.3'])
    assert raised.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith('bringup: error: unrecognized arguments: -p mu_s:=0.3')
    assert 'ROS arguments go after --ros-args' in lines[0]


def test_a_misspelt_section_of_a_parameter_file_is_named(tmp_path):
    path = tmp_path / 'typo.yaml'
    path.write_text('snake_simulatr:\n  ros__parameters:\n    mu_s: 0.2\n'
                    '/**:\n  ros__parameters:\n    dt: 0.001\n'
                    'snake_gait:\n  ros__parameters:\n    omega: 1.0\n'
                    'other_robot:\n  ros__parameters:\n    x: 1\n')
    lines = cli.section_warnings(['simulator', '--ros-args', '--params-file', str(path)])
    assert lines == [
        f"--params-file {path}: section 'snake_simulatr' applies to no snake_ros node and is "
        "ignored; did you mean 'snake_simulator'?",
        f"--params-file {path}: section 'other_robot' applies to no snake_ros node and is "
        'ignored']
    assert cli.section_warnings(['simulator', '--ros-args', '--params-file', '/nonexistent']) \
        == []


def test_effective_settings_line():
    text = cli.effective_settings('snake_simulator', {
        'mu_s': 1.0, 'mu_k': 0.48, 'real_time_factor': 0.0, 'use_sim_time': False,
        'friction_zones.x_bounds': [1.0], 'friction_zones.mu_s': [0.8, 0.3],
        'friction_zones.mu_k': [0.64, 0.24]})
    assert text == ('snake_simulator in force: mu_s=1.0, mu_k=0.48, real_time_factor=0.0, '
                    'use_sim_time=false, friction_zones=x_bounds [1.0] mu_s [0.8, 0.3] '
                    'mu_k [0.64, 0.24]')


def test_fail_prints_one_line(capsys):
    with pytest.raises(SystemExit) as raised:
        cli.fail('gait', 'first\n  second\n', 1)
    assert raised.value.code == 1
    assert capsys.readouterr().err == 'gait: first; second\n'


# ------------------------------------------------------------------ start-up values


def unknown_parameter_warnings(nodes):
    from snake_ros.nodes.ros_process import unknown_parameter_warnings as warnings
    return warnings(nodes)


def _gait(context, **values):
    from snake_ros.nodes.gait_node import GaitNode
    overrides = [Parameter(name, value=value) for name, value in values.items()]
    return GaitNode(context=context, parameter_overrides=overrides,
                    defaults={'omega': 2.5, 'horizon': 2.0})


def test_start_up_values_are_checked_converted_and_win_over_defaults(context):
    node = _gait(context, omega=2, mu_ss=0.3)
    try:
        omega = node.get_parameter('omega').value
        assert omega == 2.0 and type(omega) is float           # integer taken as double
        assert node.get_parameter('horizon').value == 2.0       # the default given
        assert node.unknown_parameters() == ['mu_ss']
        assert unknown_parameter_warnings([node]) == [
            "parameter 'mu_ss' is not a parameter of snake_gait and is ignored"]
    finally:
        node.destroy_node()


def test_a_misspelt_start_up_value_is_named_once_with_the_nearest_parameter(context):
    from snake_ros.nodes.adaptation_node import AdaptationNode
    node = _gait(context, omegaa=1.0, omega_start=0.5)
    other = AdaptationNode(context=context, parameter_overrides=[
        Parameter('omegaa', value=1.0), Parameter('omega_start', value=0.5)])
    try:
        assert "parameter 'omegaa' is not a parameter of snake_gait and is ignored; did you " \
            "mean 'omega'?" in unknown_parameter_warnings([node])
        # in one process: each name once; one that another node declares is not a mistake
        lines = unknown_parameter_warnings([node, other])
        assert lines == ["parameter 'omegaa' is not a parameter of any node of this process "
                         "and is ignored; did you mean 'omega'?"], lines
    finally:
        node.destroy_node()
        other.destroy_node()


@pytest.mark.parametrize('name, value, expected', [
    ('omega', 0.0, 'omega=0.0 is out of range'),
    ('omega', 'fast', "omega='fast' is not allowed: must be a number"),
])
def test_a_bad_start_up_value_is_refused_in_one_line(context, name, value, expected):
    with pytest.raises(ValueError) as raised:
        _gait(context, **{name: value})
    text = str(raised.value)
    assert expected in text and '\n' not in text, text
