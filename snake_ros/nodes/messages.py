"""Message helpers of the snake_ros nodes: builtin_interfaces time and message copies."""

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
    """A deep copy of a ROS message (via serialization)."""
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(msg), type(msg))


__all__ = ['time_msg', 'duration_msg', 'to_seconds', 'copy_message']
