"""Helpers shared by the snake_ros nodes: parameter descriptors, results, time,
serialized message templates and main().

Nothing here knows about the robot; the nodes use these so that every parameter is
declared the same way (description with units, range, read-only) and every
executable ends the same way (the demos' shutdown block, made safe against the
shutdown races seen here: exit code 0 on SIGINT, SIGTERM and SIGHUP, see "main()"
below), and refuses a bad start-up in one line (spin_node, SnakeNode).
"""

import math
import os
import sys
import threading
from typing import Callable, Optional, Sequence


# Stop signals (SIGINT, SIGTERM, SIGHUP): the state and the handler live in
# snake_ros.nodes.stop_signals, which has no rclpy, so that the entry points
# (snake_ros.entry) install them before the slow imports; start_ros() below acts on
# them once rclpy is up.
from .stop_signals import _STOP  # noqa: I100
from .stop_signals import hold_stop_signals
from .stop_signals import STOP_SIGNALS

from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.context import Context
from rclpy.exceptions import NotInitializedException
from rclpy.executors import Executor
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

# ---------------------------------------------------------------- descriptors


def _describe(description: str, units: str) -> str:
    return f'{description} [{units}]' if units else description


def float_descriptor(
    description: str,
    units: str = '',
    *,
    from_value: Optional[float] = None,
    to_value: Optional[float] = None,
    step: float = 0.0,
    read_only: bool = False,
    constraints: str = '',
) -> ParameterDescriptor:
    """Descriptor of a double parameter.

    ``from_value``/``to_value`` give a closed FloatingPointRange that rclpy itself
    enforces (it also refuses NaN). Give both or neither; open or exclusive bounds
    (e.g. ``> 0``) go in ``constraints`` and must be checked by the node's
    on-set callback.
    """
    descriptor = ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=_describe(description, units),
        read_only=read_only,
    )
    if (from_value is None) != (to_value is None):
        raise ValueError('float_descriptor: give both from_value and to_value, or neither')
    if from_value is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(from_value), to_value=float(to_value), step=float(step))]
        bounds = f'[{from_value:g}, {to_value:g}]'
        constraints = f'{bounds}; {constraints}' if constraints else bounds
    descriptor.additional_constraints = constraints
    return descriptor


def int_descriptor(
    description: str,
    units: str = '',
    *,
    from_value: Optional[int] = None,
    to_value: Optional[int] = None,
    step: int = 1,
    read_only: bool = False,
    constraints: str = '',
) -> ParameterDescriptor:
    """Descriptor of an integer parameter with an optional closed IntegerRange."""
    descriptor = ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER,
        description=_describe(description, units),
        read_only=read_only,
    )
    if (from_value is None) != (to_value is None):
        raise ValueError('int_descriptor: give both from_value and to_value, or neither')
    if from_value is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=int(from_value), to_value=int(to_value), step=int(step))]
        bounds = f'[{from_value}, {to_value}]'
        constraints = f'{bounds}; {constraints}' if constraints else bounds
    descriptor.additional_constraints = constraints
    return descriptor


