"""
Node ``snake_gait``: the serpenoid joint motion of Eqs. 16-18 as a joint trajectory.

Every ``publish_period`` (s of the node's clock, sim time under bringup) it publishes
on ``joint_trajectory`` the motion over the next ``horizon`` seconds: points with
positions, velocities and accelerations, ``header.stamp`` = now.  The horizon is thirty
publish periods by default, so the simulator never runs out between two messages
even when sim time runs far faster than wall time on a loaded machine.  Points are spaced at most
``horizon / (num_points - 1)`` apart and at most ``max_phase_step`` rad of phase
apart, and there are points at the start of every ω ramp and through it, so the
simulator's quintic interpolation stays exact to ~1e-7 at any ω and under any
stream of ω commands.

The phase φ = ∫ω dt is integrated in closed form on the node's clock
(``gait.OmegaSchedule``).  A new ω (parameter ``omega`` or a ``gait/omega_cmd``
message) is reached by a smoothstep ramp of ``omega_ramp_time`` seconds that starts
``omega_lead_time`` after the command: the trajectory already published stays true
until then, so the simulator sees no jump however late the new message reaches it,
and q, q̇ and q̈ (with the ω̇ term of Eq. 18) stay continuous.  ``gait/omega`` and
``gait/celerity`` give the ω in use and c = ω/k (Eq. 13); the ``omega`` parameter
holds the ω the gait is at or ramping to.

With ``time_grid`` true, every trajectory is a function of the clock alone: the points
lie on a fixed grid of clock times (multiples of the point spacing, which is rounded to
whole microseconds), ``header.stamp`` is the last grid time at or before now, and the
phase origin is clock time 0 (the last multiple of TIME_GRID_ANCHOR_S before the first
reading). Two trajectories then agree bit for bit where they overlap (as long as ω is
constant), so the simulator's joint motion does not depend on when a trajectory
arrives: a lockstep run (StepSimulation) and a free run give bit-identical states.
"""

import math
from types import SimpleNamespace

import numpy as np
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

from . import diagnostics
from .param_table import NodeParameters
from .parameters import GAIT as TABLE
from .qos import COMMAND_QOS
from .qos import TRAJECTORY_QOS
from .ros_common import duration_msg
from .ros_common import SnakeNode
from .ros_common import spin_node

from ..model.gait import OmegaSchedule
from ..model.gait import SerpenoidGait
from ..model.params import GaitParams
from ..model.params import robot_params_from

MAX_POINTS = 5000                          # hard cap on points per message
# The node's own settings (the rest of its table is the serpenoid and the geometry).
SETTING_NAMES = ('omega_min', 'omega_max', 'omega_ramp_time', 'omega_lead_time', 'horizon',
                 'num_points', 'max_phase_step', 'time_grid', 'publish_period')

# time_grid: the phase origin is the last multiple of this many seconds of the clock
# before its first reading (0 in sim time; bounded phases on a wall clock).
TIME_GRID_ANCHOR_S = 1000.0


def point_spacing(schedule: OmegaSchedule, omega_now: float, settings) -> float:
    """Return the largest spacing (s) of the points that num_points and max_phase_step allow."""
    # Pending ramps may go faster than where the schedule ends (a command stream).
    fastest = max(omega_now, schedule.fastest)
    return min(settings.horizon / (settings.num_points - 1), settings.max_phase_step / fastest)


def horizon_times(schedule: OmegaSchedule, now: float, horizon: float,
                  spacing: float) -> np.ndarray:
    """
    Return the offsets from ``now`` (s) of the trajectory points over the horizon.

    A regular grid at most ``spacing`` apart (at most MAX_POINTS points), plus the start
    and end of every ramp of ``schedule`` in it, so that the points resolve the ramps
    however densely a command stream packs them.
    """
    wanted = horizon / spacing - 1e-9
    count = MAX_POINTS - 1 if not wanted < MAX_POINTS - 1 else max(1, math.ceil(wanted))
    grid = np.linspace(0.0, horizon, count + 1)
    ramps = schedule.boundaries(now, now + horizon) - now
    if ramps.size == 0:
        return grid
    times = np.union1d(grid, ramps)
    # No two points closer than 1 us (time_from_start has ns resolution); the
    # grid's own 0 and horizon stay.
    keep = np.concatenate([[True], np.diff(times) > 1e-6])
    times = times[keep]
    if times[-1] != horizon:
        times[-1] = horizon
    if times.size > MAX_POINTS:
        times = np.union1d(grid, ramps[:MAX_POINTS - grid.size])
    return times


