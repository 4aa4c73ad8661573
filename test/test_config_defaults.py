"""
config/snake.yaml against the nodes' declared parameters and the one source of defaults.

Every default lives in a parameter dataclass of snake_ros.model.params; the nodes
declare their parameters with those defaults, and config/snake.yaml may only repeat
them or change them on purpose (OVERRIDES).  The nodes are built in this process.
"""

import math
import pathlib

import pytest
from rclpy.parameter import Parameter

from snake_ros.model.params import AdaptationParams
from snake_ros.model.params import default_module_inertia
from snake_ros.model.params import FrictionZones
from snake_ros.model.params import GaitNodeParams
from snake_ros.model.params import GaitParams
from snake_ros.model.params import read_yaml
from snake_ros.model.params import RobotParams
from snake_ros.nodes.adaptation_node import AdaptationNode
from snake_ros.nodes.gait_node import GaitNode
from snake_ros.nodes.ros_common import coerce_integer, descriptor_reason
from snake_ros.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

CONFIG = pathlib.Path(__file__).resolve().parent.parent / 'config' / 'snake.yaml'
NODES = {'snake_simulator': SimulatorNode, 'snake_gait': GaitNode,
         'snake_adaptation': AdaptationNode}
# The dataclasses each node takes its defaults from.
SOURCES = {
    'snake_simulator': (RobotParams(), FrictionZones()),
    'snake_gait': (GaitParams(), RobotParams(), GaitNodeParams()),
    'snake_adaptation': (AdaptationParams(),),
}
# The '/**' section (the geometry) is for the nodes that use it.
COMMON_USERS = ('snake_simulator', 'snake_gait')
# Values of config/snake.yaml that differ from the defaults on purpose.
OVERRIDES = {('snake_adaptation', 'strategy'): 'ground_adaptive'}
ROS_PARAMETERS = ('use_sim_time',)    # rclpy's own, no dataclass field


def _flatten(tree, prefix=''):
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _sections():
    document = read_yaml(str(CONFIG), 'config')
    common = _flatten(document['/**']['ros__parameters'])
    for section in NODES:
        values = _flatten(document[section]['ros__parameters'])
        yield section, ({**common, **values} if section in COMMON_USERS else values)


def _source_default(section, key):
    """Return the dataclass default of ``key`` for the node of ``section`` (KeyError if none)."""
    name = key.split('.', 1)[1] if key.startswith('friction_zones.') else key
    for source in SOURCES[section]:
        if key.startswith('friction_zones.') != isinstance(source, FrictionZones):
            continue
        if name in source.__dataclass_fields__:
            return getattr(source, name)
    raise KeyError(f'{section}: {key} has no dataclass default')


def _normal(value):
    """Arrays as tuples of floats (an unset array parameter is the empty one)."""
    if value is None or isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return tuple(float(v) for v in (value if value is not None else ()))
    return value


@pytest.mark.parametrize('section, values', list(_sections()), ids=lambda v: str(v)[:20])
def test_config_keys_are_declared_in_range_and_defaults_have_one_source(make_node, section,
                                                                        values):
    node = make_node(NODES[section], stop_timer=False)
    for key, value in values.items():
        assert node.has_parameter(key), f'{section}: config key {key} is not a parameter'
        descriptor = node.describe_parameter(key)
        parameter = coerce_integer(Parameter(key, value=value), descriptor.type) \
            if not (isinstance(value, list) and not value) else None
        if parameter is not None:
            assert descriptor_reason(parameter, descriptor.type, descriptor) is None, (
                section, key, value)
        if key in ROS_PARAMETERS:
            continue
        source = _source_default(section, key)
        # The node declares the dataclass default ...
        assert _normal(node.get_parameter(key).value) == _normal(source), (section, key)
        # ... and the config repeats it exactly, unless it changes it on purpose.
        expected = OVERRIDES.get((section, key), source)
        assert _normal(value) == _normal(expected), (section, key, value, source)
    for (override_section, key), value in OVERRIDES.items():
        if override_section == section:
            assert values[key] == value and value != _source_default(section, key)


@pytest.mark.parametrize('section, values', list(_sections()), ids=lambda v: str(v)[:20])
def test_nodes_start_with_the_config_values(make_node, section, values):
    overrides = {key: value for key, value in values.items()
                 if not (isinstance(value, list) and not value)}
    node = make_node(NODES[section], stop_timer=False, **overrides)
    for key, value in overrides.items():
        assert node.get_parameter(key).value == pytest.approx(value), (section, key)


def test_default_inertia_is_the_uniform_module_about_its_origin():
    robot = RobotParams()
    assert robot.module_inertia == default_module_inertia(robot.module_mass,
                                                          robot.module_length)
    assert default_module_inertia(0.3, 0.2) == pytest.approx(0.3 * 0.2 ** 2 / 3)


def test_dataclass_ranges_refuse_bad_values_naming_field_value_and_range():
    with pytest.raises(ValueError, match=r'omega_min = 0.0 is not allowed: must be in \(0, '):
        GaitNodeParams(omega_min=0.0)
    with pytest.raises(ValueError, match=r'horizon = 0.1 is not allowed: .*publish_period'):
        GaitNodeParams(horizon=0.1)
    with pytest.raises(ValueError, match=r'omega = 60.0 is not allowed: must be in \[0.01, '):
        GaitNodeParams().check_omega(60.0)
    with pytest.raises(ValueError, match=r'omega_start = 0.1 is not allowed'):
        AdaptationParams(omega_start=0.1)
    with pytest.raises(ValueError, match='gait_timeout = nan'):
        AdaptationParams(gait_timeout=math.nan)
