"""
``/diagnostics`` of the snake_ros nodes: a small diagnostic updater of our own.

(There is no diagnostic_updater on PyPI.) Each node publishes a
diagnostic_msgs/DiagnosticArray with one DiagnosticStatus, named after the node (its
full name without the leading slash: ``snake_simulator``, ``a/snake_simulator``), every
PERIOD_S of wall time (steady clock, whatever the sim time does), stamped with the
node's clock. Its level is OK, or WARN with the reason as the message; its key/values:

- snake_simulator: sim time, achieved real-time factor (sim time over wall time since
  the last report), requested real-time factor, paused, refused steps, rejected
  trajectories, waiting for a trajectory, other publishers (another simulator on the
  graph, sharing.ConflictWatch). WARN while it waits for a trajectory, when steps were
  refused or trajectories rejected since the last report, or with another publisher.
- snake_gait: omega (in use), omega target, pending ramps, refused commands. WARN
  before the first clock reading and when commands were refused since the last report.
- snake_adaptation: slip of the last cycle, plateau, state, cycles measured, enabled.
  WARN without a gait (no gait/omega for gait_timeout) and in the state no_grip.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from rclpy.clock import Clock
from rclpy.clock import ClockType

from .qos import DIAGNOSTICS_QOS

PERIOD_S = 1.0
TOPIC = '/diagnostics'
OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def text(value) -> str:
    """Return a key/value's value as text: numbers to 6 significant digits, None as '-'."""
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


class Updater:
    """
    Publish ``task()`` = (level, message, {key: value}) on /diagnostics every ``period`` s.

    A task that raises gives an ERROR status that says so; the node goes on.
    """

    def __init__(self, node, task, period=PERIOD_S):
        self._node = node
        self._task = task
        self.name = node.get_fully_qualified_name().lstrip('/')
        self._pub = node.create_publisher(DiagnosticArray, TOPIC, DIAGNOSTICS_QOS)
        self._timer = node.create_timer(period, self.update,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def status(self) -> DiagnosticStatus:
        """Return the node's status now."""
        try:
            level, message, values = self._task()
        except Exception as error:      # a diagnostic must never take the node down
            level, message, values = ERROR, f'diagnostics failed: {error!r}', {}
        return DiagnosticStatus(
            level=level, name=self.name, message=message, hardware_id='snake_ros',
            values=[KeyValue(key=key, value=text(value)) for key, value in values.items()])

    def update(self) -> None:
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)


class _Counters:
    """What grew since the last look: {name: increase} of named counters."""

    def __init__(self):
        self._last = {}

    def grew(self, **counts) -> dict:
        grown = {name: count - self._last.get(name, 0) for name, count in counts.items()
                 if count > self._last.get(name, 0)}
        self._last.update(counts)
        return grown


class SimulatorStatus:
    """The status of a SimulatorNode (see the module docstring)."""

    def __init__(self, node, wall=time.monotonic):
        self._node = node
        self._wall = wall
        self._last = (wall(), node.simulation.t)
        self._counters = _Counters()

    def achieved_real_time_factor(self) -> float:
        """Return sim time over wall time since the last call (0 while paused)."""
        now, t = self._wall(), self._node.simulation.t
        (wall_before, t_before), self._last = self._last, (now, t)
        return max(0.0, t - t_before) / (now - wall_before) if now > wall_before else 0.0

    def __call__(self):
        node = self._node
        pacer = node.pacer
        waiting = pacer.wait_started is not None
        others = sorted(node.conflicts.others)
        values = {
            'sim time': node.simulation.t,
            'achieved real-time factor': self.achieved_real_time_factor(),
            'requested real-time factor': pacer.real_time_factor,
            'paused': pacer.paused,
            'refused steps': node.refused_steps,
            'rejected trajectories': node.rejected_trajectories,
            'waiting for a trajectory': waiting,
            'other publishers': ', '.join(others) if others else 'none',
        }
        grown = self._counters.grew(refused_steps=node.refused_steps,
                                    rejected_trajectories=node.rejected_trajectories)
        problems = []
        if others:
            problems.append(f'another node publishes its clock or state: {", ".join(others)}')
        if 'refused_steps' in grown:
            problems.append(f'{grown["refused_steps"]} steps refused (non-finite state)')
        if 'rejected_trajectories' in grown:
            problems.append(f'{grown["rejected_trajectories"]} joint_trajectory rejected')
        if waiting:
            problems.append('waiting for a joint_trajectory')
        if problems:
            return WARN, '; '.join(problems), values
        return OK, 'paused' if pacer.paused else 'running', values


class GaitStatus:
    """The status of a GaitNode (see the module docstring)."""

    def __init__(self, node):
        self._node = node
        self._counters = _Counters()

    def __call__(self):
        node = self._node
        omega = node.omega_published
        values = {
            'omega': omega,
            'omega target': node.get_parameter('omega').value,
            'pending ramps': node.pending_ramps,
            'refused commands': node.rejected_commands,
        }
        grown = self._counters.grew(refused=node.rejected_commands)
        if 'refused' in grown:
            return WARN, f'{grown["refused"]} gait/omega_cmd refused', values
        if omega is None:
            return WARN, 'waiting for the clock (no trajectory yet)', values
        return OK, f'omega {omega:.4g} rad/s', values


class AdaptationStatus:
    """The status of an AdaptationNode (see the module docstring)."""

    def __init__(self, node):
        self._node = node

    def __call__(self):
        node = self._node
        slip = node.last_slip
        values = {
            'slip of the last cycle': slip,
            'plateau': node.plateau,
            'state': node.state,
            'cycles measured': node.cycles,
            'enabled': node.enabled,
        }
        if not node.gait_alive:
            return WARN, 'no gait (gait/omega and gait/celerity)', values
        if node.state == 'no_grip':
            return WARN, 'no grip: no slip plateau even at omega_min', values
        if slip is None or not math.isfinite(slip):
            return OK, 'measuring the first cycle', values
        return OK, f'slip {slip:.3g} % ({node.state})', values
