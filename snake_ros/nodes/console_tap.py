"""
What the console reads of the robot: the parameters it shows, and the robot's shape.

:class:`SimulatorTap` reads them in place, in the robot's own process
(``bringup --console``); ConsoleNode reads the same over the graph otherwise.
"""

import math

from rcl_interfaces.msg import ParameterType

from .sim_parameters import ZONE_PARAMETERS
from ..model.dynamics import module_frames

# The parameters the page shows, per node.
READ = {
    'snake_simulator': ['mu_s', 'mu_k', 'real_time_factor', 'publish_rate', *ZONE_PARAMETERS],
    'snake_gait': ['omega'],
    'snake_adaptation': ['enabled', 'strategy'],
}


def parameter_value(msg):
    """Python value of an rcl_interfaces ParameterValue (None when not set)."""
    kind = msg.type
    return {
        ParameterType.PARAMETER_BOOL: lambda: bool(msg.bool_value),
        ParameterType.PARAMETER_INTEGER: lambda: int(msg.integer_value),
        ParameterType.PARAMETER_DOUBLE: lambda: float(msg.double_value),
        ParameterType.PARAMETER_STRING: lambda: str(msg.string_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: [float(v) for v in msg.double_array_value],
    }.get(kind, lambda: None)()


class SimulatorTap:
    """
    The robot's state read in its own process (``bringup --console``), from its nodes.

    A read takes the simulator's lock (held by its tick for at most one tick budget)
    only to copy t, the pose and the joint angles; the shape is computed outside it.
    The simulator does nothing for the console: nothing to publish, nothing to fill.
    """

    def __init__(self, nodes):
        self.nodes = {node.get_name(): node for node in nodes}
        simulator = self.nodes['snake_simulator']
        self._pacer = simulator.pacer
        self._sim_interface = simulator.sim_interface

    def read(self, shape=True):
        """Return (sim time s, body points, wheel centres); no points unless ``shape``."""
        pacer = self._pacer
        with pacer.lock:
            sim = pacer.sim
            t = sim.t
            if not shape:
                return t, None, None
            pose, q, robot = sim.pose, sim.q.copy(), sim.robot
        return (t, *shape_points(pose, q, robot.module_length, robot.contact_offset))

    def parameters(self):
        """{name: value} of READ from the nodes of this process, as their services give."""
        values = {}
        for node_name, names in READ.items():
            node = self.nodes.get(node_name)
            if node is not None:
                for parameter in node.get_parameters(names):
                    values[parameter.name] = parameter_value(parameter.get_parameter_value())
        return values

    def ranges(self):
        """{name: [from, to]} of the READ parameters that have a range, per node."""
        return {node_name: parameter_ranges(self.nodes[node_name].describe_parameters(names))
                for node_name, names in READ.items() if node_name in self.nodes}

    def state(self):
        """Return the simulator's SimulationState value now."""
        return self._sim_interface.state()


def shape_points(pose, q, module_length, contact_offset):
    """
    Return the robot as the ``markers`` topic draws it: body and wheels, [x, y] lists (m).

    The body runs through the module frames' origins P_1..P_p (P_1 is the nose) and ends
    one module length behind P_p; the wheels are the module centres G_j.
    """
    origins, headings, centres = module_frames(pose, q, module_length, contact_offset)
    x, y = origins[-1].tolist()
    heading = float(headings[-1])
    tail = [x + module_length * math.cos(heading), y + module_length * math.sin(heading)]
    body = [[round(x, 4), round(y, 4)] for x, y in [*origins.tolist(), tail]]
    wheels = [[round(x, 4), round(y, 4)] for x, y in centres.tolist()]
    return body, wheels


def parameter_ranges(descriptors):
    """{name: [from, to]} of the descriptors (rcl_interfaces ParameterDescriptor) with a range."""
    ranges = {}
    for descriptor in descriptors:
        for span in list(descriptor.floating_point_range) + list(descriptor.integer_range):
            ranges[descriptor.name] = [span.from_value, span.to_value]
    return ranges