def bool_descriptor(description: str, *, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of a boolean parameter."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_BOOL, description=description, read_only=read_only)


def string_descriptor(
    description: str, *, read_only: bool = False, constraints: str = '',
) -> ParameterDescriptor:
    """Descriptor of a string parameter; list the allowed values in ``constraints``."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_STRING, description=description,
        read_only=read_only, additional_constraints=constraints)


def double_array_descriptor(
    description: str, units: str = '', *, read_only: bool = False, constraints: str = '',
) -> ParameterDescriptor:
    """Descriptor of a double-array parameter.

    Declare such a parameter with ``node.declare_parameter(name,
    Parameter.Type.DOUBLE_ARRAY, descriptor)`` when its default is empty: rclpy
    cannot infer a type from ``[]``. Read it back with :func:`double_array_value`.
    """
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE_ARRAY,
        description=_describe(description, units),
        read_only=read_only, additional_constraints=constraints)


def double_array_value(value) -> tuple:
    """Value of a double-array parameter as a tuple of floats (unset/None -> ())."""
    if value is None:
        return ()
    return tuple(float(v) for v in value)


# ---------------------------------------------------------------- results


def accept() -> SetParametersResult:
    """A successful SetParametersResult."""
    return SetParametersResult(successful=True)


def reject(reason: str) -> SetParametersResult:
    """A refused SetParametersResult; ``reason`` names parameter, value and allowed range."""
    return SetParametersResult(successful=False, reason=reason)


# ---------------------------------------------------------------- time


def time_msg(seconds: float) -> TimeMsg:
    """builtin_interfaces/Time for ``seconds`` >= 0 (nanosecond rounding)."""
    nanoseconds = int(round(float(seconds) * 1e9))
    if nanoseconds < 0:
        raise ValueError(f'time_msg: seconds={seconds!r} must be >= 0')
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def duration_msg(seconds: float) -> DurationMsg:
    """builtin_interfaces/Duration for ``seconds`` (may be negative, as the message allows)."""
    nanoseconds = int(round(float(seconds) * 1e9))
    return DurationMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces Time or Duration message."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


# ---------------------------------------------------------------- serialized messages


class SerializedTemplate:
    """A message serialized once, whose numeric fields are then rewritten in place.

    For topics published at a high rate (the simulator's state): writing a few
    numbers into a ready CDR buffer and publishing the bytes costs ~2-5 us, building
    and converting a message ~15-25 us (measured with an Odometry).

    ``fields`` maps a name to (dtype, paths): dtype '<f8' (float64) or '<i4' (int32,
    also used for the uint32 nanosec of a stamp, which is < 2^31), and the attribute
    paths (``'header.stamp.sec'``, ``'poses[3].position.x'``) of that many numbers,
    which must lie back to back in the serialized message (one numpy view each; e.g.
    the 9 doubles of JointState.position, or x, y of a Point). Every sequence in
    ``msg`` keeps its length: that is what fixes the layout.

    The offsets are found by serializing ``msg`` with a distinct random value in
    each field, and the template is checked once, by deserializing it with test
    values. If anything is unexpected (another rmw's encoding, a field that is not
    where it should be), the template falls back to filling and returning the
    message itself (slower, same content); ``fallback_reason`` then says why.
    """

    def __init__(self, msg, fields):
        self.msg_type = type(msg)
        self._msg = msg
        self._fields = dict(fields)
        self.fallback_reason = None
        try:
            self._views, self.buffer = self._build()
        except ValueError as error:
            import numpy as np
            self.fallback_reason = str(error)
            self.buffer = None
            self._views = {name: np.zeros(len(paths), dtype=dtype)
                           for name, (dtype, paths) in self._fields.items()}

    def _build(self):
        from rclpy.serialization import deserialize_message, serialize_message
        import random
        import struct
        import numpy as np

        msg, fields = self._msg, self._fields
        rng = random.Random(20240501)
        probe = copy_message(msg)
        patterns = {}
        for name, (dtype, paths) in fields.items():
            values = [_random_value(rng, dtype, struct) for _ in paths]
            for path, value in zip(paths, values):
                _set_path(probe, path, value)
            patterns[name] = (dtype, values)
        data = serialize_message(probe)
        template = serialize_message(msg)
        if len(template) != len(data):
            raise ValueError('the serialized size depends on the values')
        buffer = bytearray(template)
        views = {}
        for name, (dtype, values) in patterns.items():
            raw = np.array(values, dtype=dtype).tobytes()
            offset = data.find(raw)
            if offset < 0 or data.find(raw, offset + 1) >= 0:
                raise ValueError(f'field {name!r} is not found exactly once in the serialized '
                                 'message')
            views[name] = np.frombuffer(buffer, dtype=dtype, count=len(values), offset=offset)
        # Self-check: test values written through the views must read back as a message.
        expected = copy_message(msg)
        for index, (name, (dtype, paths)) in enumerate(fields.items()):
            test = [(index * 37 + k) % 1000 + (0.25 if dtype == '<f8' else 0)
                    for k in range(len(paths))]
            views[name][:] = test
            for path, value in zip(paths, test):
                _set_path(expected, path, float(value) if dtype == '<f8' else int(value))
        if deserialize_message(bytes(buffer), self.msg_type) != expected:
            raise ValueError('self-check failed: the message read back differs')
        buffer[:] = template
        return views, buffer

    @property
    def serialized(self) -> bool:
        """True when data() returns serialized bytes (the fast path)."""
        return self.buffer is not None

    def view(self, name):
        """Writable numpy view of field ``name`` (inside the buffer on the fast path)."""
        return self._views[name]

    def data(self):
        """The message as it stands, for Publisher.publish: bytes, or the message."""
        if self.buffer is not None:
            return bytes(self.buffer)
        for name, (dtype, paths) in self._fields.items():
            cast = float if dtype == '<f8' else int
            for path, value in zip(paths, self._views[name].tolist()):
                _set_path(self._msg, path, cast(value))
        return self._msg


def copy_message(msg):
    """A deep copy of a ROS message (via serialization)."""
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(msg), type(msg))


def _random_value(rng, dtype, struct):
    """A value whose bytes are all non-zero, so that it cannot be mistaken for padding."""
    while True:
        if dtype == '<f8':
            raw = bytes(rng.randrange(1, 256) for _ in range(8))
            value = struct.unpack('<d', raw)[0]
            if math.isfinite(value) and 1e-300 < abs(value) < 1e300:
                return value
        else:
            raw = bytes(rng.randrange(1, 256) for _ in range(3)) + bytes([rng.randrange(1, 128)])
            return struct.unpack('<i', raw)[0]


def _set_path(msg, path, value):
    target = msg
    parts = path.split('.')
    for part in parts[:-1]:
        target = _get_part(target, part)
    last = parts[-1]
    if '[' in last:
        name, index = last[:-1].split('[')
        sequence = getattr(target, name)
        sequence[int(index)] = value
    else:
        setattr(target, last, value)


def _get_part(target, part):
    if '[' in part:
        name, index = part[:-1].split('[')
        return getattr(target, name)[int(index)]
    return getattr(target, part)


# ---------------------------------------------------------------- main()
#
# SIGINT, SIGTERM and SIGHUP end every executable with exit code 0.  rclpy's own handlers
# (SignalHandlerOptions.ALL) were seen to fail here in two ways under load: their
# thread wakes the executors first and shuts the context down afterwards, so an
# executor with nothing else to do can test the context, find it still ok, and wait
# again for good (the gait ignored a SIGTERM); and that shutdown does not take
# rclpy's context lock, so the try_shutdown() of the demos' block can run into it
# ("rcl_shutdown already called").  So the executables use their own handlers
# (rclpy.init with SignalHandlerOptions.NO; stop_signals.hold_stop_signals, which the
# entry points call before any slow import, or start_ros at the latest): a watcher thread,
# woken at once through signal.set_wakeup_fd whatever the main thread is doing,
# shuts the context down through rclpy's Context.try_shutdown, under rclpy's lock,
# whose on-shutdown callbacks then wake every executor; spin() ends with
# ExternalShutdownException.  A signal that lands before rclpy.init is noted and
# acted upon as soon as the context exists.
#
# A callback that is running when the context goes down may fail inside rclpy
# (RCLError from publish, "Unable to convert call argument" from take_message,
# InvalidHandle, NotInitializedException from a node still being built): such
# errors are part of the shutdown and are swallowed, but only once a stop was
# requested or the context is no longer ok.  Any other error propagates, so the
# exit code is non-zero and the traceback says why; a refused start-up parameter
# (ValueError, rclpy's ParameterException) ends the process with one line instead.

SHUTDOWN_RACE_ERRORS = (RuntimeError, NotInitializedException)   # RCLError, InvalidHandle


def _watch_stop_signals(context: Context, read_fd: int) -> None:
    """Thread: shut ``context`` down when a stop-signal byte comes through the pipe."""
    while True:
        try:
            data = os.read(read_fd, 64)
        except OSError:
            return
        if not data:
            return
        if any(byte in STOP_SIGNALS for byte in data):
            _STOP.requested.set()
            try:
                try_shutdown(context)
            except Exception as error:      # noqa: B902 - a thread; the next signal retries
                sys.stderr.write(f'[snake_ros] shutdown on signal failed: {error!r}\n')


def start_ros(args: Optional[Sequence[str]] = None) -> Context:
    """rclpy.init for an executable with this module's stop-signal handling.

    Returns the (default) context. Must run on the main thread for the handlers; on
    another thread it falls back to rclpy's own handlers.
    """
    if not hold_stop_signals():
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.ALL)
        return rclpy.get_default_context()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    if _STOP.watcher is None:
        _STOP.watcher = threading.Thread(
            target=_watch_stop_signals, args=(context, _STOP.read_fd),
            name='stop_signals', daemon=True)
        _STOP.watcher.start()
    if _STOP.requested.is_set():       # a signal came before the context existed
        try_shutdown(context)
    return context


def stopping(context: Context) -> bool:
    """True once a stop signal asked this process to stop or ``context`` is shut down."""
    return _STOP.requested.is_set() or not context.ok()


def try_shutdown(context: Context) -> None:
    """Shut ``context`` down unless it already is; tolerates another shutdown racing it."""
    try:
        context.try_shutdown()
    except _rclpy.RCLError:
        if context.ok():
            raise


def spin(executor: Executor, context: Context) -> None:
    """executor.spin() until the context is shut down.

    An error raised while the process is stopping (see :data:`SHUTDOWN_RACE_ERRORS`)
    ends the spin like a shutdown; any other error propagates.
    """
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise


def spin_node(node_factory: Callable[[], Node], args: Optional[Sequence[str]] = None,
              *, node_name: str = '', description: str = '') -> None:
    """main() body of a single-node executable: the demos' shutdown block, race-proof.

    ``node_factory`` builds the node after rclpy.init (e.g. the Node subclass). The
    command line is checked first (``snake_ros.nodes.startup``): ``--help`` prints the usage,
    anything else outside ``--ros-args`` and an unreadable ``--params-file`` end the
    process with one line and exit code 2 or 1, before rclpy starts. A bad parameter
    value (refused by the node's constructor with ValueError, or by its descriptor)
    ends it with one line naming the parameter, the value and the allowed range, exit
    code 1, no traceback. Parameters given for the node that it does not declare are
    warned about, with the nearest declared name, and the settings in force (μ, ω,
    real_time_factor) are logged. SIGINT, SIGTERM and SIGHUP end the process with exit
    code 0, whenever they land (see the comment above).
    """
    from . import startup
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv else 'node'
    line = _checked_command_line(argv, prog, description, node_name)
    context = start_ros_or_exit(argv, prog)
    node = None
    executor = None
    try:
        node = build_or_exit(node_factory, prog, context)
        if node is None:
            return
        for text in startup.unknown_parameter_warnings(
                node.get_name(), node._parameters, line.assignments, line.namespace):
            node.get_logger().warning(text)
        node.get_logger().info(effective_settings_line(node))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spin(executor, context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise
    finally:
        if executor is not None:
            tear_down(executor.shutdown, context)
        if node is not None:
            tear_down(node.destroy_node, context)
        try_shutdown(context)


def fail(prog: str, message: str, code: int = 1) -> None:
    """End the process with one line ``prog: message`` on stderr and exit ``code``."""
    text = '; '.join(part.strip() for part in str(message).splitlines() if part.strip())
    sys.stderr.write(f'{prog}: {text}\n')
    sys.stderr.flush()
    raise SystemExit(code)


def _checked_command_line(argv, prog, description, node_name):
    """startup.parse_command_line for a single-node executable; --help, usage errors
    and unusable parameter files end the process here (one line)."""
    from . import startup
    try:
        line = startup.parse_command_line(argv, prog)
        usage = startup.check_user_args(line, startup.node_usage(
            prog, node_name or 'the node', description or f'snake_ros {prog} node'))
    except startup.UsageError as error:
        fail(prog, error, 2)
    except startup.StartupError as error:
        fail(prog, error, 1)
    if usage is not None:
        sys.stdout.write(usage)
        raise SystemExit(0)
    for text in line.warnings:
        sys.stderr.write(f'{prog}: warning: {text}\n')
    return line


def start_ros_or_exit(argv, prog) -> Context:
    """start_ros(argv); an argument rcl refuses ends the process with one line."""
    try:
        return start_ros(argv)
    except _rclpy.RCLError as error:
        fail(prog, f'ROS arguments refused: {error}'.split(', at ')[0], 1)
    except ValueError as error:            # e.g. UnknownROSArgsError
        fail(prog, f'ROS arguments refused: {error}', 2)


def build_or_exit(factory, prog, context):
    """factory(); a refused start-up parameter ends the process with one line, exit 1.
    Returns None when a stop signal cut the construction short."""
    from rclpy.exceptions import ParameterException
    try:
        return factory()
    except (ValueError, ParameterException) as error:
        if stopping(context):
            return None
        try_shutdown(context)
        fail(prog, error, 1)


def effective_settings_line(node: Node) -> str:
    """One line of the node's μ, ω, real_time_factor, ... in force (startup.effective_settings)."""
    from . import startup
    values = {name: parameter.value for name, parameter in node._parameters.items()}
    return startup.effective_settings(node.get_name(), values)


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
    """``parameter`` with an integer (array) value turned into a double (array) when the
    parameter is declared as one: a ROS user writes ``mu_s: 1`` and means 1.0.
    Anything else is returned as it is."""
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
    """Why ``parameter`` (a start-up override) does not fit its declared type and range,
    in one line naming it, its value and what is allowed; None if it fits."""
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
    """rclpy Node whose declared parameters take start-up values the way a ROS user
    expects:

    - an integer given for a double parameter (``-p mu_s:=1``, ``mu_s: 1`` in a
      parameter file, ``ros2 param set ... mu_s 1``) is taken as that double;
    - a start-up value of the wrong type or outside the descriptor's range raises
      ValueError with one line naming the parameter, the value and the allowed range
      (rclpy's own exception says it in a sentence that ends the traceback).
    """

    def declare_parameters(self, namespace, parameters, ignore_override=False):
        from rclpy.parameter import Parameter
        if not ignore_override:
            for entry in parameters:
                if len(entry) < 2:
                    continue
                name = f'{namespace}.{entry[0]}' if namespace else entry[0]
                override = self._parameter_overrides.get(name)
                if override is None:
                    continue
                descriptor = entry[2] if len(entry) > 2 else ParameterDescriptor()
                second = entry[1]
                if isinstance(second, Parameter.Type):
                    declared = second.value
                elif descriptor.dynamic_typing:
                    declared = None
                else:
                    declared = Parameter.Type.from_parameter_value(second).value
                if declared is not None:
                    override = coerce_integer(override, declared)
                    self._parameter_overrides[name] = override
                reason = descriptor_reason(override, declared, descriptor)
                if reason:
                    raise ValueError(reason)
        return super().declare_parameters(namespace, parameters, ignore_override)

    def set_parameters(self, parameter_list):
        return super().set_parameters(self._integers_as_doubles(parameter_list))

    def set_parameters_atomically(self, parameter_list):
        return super().set_parameters_atomically(self._integers_as_doubles(parameter_list))

    def _integers_as_doubles(self, parameters):
        """Integer values for declared double (array) parameters, as doubles; the
        parameter services (``ros2 param set``) come through the two methods above."""
        result = []
        for parameter in parameters:
            descriptor = self._descriptors.get(parameter.name)
            if descriptor is not None and not descriptor.dynamic_typing:
                parameter = coerce_integer(parameter, descriptor.type)
            result.append(parameter)
        return result


def tear_down(step: Callable[[], object], context: Context) -> None:
    """Run a clean-up ``step`` (executor.shutdown, node.destroy_node); an error of the
    shutdown race (see above) is ignored while stopping."""
    try:
        step()
    except SHUTDOWN_RACE_ERRORS:
        if not stopping(context):
            raise


__all__ = [
    'float_descriptor', 'int_descriptor', 'bool_descriptor', 'string_descriptor',
    'double_array_descriptor', 'double_array_value',
    'accept', 'reject',
    'time_msg', 'duration_msg', 'to_seconds',
    'SerializedTemplate', 'copy_message',
    'STOP_SIGNALS', 'SHUTDOWN_RACE_ERRORS', 'hold_stop_signals', 'start_ros', 'stopping',
    'try_shutdown', 'tear_down', 'spin', 'spin_node', 'fail', 'effective_settings_line',
    'SnakeNode', 'coerce_integer', 'descriptor_reason', 'start_ros_or_exit', 'build_or_exit',
]
