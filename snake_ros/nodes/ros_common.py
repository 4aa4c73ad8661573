"""
The node base class of the snake_ros nodes: SnakeNode.

A bad start-up value is refused in one line (SnakeNode); the parameters themselves
come from the tables of ``snake_ros.nodes.parameters``.
"""

import math
from typing import Optional

from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node


# ---------------------------------------------------------------- node base


_TYPE_TEXT = {
    ParameterType.PARAMETER_BOOL: 'true or false',
    ParameterType.PARAMETER_INTEGER: 'an integer',
    ParameterType.PARAMETER_DOUBLE: 'a number',
    ParameterType.PARAMETER_STRING: 'a string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'a byte array',
    ParameterType.PARAMETER_BOOL_ARRAY: 'a list of true/false',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'a list of integers',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'a list of numbers',
    ParameterType.PARAMETER_STRING_ARRAY: 'a list of strings',
}


def coerce_integer(parameter, declared_type: int):
    """
    Return ``parameter`` with an integer (array) value turned into a double (array).

    That happens when the parameter is declared as a double (array): a ROS user writes
    ``mu_s: 1`` and means 1.0.  Anything else is returned as it is.
    """
    from rclpy.parameter import Parameter
    kind = parameter.type_
    if declared_type == ParameterType.PARAMETER_DOUBLE and kind == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if (declared_type == ParameterType.PARAMETER_DOUBLE_ARRAY
            and kind == Parameter.Type.INTEGER_ARRAY):
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                         [float(v) for v in parameter.value])
    return parameter


def descriptor_reason(parameter, declared_type: int, descriptor) -> Optional[str]:
    """
    Say why ``parameter`` (a start-up override) does not fit its declared type and range.

    The reason is one line naming it, its value and what is allowed; None if it fits.
    """
    from rclpy.parameter import Parameter
    name, value = parameter.name, parameter.value
    allowed = descriptor.additional_constraints
    if parameter.type_ == Parameter.Type.NOT_SET:
        return None
    if declared_type not in (None, ParameterType.PARAMETER_NOT_SET) and \
            parameter.type_.value != declared_type:
        text = f'{name}={value!r} is not allowed: must be {_TYPE_TEXT.get(declared_type, "?")}'
        return f'{text}, allowed {allowed}' if allowed else text
    if parameter.type_ == Parameter.Type.DOUBLE:
        number = float(value)
        if not math.isfinite(number):
            return f'{name}={value!r} is not finite' + (f'; allowed {allowed}' if allowed
                                                        else '')
        for bounds in descriptor.floating_point_range:
            if not bounds.from_value <= number <= bounds.to_value:
                return f'{name}={value!r} is out of range; allowed {allowed}'
    if parameter.type_ == Parameter.Type.INTEGER:
        for bounds in descriptor.integer_range:
            if not bounds.from_value <= value <= bounds.to_value or (
                    bounds.step > 1 and (value - bounds.from_value) % bounds.step):
                step = f' in steps of {bounds.step}' if bounds.step > 1 else ''
                return f'{name}={value!r} is out of range; allowed {allowed}{step}'
    return None


class SnakeNode(Node):
    """
    An rclpy Node whose declared parameters take start-up values the way a ROS user expects.

    - an integer given for a double parameter (``-p mu_s:=1``, ``mu_s: 1`` in a
      parameter file, ``ros2 param set ... mu_s 1``) is taken as that double;
    - a start-up value of the wrong type or outside the descriptor's range raises
      ValueError with one line naming the parameter, the value and the allowed range
      (rclpy's own exception says it in a sentence that ends the traceback);
    - ``defaults`` ({name: value}, e.g. bringup's config/snake.yaml) replace the declared
      defaults, and any start-up value (command line, parameter file) wins over them;
    - :meth:`unknown_parameters` names each start-up value that the node did not declare
      (``ros_process.unknown_parameter_warnings`` reports them with the nearest name).

    The start-up values come through rclpy's public API: with
    ``automatically_declare_parameters_from_overrides`` the Node constructor hands every
    one of them to ``declare_parameters``, which keeps them here instead; each is given
    back, checked and converted, when the node declares that parameter.
    """

    def __init__(self, node_name, *, defaults=None, **kwargs):
        self._startup_values = None
        self._captured = {}
        kwargs['automatically_declare_parameters_from_overrides'] = True
        super().__init__(node_name, **kwargs)
        # (use_sim_time and the like: rclpy declared them itself, with their values)
        self._startup_values = {name: value for name, value in self._captured.items()
                                if not self.has_parameter(name)}
        self._defaults = dict(defaults or {})

    def declare_parameters(self, namespace, parameters, ignore_override=False):
        from rclpy.parameter import Parameter
        if self._startup_values is None:        # the constructor's start-up values
            if namespace or not ignore_override:
                return super().declare_parameters(namespace, parameters, ignore_override)
            for name, value, _ in parameters:
                self._captured[name] = value
            return []
        if ignore_override:
            return super().declare_parameters(namespace, parameters, ignore_override)
        entries = []
        for entry in parameters:
            entry = tuple(entry)
            name = f'{namespace}.{entry[0]}' if namespace else entry[0]
            value = self._startup_values.pop(name, None)
            if value is None:
                value = self._defaults.get(name)
            if value is None or len(entry) < 2:
                entries.append(entry)
                continue
            descriptor = entry[2] if len(entry) > 2 else ParameterDescriptor()
            second = entry[1]
            if isinstance(second, Parameter.Type):
                declared = second.value
            elif descriptor.dynamic_typing:
                declared = None
            else:
                declared = Parameter.Type.from_parameter_value(second).value
            try:
                given = Parameter(name, value=value)
            except TypeError as error:
                raise ValueError(f'{name}={value!r} is not allowed: {error}') from None
            if declared is not None:
                given = coerce_integer(given, declared)
            reason = descriptor_reason(given, declared, descriptor)
            if reason:
                raise ValueError(reason)
            value = given.value
            if isinstance(second, Parameter.Type) and not len(value):
                value = second          # an empty array: declared by its type, unset
            entries.append((entry[0], value, descriptor))
        return super().declare_parameters(namespace, entries, ignore_override=True)

    def unknown_parameters(self) -> list:
        """Return the names of the start-up values that the node did not declare (ignored)."""
        return sorted(self._startup_values or {})

    def set_parameters(self, parameter_list):
        return super().set_parameters(self._integers_as_doubles(parameter_list))

    def set_parameters_atomically(self, parameter_list):
        return super().set_parameters_atomically(self._integers_as_doubles(parameter_list))

    def _integers_as_doubles(self, parameters):
        """
        Return integer values for declared double (array) parameters as doubles.

        The parameter services (``ros2 param set``) come through the two methods above.
        """
        result = []
        for parameter in parameters:
            if not self.has_parameter(parameter.name):
                result.append(parameter)
                continue
            descriptor = self.describe_parameter(parameter.name)
            if not descriptor.dynamic_typing:
                parameter = coerce_integer(parameter, descriptor.type)
            result.append(parameter)
        return result


__all__ = [
    'SnakeNode', 'coerce_integer', 'descriptor_reason',
]
