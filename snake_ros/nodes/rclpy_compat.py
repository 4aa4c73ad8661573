"""
Everything snake_ros borrows from rclpy beyond its public API, in one place.

Each workaround below says what rclpy's public API lacks or what it costs, the measured
reason (``python benchmarks/bench_compat.py``, which compares every workaround with the
public alternative in one run), and what to do once rclpy offers it publicly. All were
checked against ros-jazzy-rclpy 7.1.6 (requirements.txt), :data:`RCLPY_CHECKED`.

The private names are looked up when this module is imported: if an rclpy release
drops one, the import fails with :class:`RclpyCompatError`, one line naming the missing
attribute, instead of an AttributeError deep inside a callback.
test/test_rclpy_compat.py checks every function against the installed rclpy.

Workarounds:

- :func:`take_messages`: take what is queued on a subscription without the executor
  (``Subscription.handle.take_message`` of rclpy's C extension).
- :class:`PolledCallbackGroup`: a callback group the executor never waits on, for a
  subscription that a timer drains with :func:`take_messages`.
- :func:`odometry_time_and_forward_speed`: two numbers straight from the CDR bytes of a
  nav_msgs/Odometry (relies on the rmw's XCDR1 encoding).
- :class:`SerializedTemplate`: a message serialized once and rewritten in place,
  published as bytes (relies on the rmw's CDR layout).
- :data:`RCLError`: the exception class rcl errors come as (``rclpy.impl``).
- :func:`parameter_overrides`: a node's start-up parameter values before they are
  declared (``Node._parameter_overrides``).
- :class:`MultiThreadedExecutor`: rclpy's thread-pool executor without its busy loop
  (relies on the arguments of the private ``Executor._wait_for_ready_callbacks``).
"""

from concurrent import futures
import inspect
import math
import os
import struct
from typing import Optional

from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ConditionReachedException
from rclpy.executors import Executor
from rclpy.executors import ShutdownException
from rclpy.executors import TimeoutException

from .messages import copy_message
from .messages import set_field

RCLPY_CHECKED = '7.1.6'        # ros-jazzy-rclpy of requirements.txt


class RclpyCompatError(ImportError):
    """The installed rclpy lacks a private name that snake_ros relies on."""


def rclpy_version() -> str:
    """Version of the installed rclpy distribution ('unknown' if it has no metadata)."""
    from importlib import metadata
    for distribution in ('ros-jazzy-rclpy', 'ros-rclpy', 'rclpy'):
        try:
            return metadata.version(distribution)
        except metadata.PackageNotFoundError:
            continue
    return 'unknown'


def require(owner, name: str, where: str, user: str):
    """
    ``getattr(owner, name)``, or RclpyCompatError in one line naming what is missing.

    ``where`` is how ``owner`` is spelled for a reader (``'rclpy.executors.Executor'``)
    and ``user`` the workaround of this module that needs it.
    """
    try:
        return getattr(owner, name)
    except AttributeError:
        raise RclpyCompatError(
            f'snake_ros.nodes.rclpy_compat: rclpy {rclpy_version()} has no {where}.{name} '
            f'(checked against {RCLPY_CHECKED}), needed by {user}; see its docstring in '
            'snake_ros/nodes/rclpy_compat.py') from None


try:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
except ImportError as error:
    raise RclpyCompatError(
        f'snake_ros.nodes.rclpy_compat: rclpy {rclpy_version()} has no '
        f'rclpy.impl.implementation_singleton.rclpy_implementation (checked against '
        f'{RCLPY_CHECKED}): {error}') from None

_IMPLEMENTATION = 'rclpy.impl.implementation_singleton.rclpy_implementation'

# ---------------------------------------------------------------- RCLError

RCLError = require(_rclpy, 'RCLError', _IMPLEMENTATION, 'RCLError')
"""
The exception rclpy raises for an error that rcl returns.

Public API: rclpy names no such class (``rclpy.exceptions`` has none); the only public
alternative is its base class, RuntimeError, which would also catch every other
RuntimeError. Measured (bench_compat.py, "RCLError"): ``rclpy.init`` with a malformed
``--ros-args`` list raises this class, a subclass of RuntimeError. When rclpy exports it
(e.g. from ``rclpy.exceptions``), import it from there and delete this alias.
"""

