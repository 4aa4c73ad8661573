"""
The machinery of the parameter tables: a row, a table, a node's parameters.

The tables themselves (one per node) are in ``snake_ros.nodes.parameters``. A row
(``Param``) gives a parameter's name, type, default, unit, range, live or read-only and
description; it says why a value cannot be (``reason``) and makes the rcl_interfaces
descriptor (``descriptor``). ``NodeParameters`` declares a table on a node, checks every
set against it and logs every accepted change once, at info. No rclpy at import time.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional

from ..model.validation import count_reason
from ..model.validation import interval_text
from ..model.validation import range_reason

KINDS = ('double', 'integer', 'bool', 'string', 'double[]', 'string[]')


@dataclass(frozen=True)
class Param:
    """
    One row of a node's parameter table.

    ``low``/``high`` bound a number (both or neither); ``low_open`` makes the lower
    bound exclusive (the descriptor, which can only say closed, keeps it and the
    on-set callback refuses it); ``zero_ok`` also allows 0 below ``low`` (e.g. 0 = as
    fast as possible). ``choices`` lists the allowed integers or strings. ``note``
    says in words what the node checks beyond the row (``<= mu_s``).
    """

    name: str
    kind: str
    default: object
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    zero_ok: bool = False
    choices: tuple = ()
    live: bool = False
    note: str = ''

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: type {self.kind!r} is not one of {KINDS}')
        if (self.low is None) != (self.high is None):
            raise ValueError(f'{self.name}: give both low and high, or neither')

    def allowed(self) -> str:
        """Return what is allowed, in words: ``(0, 10] (m)``, ``0 or [0.001, 1000]``."""
        if self.choices:
            return 'one of ' + ', '.join(str(c) for c in self.choices)
        if self.low is None:
            return ''
        if self.kind == 'integer':
            text = f'[{int(self.low)}, {int(self.high)}]'
        else:
            text = interval_text(self.low, self.high, self.low_open)
        return f'0 or {text}' if self.zero_ok else text

    def reason(self, value) -> Optional[str]:
        """Say why ``value`` cannot be this parameter's value, or return None."""
        name, kind = self.name, self.kind
        if kind == 'double':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{name} = {value!r} is not allowed: must be a number'
            if self.zero_ok and value == 0.0:
                return None
            reason = range_reason(name, value, self.low, self.high, low_open=self.low_open,
                                  units=self.unit)
            if reason and self.zero_ok:
                return f'{name} = {value!r} is not allowed: must be {self.allowed()}' + (
                    f' ({self.unit})' if self.unit else '')
            return reason
        if kind == 'integer':
            if self.choices:
                if isinstance(value, bool) or value not in self.choices:
                    return f'{name} = {value!r} is not allowed: must be {self.allowed()}'
                return None
            if self.low is None:
                return count_reason(name, value, -2 ** 63)
            return count_reason(name, value, int(self.low), int(self.high))
        if kind == 'bool':
            if not isinstance(value, bool):
                return f'{name} = {value!r} is not allowed: must be true or false'
            return None
        if kind == 'string':
            if not isinstance(value, str):
                return f'{name} = {value!r} is not allowed: must be a string'
            if self.choices and value not in self.choices:
                return f'{name} = {value!r} is not allowed: must be {self.allowed()}'
            return None
        items = [] if value is None else value
        if isinstance(items, (str, bytes, bool, int, float)) or not hasattr(items, '__iter__'):
            return f'{name} = {value!r} is not allowed: must be an array of ' + (
                'strings' if kind == 'string[]' else 'numbers')
        if kind == 'string[]':
            if not all(isinstance(v, str) for v in items):
                return f'{name} = {value!r} is not allowed: must be an array of strings'
            return None
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in items):
            return f'{name} = {value!r} is not allowed: must be an array of numbers'
        return None

    def descriptor(self, bounds: Optional[tuple] = None):
        """
        Return the rcl_interfaces ParameterDescriptor of this row.

        ``bounds`` (low, high) narrows a double's FloatingPointRange to the range in
        force (the gait's omega: omega_min to omega_max, read-only both).
        """
        from rcl_interfaces.msg import FloatingPointRange
        from rcl_interfaces.msg import IntegerRange
        from rcl_interfaces.msg import ParameterDescriptor
        from rcl_interfaces.msg import ParameterType
        types = {'double': ParameterType.PARAMETER_DOUBLE,
                 'integer': ParameterType.PARAMETER_INTEGER,
                 'bool': ParameterType.PARAMETER_BOOL,
                 'string': ParameterType.PARAMETER_STRING,
                 'double[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
                 'string[]': ParameterType.PARAMETER_STRING_ARRAY}
        description = f'{self.description} [{self.unit}]' if self.unit else self.description
        constraints = '; '.join(text for text in (self.allowed(), self.note) if text)
        descriptor = ParameterDescriptor(
            type=types[self.kind], description=description, read_only=not self.live,
            additional_constraints=constraints)
        if self.kind.endswith('[]') and not self.default:
            # Dynamic typing: rclpy cannot type an empty default, and `ros2 param set`
            # sends [] as a bool array and [0, 1] as an integer array; the row's check
            # accepts any list of the row's kind, or an empty one, and refuses the rest.
            descriptor.type = ParameterType.PARAMETER_NOT_SET
            descriptor.dynamic_typing = True
        elif self.kind == 'double' and self.low is not None:
            low, high = bounds or (0.0 if self.zero_ok else self.low, self.high)
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
        elif self.kind == 'integer' and self.choices:
            low, high = min(self.choices), max(self.choices)
            step = high - low if len(self.choices) == 2 else 1
            descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=step)]
        elif self.kind == 'integer' and self.low is not None:
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.low), to_value=int(self.high), step=1)]
        return descriptor

    def declared_default(self):
        """Return the default as declare_parameter takes it (None for a dynamic array)."""
        if self.kind.endswith('[]'):
            return list(self.default) if self.default else None
        return self.default


