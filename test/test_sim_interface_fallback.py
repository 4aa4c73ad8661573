"""
The simulator with and without the simulation interface packages.

Without them it starts and runs, without the standard services and /tf; with them, the
services are there under the node's namespace.
"""

import sys

import pytest
from rclpy.parameter import Parameter

from snake_ros.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

STANDARD = {'/snake_simulator/' + name for name in (
    'get_simulator_features', 'get_simulation_state', 'set_simulation_state',
    'step_simulation', 'reset_simulation', 'get_entity_state', 'set_entity_state')}


def make(context, **overrides):
    params = [Parameter(name, value=value) for name, value in overrides.items()]
    node = SimulatorNode(context=context, parameter_overrides=params)
    for timer in node.timers:
        timer.cancel()
    return node


def services(node):
    """Return the fully qualified names of the node's services, as the graph has them."""
    return {name for name, _ in node.get_service_names_and_types_by_node(
        node.get_name(), node.get_namespace())}


def test_without_interface_packages_the_simulator_runs_without_them(context, monkeypatch):
    for module in ('simulation_interfaces', 'simulation_interfaces.msg',
                   'simulation_interfaces.srv', 'simulation_interfaces.action',
                   'tf2_msgs', 'tf2_msgs.msg'):
        monkeypatch.setitem(sys.modules, module, None)     # import raises ImportError
    node = make(context, real_time_factor=0.0)
    try:
        assert not node.sim_interface.available
        assert node.sim_interface.tf is None
        assert not services(node) & STANDARD
        assert {'/reset_simulation', '/pause_physics', '/unpause_physics'} <= services(node)
        for _ in range(3):
            node.pacer.tick()
        assert node.simulation.t > 0.1
    finally:
        node.destroy_node()


def test_with_interface_packages_the_services_are_under_the_node_namespace(context):
    node = make(context, start_paused=True)
    try:
        assert node.sim_interface.available and node.sim_interface.tf is not None
        assert STANDARD <= services(node)
        assert node.paused
        node.pacer.tick()
        assert node.simulation.t == 0.0          # start_paused: nothing moves
    finally:
        node.destroy_node()