# ---------------------------------------------------------------- take_messages

_take_message = require(_rclpy.Subscription, 'take_message', f'{_IMPLEMENTATION}.Subscription',
                        'take_messages()')


def take_messages(subscription, *, raw: bool, limit: Optional[int] = None) -> list:
    """
    Take the messages queued on ``subscription``, oldest first, without waking the executor.

    ``raw`` True gives the serialized CDR bytes, False the messages of
    ``subscription.msg_type``. At most ``limit`` are taken (None: all that are queued).
    Raises what rclpy raises while the node is being destroyed (e.g. InvalidHandle, or
    RuntimeError from the take itself).

    Public API: rclpy (Jazzy) delivers a message only through the executor, one callback
    per message (``Subscription`` has no take method); this uses the take of rclpy's C
    extension (``subscription.handle.take_message(msg_type, raw)``), which the
    executor itself calls. Measured (bench_compat.py, "take_messages", 3 runs on the
    2-core development machine shared with other jobs): taking 2000 queued raw Odometry
    in one batch costs 9-25 us a message, handing them one by one to a callback through
    SingleThreadedExecutor.spin_once 216-1666 us (a wait set and a task per message):
    21-67x. When rclpy offers a public take (as rclcpp's
    ``Subscription::take``), call that here.
    """
    taken = []
    handle = subscription.handle
    msg_type = subscription.msg_type
    with handle:
        while limit is None or len(taken) < limit:
            message = _take_message(handle, msg_type, raw)
            if message is None:
                break
            taken.append(message[0])
    return taken


class PolledCallbackGroup(CallbackGroup):
    """
    Callback group whose entities the executor never waits for nor runs.

    For a subscription that a timer drains with :func:`take_messages` (the adaptation
    node's odom): the executor is not woken for each of the thousands of messages per
    second of wall time at real_time_factor 0. Public API: a callback group is public,
    but that ``Executor`` leaves an entity whose group refuses ``can_execute`` out of its
    wait set is how rclpy's executor works, not a documented promise. Measured: as for
    :func:`take_messages`. When rclpy can create a subscription that is not waited on
    (or take without one), use that instead.
    """

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


# ---------------------------------------------------------------- Odometry CDR

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_DOUBLE = struct.Struct('<d')


def odometry_time_and_forward_speed(data: bytes):
    """
    (header.stamp in s, twist.twist.linear.x) of a serialized nav_msgs/Odometry.

    Reads the two numbers straight from the CDR (little endian, XCDR1: the encapsulation
    of rmw_fastrtps and rmw_cyclonedds) instead of building the whole message with its
    two 36-element covariances. Returns None for any other encapsulation; raises
    struct.error if ``data`` is too short. Check with :func:`odometry_reader_works`
    that the rmw in use serializes as this expects.

    Public API: ``rclpy.serialization.deserialize_message`` builds every field. Measured
    (bench_compat.py, "Odometry decode", 3 runs): 0.9-3.6 us against 69-413 us for
    deserialize_message plus the two reads, 56-116x. When rclpy can deserialize only some
    fields, use that instead.
    """
    if data[0:2] != b'\x00\x01':                        # CDR_LE
        return None
    sec, nanosec = _STAMP.unpack_from(data, 4)
    offset = 12
    for alignment in (4, 8):                             # frame_id, child_frame_id
        offset += 4 + _U32.unpack_from(data, offset)[0]
        offset += -(offset - 4) % alignment              # CDR aligns from byte 4
    offset += 8 * (7 + 36)                               # pose.pose, pose.covariance
    return sec + 1e-9 * nanosec, _DOUBLE.unpack_from(data, offset)[0]


