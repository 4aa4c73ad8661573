"""snake_ros.nodes.startup (no rclpy): the command-line checks of the node executables."""

import pytest

from snake_ros.nodes import startup
from snake_ros.nodes.startup import StartupError, UsageError


def test_ros_sections_are_split_as_rcl_reads_them():
    user, ros = startup.split_ros_args(
        ['bringup', '--executor', 'multi', '--ros-args', '-p', 'mu_s:=0.3', '--', '--x',
         '--ros-args', '--params-file', 'f.yaml'])
    assert user == ['--executor', 'multi', '--x']
    assert ros == ['-p', 'mu_s:=0.3', '--params-file', 'f.yaml']


@pytest.mark.parametrize('rule, target, name, value', [
    ('mu_s:=1', None, 'mu_s', 1),
    ('mu_s:=0.3', None, 'mu_s', 0.3),
    ('snake_gait:omega:=3.0', 'snake_gait', 'omega', 3.0),
    ('friction_zones.mu_s:=[0.5, 1]', None, 'friction_zones.mu_s', [0.5, 1]),
    ('strategy:=fixed', None, 'strategy', 'fixed'),
    ('enabled:=true', None, 'enabled', True),
])
def test_param_rules_read_like_rcl(rule, target, name, value):
    item = startup.parse_param_rule(rule)
    assert (item.target, item.name, item.value) == (target, name, value)
    assert item.is_global == (target is None)


@pytest.mark.parametrize('rule', ['mu_s', 'mu_s=0.3', ':=1', 'mu_s:=', 'mu_s:=[1', 'x:={a: 1}'])
def test_malformed_param_rules_are_one_line_usage_errors(rule):
    with pytest.raises(UsageError) as error:
        startup.parse_param_rule(rule)
    assert rule in str(error.value) and '\n' not in str(error.value)


def test_params_file_sections_and_nested_names(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    num_modules: 10\n'
                    'snake_simulator:\n  ros__parameters:\n    mu_s: 1\n'
                    '    friction_zones:\n      x_bounds: []\n'
                    'ns:\n  snake_gait:\n    ros__parameters:\n      omega: 2.0\n')
    sections = startup.load_params_file(str(path))
    assert sections == [('/**', {'num_modules': 10}),
                        ('snake_simulator', {'mu_s': 1, 'friction_zones.x_bounds': []}),
                        ('ns/snake_gait', {'omega': 2.0})]


@pytest.mark.parametrize('text, expected', [
    ('a: [1\n', 'is not valid YAML'),
    ('- 1\n- 2\n', 'is not a ROS 2 parameter file'),
    ('snake_simulator:\n  mu_s: 0.3\n', "'mu_s' under snake_simulator is not a node section"),
    ('snake_simulator:\n  ros__parameters: 3\n', 'ros__parameters must be a mapping'),
])
def test_bad_params_files_are_one_line_errors(tmp_path, text, expected):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(StartupError) as error:
        startup.load_params_file(str(path))
    assert expected in str(error.value) and '\n' not in str(error.value)


def test_a_missing_params_file_is_named():
    with pytest.raises(StartupError, match=r"--params-file '/nonexistent.yaml' cannot be read"):
        startup.parse_command_line(['simulator', '--ros-args', '--params-file',
                                    '/nonexistent.yaml'])


@pytest.mark.parametrize('pattern, node, namespace, matches', [
    ('snake_simulator', 'snake_simulator', '/', True),
    ('/snake_simulator', 'snake_simulator', '/', True),
    ('/**', 'snake_gait', '/', True),
    ('/**/snake_gait', 'snake_gait', '/robot', True),
    ('snake_*', 'snake_gait', '/', True),
    ('snake_simulatr', 'snake_simulator', '/', False),
    ('/other/snake_gait', 'snake_gait', '/', False),
])
def test_node_patterns(pattern, node, namespace, matches):
    assert startup.node_pattern_matches(pattern, node, namespace) == matches


def test_a_section_for_no_node_is_named_with_the_nearest_node():
    lines = startup.unmatched_section_warnings('p.yaml', [('snake_simulatr', {}),
                                                          ('/**', {}), ('snake_gait', {})])
    assert lines == ["--params-file p.yaml: section 'snake_simulatr' applies to no snake_ros "
                     "node and is ignored; did you mean 'snake_simulator'?"]


def test_unknown_parameters_are_named_with_the_nearest_declared_name():
    declared = {'mu_s', 'mu_k', 'real_time_factor'}
    items = [startup.parse_param_rule('mu_ss:=0.3'),
             startup.parse_param_rule('snake_gait:omegaa:=1'),          # another node's
             startup.Assignment('/**', 'num_modules', 10, 'f.yaml (section /**)'),
             startup.Assignment('/**', 'mu_sk', 1.0, 'f.yaml (section /**)'),
             startup.Assignment('snake_simulator', 'gravity_x', 1.0, 'f.yaml (section x)'),
             startup.parse_param_rule('mu_s:=0.5')]
    lines = startup.unknown_parameter_warnings('snake_simulator', declared, items)
    assert lines == [
        "parameter 'mu_ss' (-p mu_ss:=0.3) is not a parameter of snake_simulator and is "
        "ignored; did you mean 'mu_s'?",
        "parameter 'mu_sk' (f.yaml (section /**)) is not a parameter of snake_simulator and "
        "is ignored; did you mean 'mu_s'?",
        "parameter 'gravity_x' (f.yaml (section x)) is not a parameter of snake_simulator and "
        'is ignored']


def test_the_last_word_for_a_node_decides_whether_bringup_passes_a_global_value():
    items = [startup.parse_param_rule('mu_s:=0.3'),
             startup.parse_param_rule('snake_simulator:mu_k:=0.2'),
             startup.parse_param_rule('mu_k:=0.1'),
             startup.parse_param_rule('omega:=2.0'),
             startup.parse_param_rule('snake_simulator:omega:=3.0')]
    assert startup.global_overrides(items, 'snake_simulator') == {'mu_s': 0.3, 'mu_k': 0.1}
    assert startup.global_overrides(items, 'snake_gait') == {'mu_s': 0.3, 'mu_k': 0.1,
                                                             'omega': 2.0}


@pytest.mark.parametrize('argv, expected', [
    (['simulator', '-p', 'mu_s:=0.3'], "'-p' is a ROS argument: put it after --ros-args"),
    (['simulator', 'mu_s:=0.3'], "'mu_s:=0.3' is a ROS argument"),
    (['simulator', '--foo'], "unrecognized argument '--foo'"),
])
def test_arguments_outside_ros_args_are_refused(argv, expected):
    line = startup.parse_command_line(argv)
    with pytest.raises(UsageError, match=expected):
        startup.check_user_args(line, 'usage')


def test_help_returns_the_usage():
    line = startup.parse_command_line(['gait', '--help'])
    assert startup.check_user_args(line, 'the usage') == 'the usage'
    assert startup.check_user_args(startup.parse_command_line(['gait']), 'u') is None


def test_effective_settings_line():
    text = startup.effective_settings('snake_simulator', {
        'mu_s': 1.0, 'mu_k': 0.48, 'real_time_factor': 0.0, 'use_sim_time': False,
        'friction_zones.x_bounds': [1.0], 'friction_zones.mu_s': [0.8, 0.3],
        'friction_zones.mu_k': [0.64, 0.24]})
    assert text == ('snake_simulator in force: mu_s=1.0, mu_k=0.48, real_time_factor=0.0, '
                    'use_sim_time=false, friction_zones=x_bounds [1.0] mu_s [0.8, 0.3] '
                    'mu_k [0.64, 0.24]')
