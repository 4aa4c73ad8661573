"""
Robots that share one ROS graph: /clock in a namespace, and the check for another simulator.

Every topic of the package is relative, so a namespace (``-r __ns:=/a``) moves a
robot's topics; ``/clock`` is absolute, and two simulators on one domain would
interleave their sim times on it (two robots' clocks are not the same time: each runs
at its own pace). So ``bringup`` in a namespace remaps ``/clock`` to ``clock`` (the
namespace's own, ``/a/clock``) for all its nodes, unless the command line remaps
``/clock`` itself (``-r /clock:=/clock`` keeps the global one). Processes started one
by one take the same rule, ``-r /clock:=clock``, on each command line.

``ConflictWatch`` looks at the graph every CHECK_PERIOD_S of wall time: another node
that publishes on the simulator's /clock (while it publishes /clock) or on its own
state topics gets one warning, naming that node and the fix.
"""

from rclpy.clock import Clock
from rclpy.clock import ClockType

from .startup import split_ros_args

CLOCK_TOPIC = '/clock'
# The rule a namespaced robot's processes take: /clock into the namespace.
CLOCK_REMAP = '/clock:=clock'
# Wall seconds between two looks at the graph.
CHECK_PERIOD_S = 1.0


def remaps_clock(argv) -> bool:
    """Tell whether the ROS arguments of ``argv`` remap /clock (any node: ``[node:]/clock``)."""
    _, ros = split_ros_args(argv)
    for flag, value in zip(ros, ros[1:]):
        if flag in ('-r', '--remap'):
            left = value.partition(':=')[0]
            if left.rpartition(':')[2] == CLOCK_TOPIC:
                return True
    return False


def clock_args(argv, namespace: str) -> list:
    """
    Return the ROS arguments that put /clock into ``namespace`` (to go after ``argv``).

    None (an empty list) in the root namespace, or when ``argv`` remaps /clock itself:
    rcl applies the first rule that matches, so the user's wins anyway.
    """
    if namespace in ('', '/') or remaps_clock(argv):
        return []
    return ['--ros-args', '-r', CLOCK_REMAP]


def _full_name(info) -> str:
    namespace = info.node_namespace.rstrip('/')
    return f'{namespace}/{info.node_name}'


class ConflictWatch:
    """
    One warning per other node publishing on a simulator's /clock or state topics.

    ``topics`` are the simulator's state topics (one publisher each in it, names as
    it gives them); ``clock_enabled()`` tells whether it publishes /clock. ``others``
    holds the full names of the nodes warned about.
    """

    def __init__(self, node, topics, clock_enabled):
        self._node = node
        self._topics = list(topics)
        self._clock_enabled = clock_enabled
        self.others = set()
        self._timer = node.create_timer(CHECK_PERIOD_S, self.check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _publishers_on(self, topic):
        """Full names of the other nodes publishing on ``topic`` (as the node names it)."""
        own = self._node.get_fully_qualified_name()
        names = [_full_name(info) for info in
                 self._node.get_publishers_info_by_topic(topic)]
        others = [name for name in names if name != own]
        if names.count(own) > 1:        # another node of the same name (and namespace)
            others.append(f'another {own}')
        return others

    def check(self) -> None:
        """Look at the graph; warn once about each node that publishes where this one does."""
        found = {}
        watched = list(self._topics)
        if self._clock_enabled():
            watched.append(CLOCK_TOPIC)
        for topic in watched:
            for name in self._publishers_on(topic):
                found.setdefault(name, []).append(self._node.resolve_topic_name(topic))
        for name, topics in found.items():
            if name in self.others:
                continue
            self.others.add(name)
            self._node.get_logger().warning(
                f'{name} also publishes on {", ".join(topics)}: two simulators on one ROS '
                'graph mix their clocks and states. Give each robot its own ROS_DOMAIN_ID, '
                'or its own namespace (bringup --ros-args -r __ns:=/robot2, which keeps '
                f'/clock in the namespace; separate processes add -r {CLOCK_REMAP})')