def odometry_reader_works() -> bool:
    """Tell whether odometry_time_and_forward_speed reads this rmw's serialization right."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    for frame, child, sec, nanosec, v in (('odom', 'head_link', 12, 345678901, -0.125),
                                          ('o', 'ab', 0, 1, 3.5), ('abc', '', 7, 0, 1e-3)):
        msg = Odometry(child_frame_id=child)
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.pose.covariance[0] = msg.twist.covariance[0] = 9.0
        msg.twist.twist.linear.x = v
        try:
            if odometry_time_and_forward_speed(serialize_message(msg)) != \
                    (sec + 1e-9 * nanosec, v):
                return False
        except struct.error:
            return False
    return True


# ---------------------------------------------------------------- serialized templates


class SerializedTemplate:
    """
    A message serialized once, whose numeric fields are then rewritten in place.

    For topics published at a high rate (the simulator's state): ``data()`` gives the
    bytes for ``Publisher.publish``, which publishes them as they are.

    ``fields`` maps a name to (dtype, paths): dtype '<f8' (float64) or '<i4' (int32, also
    used for the uint32 nanosec of a stamp, which is < 2^31), and the attribute paths
    (``'header.stamp.sec'``, ``'poses[3].position.x'``) of that many numbers, which must
    lie back to back in the serialized message (one numpy view each; e.g. the 9 doubles
    of JointState.position, or x, y of a Point). Every sequence in ``msg`` keeps its
    length: that is what fixes the layout.

    The offsets are found by serializing ``msg`` with a distinct random value in each
    field, and the template is checked once, by deserializing it with test values. If
    anything is unexpected (another rmw's encoding, a field that is not where it should
    be), the template falls back to filling and returning the message itself (slower,
    same content); ``fallback_reason`` then says why.

    Public API: publishing bytes is public (``Publisher.publish(bytes)``), but where a
    field lies in them is the rmw's CDR layout, not an rclpy promise; the self-check
    above guards it. Measured (bench_compat.py, "SerializedTemplate", 3 runs, one
    subscriber): filling and publishing a JointState (9 joints) is 1.8-3.2x, an Odometry
    2.0-3.0x faster than setting the fields of the message and ``publish(msg)``
    (JointState 11-59 us against 21-106 us). When rclpy converts messages
    faster (or can publish a loaned, pre-serialized message), compare again with
    bench_compat.py and drop this if it no longer pays.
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
        import numpy as np

        msg, fields = self._msg, self._fields
        rng = random.Random(20240501)
        probe = copy_message(msg)
        patterns = {}
        for name, (dtype, paths) in fields.items():
            values = [_random_value(rng, dtype) for _ in paths]
            for path, value in zip(paths, values):
                set_field(probe, path, value)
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
                set_field(expected, path, float(value) if dtype == '<f8' else int(value))
        if deserialize_message(bytes(buffer), self.msg_type) != expected:
            raise ValueError('self-check failed: the message read back differs')
        buffer[:] = template
        return views, buffer

    @property
    def serialized(self) -> bool:
        """Tell whether data() returns serialized bytes (the fast path)."""
        return self.buffer is not None

    def view(self, name):
        """Writable numpy view of field ``name`` (inside the buffer on the fast path)."""
        return self._views[name]

    def data(self):
        """Return the message as it stands, for Publisher.publish: bytes, or the message."""
        if self.buffer is not None:
            return bytes(self.buffer)
        for name, (dtype, paths) in self._fields.items():
            cast = float if dtype == '<f8' else int
            for path, value in zip(paths, self._views[name].tolist()):
                set_field(self._msg, path, cast(value))
        return self._msg


def _random_value(rng, dtype):
    """Return a value whose bytes are all non-zero, so that it cannot be mistaken for padding."""
    while True:
        if dtype == '<f8':
            raw = bytes(rng.randrange(1, 256) for _ in range(8))
            value = struct.unpack('<d', raw)[0]
            if math.isfinite(value) and 1e-300 < abs(value) < 1e300:
                return value
        else:
            raw = bytes(rng.randrange(1, 256) for _ in range(3)) + bytes([rng.randrange(1, 128)])
            return struct.unpack('<i', raw)[0]


# ---------------------------------------------------------------- parameter overrides


def parameter_overrides(node) -> dict:
    """
    Return the node's start-up parameter values, {name: rclpy Parameter}, that it may rewrite.

    Live: a value put in the dict before ``declare_parameter(s)`` is the one declared.
    Raises RclpyCompatError if this rclpy keeps them elsewhere.

    Public API: rclpy applies the overrides (``-p``, parameter files,
    ``parameter_overrides=``) inside ``declare_parameter`` and refuses a value whose type
    differs from the declared one, with its own exception; it offers no way to read or
    convert them first. SnakeNode (ros_common) uses this to take ``mu_s:=1`` as 1.0 and to
    refuse a bad value in one line. Measured (bench_compat.py, "parameter_overrides"):
    without it, rclpy refuses ``-p mu_s:=1`` for a double parameter. When rclpy can coerce
    or pre-check overrides publicly, use that in SnakeNode and delete this.
    """
    return require(node, '_parameter_overrides', 'rclpy.node.Node', 'parameter_overrides()')


# ---------------------------------------------------------------- executor

_WAIT_ARGUMENTS = ('timeout_sec', 'nodes', 'condition')


def _check_wait_arguments():
    wait = require(Executor, '_wait_for_ready_callbacks', 'rclpy.executors.Executor',
                   'MultiThreadedExecutor')
    names = tuple(inspect.signature(wait).parameters)[1:4]
    if names != _WAIT_ARGUMENTS:
        raise RclpyCompatError(
            f'snake_ros.nodes.rclpy_compat: rclpy {rclpy_version()} '
            f'Executor._wait_for_ready_callbacks takes {names}, not {_WAIT_ARGUMENTS} '
            f'(checked against {RCLPY_CHECKED}), needed by MultiThreadedExecutor')


_check_wait_arguments()


class MultiThreadedExecutor(Executor):
    """
    rclpy's MultiThreadedExecutor (a pool of worker threads) without its busy loop.

    rclpy's (Jazzy) hands a task that it has submitted to the pool, but that has not
    started yet, back to its spin loop again and again, which submits it again, keeps a
    list of every submission and scans that list on each turn: while a worker is busy
    (or waits for the GIL) the spinning thread takes a whole core, the list grows, and
    the callbacks starve. This one submits a task once; when rclpy hands back a task
    that is still queued, it waits for a worker to finish one instead.

    Public API: it implements the public extension points ``spin_once`` and
    ``spin_once_until_future_complete`` with ``wait_for_ready_callbacks``, as rclpy's own
    executors do, but the condition of ``spin_until_future_complete`` can only be passed
    positionally through to the private ``Executor._wait_for_ready_callbacks(timeout_sec,
    nodes, condition)`` (checked at import). Measured (bench_compat.py, "executor", 3 nodes
    on 2 worker threads, a 1 ms tick every 5 ms that publishes 5 messages to 2
    subscribers, 3 runs): 1.2-1.7x the callbacks per CPU second of rclpy's
    MultiThreadedExecutor, and more of the messages delivered in the window (83 against
    52 %, 53 against 33 %); in bringup --executor multi, rclpy's reached 0.2x of real
    time at real_time_factor 1 (see bringup.py). When rclpy's own stops resubmitting queued
    tasks, use it (bringup --executor multi) and delete this class.
    """

    def __init__(self, num_threads=None, *, context=None):
        super().__init__(context=context)
        if num_threads is None:
            num_threads = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') \
                else (os.cpu_count() or 2)
        self._pool = futures.ThreadPoolExecutor(max(1, int(num_threads)))
        self._queued = {}       # rclpy Task -> concurrent.futures.Future of its submission

    def _run_one(self, timeout_sec=None, wait_condition=lambda: False):
        try:
            handler, _, _ = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return
        if handler in self._queued:
            # Still waiting for a worker: wait for one to become free, do not spin.
            futures.wait(list(self._queued.values()), timeout=0.1,
                         return_when=futures.FIRST_COMPLETED)
        else:
            self._queued[handler] = self._pool.submit(handler)
        for task, submission in list(self._queued.items()):
            if submission.done():
                del self._queued[task]
                submission.result()
                if task.done():
                    task.result()           # raises the callback's exception, if any

    def spin_once(self, timeout_sec=None):
        self._run_one(timeout_sec)

    def spin_once_until_future_complete(self, future, timeout_sec=None):
        future.add_done_callback(lambda _: self.wake())
        self._run_one(timeout_sec, future.done)

    def shutdown(self, timeout_sec=None):
        done = super().shutdown(timeout_sec)
        self._pool.shutdown(wait=True)
        return done


__all__ = [
    'RCLPY_CHECKED', 'RclpyCompatError', 'rclpy_version', 'require', 'RCLError',
    'take_messages', 'PolledCallbackGroup', 'odometry_time_and_forward_speed',
    'odometry_reader_works', 'SerializedTemplate', 'parameter_overrides',
    'MultiThreadedExecutor',
]