@dataclass(frozen=True)
class Table:
    """The parameter table of one node: rows in declaration order and cross-checks."""

    node: str
    rows: tuple
    # Each check takes the full set of values (defaults, then what is given) and says
    # what is wrong with their combination, or returns None.
    checks: tuple = ()
    bounds: Mapping = field(default_factory=dict)

    def __post_init__(self):
        names = [row.name for row in self.rows]
        if len(set(names)) != len(names):
            raise ValueError(f'{self.node}: a parameter is listed twice')

    @property
    def names(self) -> tuple:
        return tuple(row.name for row in self.rows)

    def row(self, name: str) -> Optional[Param]:
        return next((row for row in self.rows if row.name == name), None)

    def defaults(self) -> dict:
        return {row.name: row.default for row in self.rows}

    def reason(self, changes: Mapping, current: Optional[Mapping] = None) -> Optional[str]:
        """
        Say why ``changes`` cannot be set over ``current`` (default: the defaults).

        Each changed value is checked against its row, then the checks run on the
        combined values. Names of no row (use_sim_time, ...) are left alone.
        """
        for name, value in changes.items():
            row = self.row(name)
            if row is not None:
                reason = row.reason(value)
                if reason:
                    return reason
        values = dict(self.defaults() if current is None else current)
        values.update(changes)
        for check in self.checks:
            reason = check(values)
            if reason:
                return reason
        return None

    def declare(self, node, defaults: Optional[Mapping[str, Callable]] = None) -> dict:
        """
        Declare every row on ``node``; return the values in force.

        ``defaults`` maps a name to a function of the values declared so far that
        gives its default (module_inertia follows the mass and length); the table's
        ``bounds`` map a name to a function of them that gives its descriptor's range.
        """
        values = {}
        for row in self.rows:
            default = row.declared_default()
            if defaults and row.name in defaults:
                default = defaults[row.name](values)
            bounds = self.bounds[row.name](values) if row.name in self.bounds else None
            values[row.name] = node.declare_parameter(
                row.name, default, row.descriptor(bounds)).value
        return values

    def markdown(self) -> str:
        """Return the table as a Markdown table (the docs' copy is generated from this)."""
        lines = [f'### {self.node}', '',
                 '| name | type | default | unit | range | live | description |',
                 '|---|---|---|---|---|---|---|']
        for row in self.rows:
            allowed = '; '.join(text for text in (row.allowed(), row.note) if text)
            cells = (f'`{row.name}`', row.kind, value_text(row.default), row.unit,
                     allowed, 'live' if row.live else 'read-only', row.description)
            lines.append('| ' + ' | '.join(str(c).replace('|', '\\|') for c in cells) + ' |')
        return '\n'.join(lines) + '\n'


def value_text(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.10g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(value_text(v) for v in value) + ']'
    if isinstance(value, str):
        return f"'{value}'" if value else "''"
    return str(value)


# ----------------------------------------------------------------- in a node

class NodeParameters:
    """
    A node's parameters from its table: declared, checked on every set, changes logged.

    ``check(changes, current)`` may add the node's own reasons (what needs the running
    node: the publish period in force, the robot model). With ``declare`` false the
    node has declared the table already (``Table.declare``). Every accepted change is
    logged once, at info, except those the node makes itself inside ``quiet()``.
    """

    def __init__(self, node, table: Table, check: Optional[Callable] = None,
                 defaults: Optional[Mapping[str, Callable]] = None, declare: bool = True):
        self._node = node
        self._table = table
        self._check = check
        self._quiet = False
        self.values = table.declare(node, defaults) if declare else self.current()
        reason = table.reason({}, self.values)
        if reason:
            raise ValueError(reason)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._log)

    def current(self) -> dict:
        return {name: self._node.get_parameter(name).value for name in self._table.names}

    @contextlib.contextmanager
    def quiet(self):
        """Set parameters without the info line (a command the node turns into one)."""
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False

    def _validate(self, parameters):
        from rcl_interfaces.msg import SetParametersResult
        changes = {p.name: p.value for p in parameters if self._table.row(p.name)}
        current = self.current()
        reason = self._table.reason(changes, current) if changes else None
        if reason is None and self._check is not None:
            reason = self._check(changes, current)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _log(self, parameters):
        if self._quiet:
            return
        for parameter in parameters:
            row = self._table.row(parameter.name)
            unit = f' {row.unit}' if row is not None and row.unit else ''
            self._node.get_logger().info(
                f'parameter {parameter.name} = {value_text(parameter.value)}{unit}')
