"""Message helpers of the snake_ros nodes: builtin_interfaces time, copies, field paths."""

import struct

from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg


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


def copy_message(msg):
    """Return a deep copy of a ROS message (via serialization)."""
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(msg), type(msg))


def set_field(msg, path: str, value) -> None:
    """Set the field of ``msg`` at ``path`` (``'header.stamp.sec'``, ``'poses[3].position.x'``)."""
    target = msg
    parts = path.split('.')
    for part in parts[:-1]:
        target = _get_part(target, part)
    last = parts[-1]
    if '[' in last:
        name, index = last[:-1].split('[')
        getattr(target, name)[int(index)] = value
    else:
        setattr(target, last, value)


def _get_part(target, part):
    if '[' in part:
        name, index = part[:-1].split('[')
        return getattr(target, name)[int(index)]
    return getattr(target, part)


__all__ = ['time_msg', 'duration_msg', 'to_seconds', 'copy_message', 'set_field']


_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_DOUBLE = struct.Struct('<d')


def odometry_stamp_and_forward_speed(data: bytes):
    """
    (header.stamp in s, twist.twist.linear.x) of a serialized nav_msgs/Odometry.

    Reads the two numbers from the CDR bytes (little-endian plain CDR, the encoding of
    the ROS 2 middlewares and of rosbag2) instead of building the whole message with its
    two 36-element covariances (deserialize_message takes ~90 us, this ~2 us). Returns
    None for another encapsulation or bytes too short (then deserialize the message).
    """
    if len(data) < 12 or data[0:2] != b'\x00\x01':           # CDR_LE
        return None
    try:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        offset = 12
        for alignment in (4, 8):                             # frame_id, child_frame_id
            offset += 4 + _U32.unpack_from(data, offset)[0]
            offset += -(offset - 4) % alignment              # CDR aligns from byte 4
        offset += 8 * (7 + 36)                               # pose.pose, pose.covariance
        return sec + 1e-9 * nanosec, _DOUBLE.unpack_from(data, offset)[0]
    except struct.error:
        return None