def grid_times(now_ns: int, horizon: float, spacing: float):
    """
    Return time_grid's (stamp in ns, offsets from it in ns, absolute times in s) of the points.

    The points are the grid times k * spacing (rounded to whole microseconds) from the
    last one at or before now up to now + horizon; the absolute time of grid index k is
    always computed as (k * spacing_ns) / 1e9, so the same instant gives the same float
    in every message.
    """
    spacing_ns = max(1000, int(spacing * 1e6) * 1000)
    first = now_ns // spacing_ns
    count = min(MAX_POINTS - 1,
                -(-(now_ns + int(round(horizon * 1e9)) - first * spacing_ns) // spacing_ns))
    indices = np.arange(first, first + count + 1, dtype=np.int64)
    offsets = (indices - first) * spacing_ns
    return int(first * spacing_ns), offsets, (indices * spacing_ns) / 1e9


class GaitNode(SnakeNode):
    """Publishes joint_trajectory, gait/omega and gait/celerity; listens to gait/omega_cmd."""

    def __init__(self, **kwargs):
        super().__init__('snake_gait', **kwargs)
        self.parameters = NodeParameters(self, TABLE)
        value = self._value
        self._settings = SimpleNamespace(**{name: value(name) for name in SETTING_NAMES})
        robot = robot_params_from({
            'num_modules': value('num_modules'),
            'module_length': value('module_length'),
            # Only p and L matter to the gait; a valid placeholder for the rest.
            'contact_offset': 0.5 * value('module_length'),
        })
        gait = GaitParams(
            omega=value('omega'), winding_angle=value('winding_angle'),
            wave_number=value('wave_number'), direction=value('direction'))
        self._serpenoid = SerpenoidGait(robot, gait)
        self._joint_names = robot.joint_names

        # φ(t), ω(t) on the node clock; created at the first clock reading.
        self._initial_omega = gait.omega
        self._schedule = None
        self._t_last = None

        self._trajectory_pub = self.create_publisher(
            JointTrajectory, 'joint_trajectory', TRAJECTORY_QOS)
        self._omega_pub = self.create_publisher(Float64, 'gait/omega', COMMAND_QOS)
        self._celerity_pub = self.create_publisher(Float64, 'gait/celerity', COMMAND_QOS)
        self.create_subscription(Float64, 'gait/omega_cmd', self._on_omega_cmd, COMMAND_QOS)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._timer = self.create_timer(value('publish_period'), self._publish)
        # Sim time set back (e.g. a ResetSimulation of its time): continue φ and ω from the
        # instant just before the jump, which rclpy reports exactly.
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                          on_clock_change=False),
            post_callback=self._on_time_jump)
        self.rejected_commands = 0
        self.omega_published = None         # ω of the last gait/omega (rad/s)
        self.diagnostics = diagnostics.Updater(self, diagnostics.GaitStatus(self))
        self.get_logger().info(
            f'serpenoid gait: omega={gait.omega:.4g} rad/s, A={self._serpenoid.amplitude:.4g} '
            f'rad, k={self._serpenoid.spatial_wavenumber:.4g} 1/m, '
            f'horizon={self._settings.horizon:g} s '
            f'every {value("publish_period"):g} s')

    # ------------------------------------------------------------ parameters

    def _value(self, name):
        return self.get_parameter(name).value

    def _apply_parameters(self, parameters) -> None:
        for parameter in parameters:        # in order: an omega ramps by the settings so far
            if parameter.name in SETTING_NAMES:
                setattr(self._settings, parameter.name, parameter.value)
            elif parameter.name == 'omega':
                self._command_omega(float(parameter.value))

    # ------------------------------------------------------------ ω commands

    def _on_omega_cmd(self, msg: Float64) -> None:
        reason = TABLE.reason({'omega': msg.data}, self.parameters.current())
        if reason:
            self.rejected_commands += 1
            self.get_logger().warning(
                f'gait/omega_cmd ignored: {reason} ({self.rejected_commands} ignored)',
                throttle_duration_sec=2.0)
            return
        if msg.data == self._value('omega'):
            return
        # Through the parameter, so that the omega read back is the omega in use (a
        # command, not a change of the parameter by a user: not logged).
        with self.parameters.quiet():
            result = self.set_parameters(
                [Parameter('omega', Parameter.Type.DOUBLE, msg.data)])[0]
        if not result.successful:
            self.rejected_commands += 1
            self.get_logger().warning(f'gait/omega_cmd ignored: {result.reason}',
                                      throttle_duration_sec=2.0)

    def _command_omega(self, omega: float) -> None:
        """Ramp to ``omega`` from ``omega_lead_time`` after now, and publish at once."""
        now = self._now()
        if self._schedule is None or now is None:
            self._initial_omega = omega        # not moving yet: start at the new ω
            return
        if omega == self._schedule.target:
            return
        settings = self._settings
        self._schedule.command(now, omega, settings.omega_ramp_time, settings.omega_lead_time)
        self._publish()

    # ------------------------------------------------------------ schedule

    def _now(self):
        """Node clock in s, or None while sim time has not started (no /clock yet)."""
        now = self.get_clock().now().nanoseconds
        if now == 0:
            return None
        return now * 1e-9

    @property
    def pending_ramps(self) -> int:
        """Return the ω ramps still running or to come (0 before the first clock reading)."""
        now = self._now()
        if self._schedule is None or now is None:
            return 0
        return self._schedule.pending_ramps(now)

    def _sync_clock(self, now: float) -> None:
        """Create the schedule at the first reading; follow the clock back on a restart."""
        if self._schedule is None:
            origin = now
            if self._settings.time_grid:
                origin = math.floor(now / TIME_GRID_ANCHOR_S) * TIME_GRID_ANCHOR_S
            self._schedule = OmegaSchedule(self._initial_omega, origin)
        elif now < self._t_last:
            # The clock went back (simulator restarted): keep φ and ω, re-anchor.
            self._schedule.rebase(self._t_last, now, self._settings.omega_ramp_time)
        self._t_last = now

    def _spacing(self, omega_now: float) -> float:
        return point_spacing(self._schedule, omega_now, self._settings)

    def _on_time_jump(self, jump) -> None:
        """
        Handle the clock going back by -jump.delta.

        Keep φ and ω of the time before the jump, and publish.
        """
        if self._schedule is None or jump.delta.nanoseconds >= 0:
            return
        now = self.get_clock().now().nanoseconds * 1e-9     # 0 after a reset to time 0
        before = now - jump.delta.nanoseconds * 1e-9
        self._schedule.rebase(before, now, self._settings.omega_ramp_time)
        self._t_last = now
        self._publish()

    # ------------------------------------------------------------ publishing

    def _publish(self) -> None:
        now_time = self.get_clock().now()
        if now_time.nanoseconds == 0:
            return   # sim time has not started: nothing to stamp against
        now = now_time.nanoseconds * 1e-9
        self._sync_clock(now)
        self._schedule.forget_before(now)
        _, omega, _ = self._schedule.sample(now)
        msg = JointTrajectory()
        if self._settings.time_grid:
            stamp_ns, offsets_ns, absolute = grid_times(
                now_time.nanoseconds, self._settings.horizon, self._spacing(float(omega)))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            durations = [divmod(int(offset), 1_000_000_000) for offset in offsets_ns]
        else:
            times = horizon_times(self._schedule, now, self._settings.horizon,
                                  self._spacing(float(omega)))
            absolute = now + times
            msg.header.stamp = now_time.to_msg()
            durations = None
        phases, omegas, omega_dots = self._schedule.sample(absolute)
        q, qd, qdd = self._serpenoid.joint_motion(phases, omegas, omega_dots)  # Eqs. 16-18

        msg.joint_names = self._joint_names
        points = []
        for i in range(len(absolute)):
            point = JointTrajectoryPoint()
            point.positions = q[i].tolist()
            point.velocities = qd[i].tolist()
            point.accelerations = qdd[i].tolist()
            if durations is None:
                point.time_from_start = duration_msg(float(times[i]))
            else:
                point.time_from_start.sec, point.time_from_start.nanosec = durations[i]
            points.append(point)
        msg.points = points
        self._trajectory_pub.publish(msg)

        omega = self.omega_published = float(omegas[0])
        self._omega_pub.publish(Float64(data=omega))
        self._celerity_pub.publish(Float64(data=self._serpenoid.celerity(omega)))   # Eq. 13


def main(args=None):
    spin_node(GaitNode, args, node_name='snake_gait', description=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
