"""Validation of the physical, gait and ground parameters (no ROS)."""

from dataclasses import asdict
import math

import pytest
from snake_ros.model.params import (FrictionZones, gait_params_from, GaitParams,
                                    robot_params_from, RobotParams, zones_from)
from snake_ros.nodes.parameters import default_config_path, load_param_file


def test_defaults_match_spec_table():
    robot = RobotParams()
    assert robot.num_modules == 10
    assert robot.total_length == pytest.approx(1.0)
    assert robot.module_inertia == pytest.approx(robot.module_mass * robot.module_length ** 2 / 3)
    assert robot.mu_k == pytest.approx(0.8 * robot.mu_s)
    assert robot.joint_names == [f'joint_{j}' for j in range(2, 11)]
    assert GaitParams().omega == pytest.approx(math.radians(100))


@pytest.mark.parametrize('field, value, words', [
    ('module_mass', 0.0, 'module_mass = 0.0'),
    ('module_mass', -1.0, '(0, inf)'),
    ('module_length', -0.1, 'module_length'),
    ('mu_s', -0.1, 'mu_s = -0.1'),
    ('mu_k', 0.7, 'at most mu_s'),
    ('friction_velocity_eps', 0.0, 'friction_velocity_eps = 0.0'),
    ('gravity', float('nan'), 'finite'),
    ('module_inertia', float('inf'), 'finite'),
    ('contact_offset', 0.2, 'within the module'),
])
def test_bad_robot_parameter_is_named_with_value_and_range(field, value, words):
    with pytest.raises(ValueError) as error:
        RobotParams().replace(**{field: value})
    assert field in str(error.value)
    assert words in str(error.value)


@pytest.mark.parametrize('p', [1, 0, -3, 2.5, True])
def test_num_modules_must_be_an_integer_of_at_least_two(p):
    with pytest.raises(ValueError, match='num_modules'):
        RobotParams(num_modules=p)


@pytest.mark.parametrize('field, value', [('omega', 0.0), ('omega', -1.0),
                                          ('winding_angle', 2.0), ('wave_number', 0.0),
                                          ('direction', 0), ('direction', 2)])
def test_bad_gait_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        GaitParams().replace(**{field: value})


def test_friction_zones_lookup_and_validation():
    zones = FrictionZones(x_bounds=(1.0, 2.0), mu_s=(0.8, 0.3, 0.9), mu_k=(0.64, 0.24, 0.72))
    assert zones.lookup(-5.0) == (0.8, 0.64)
    assert zones.lookup(1.0) == (0.3, 0.24)
    assert zones.lookup(2.5) == (0.9, 0.72)
    assert FrictionZones().is_uniform
    with pytest.raises(ValueError, match='one more than'):
        FrictionZones(x_bounds=(1.0,), mu_s=(0.5,), mu_k=(0.4,))
    with pytest.raises(ValueError, match='strictly increasing'):
        FrictionZones(x_bounds=(2.0, 1.0), mu_s=(1, 1, 1), mu_k=(1, 1, 1))
    with pytest.raises(ValueError, match=r'friction_zones.mu_k\[1\]'):
        FrictionZones(x_bounds=(1.0,), mu_s=(0.5, 0.5), mu_k=(0.4, 0.6))


def test_config_file_holds_the_spec_defaults(tmp_path):
    values = load_param_file(default_config_path())
    assert asdict(robot_params_from(values)) == pytest.approx(asdict(RobotParams()), rel=1e-12)
    assert asdict(gait_params_from(values)) == pytest.approx(asdict(GaitParams()), rel=1e-12)
    assert zones_from(values).is_uniform


def test_param_file_errors_are_clear(tmp_path):
    with pytest.raises(ValueError, match='cannot be read'):
        load_param_file(str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('snake_simulator: [unclosed\n')
    with pytest.raises(ValueError, match='not valid YAML'):
        load_param_file(str(bad))
    override = tmp_path / 'o.yaml'
    override.write_text('/**:\n  ros__parameters:\n    num_modules: 20\n'
                        'snake_simulator:\n  ros__parameters:\n    mu_s: 1.0\n    mu_k: 0.8\n')
    robot = robot_params_from(load_param_file(str(override)))
    assert robot.num_modules == 20 and robot.mu_s == 1.0
