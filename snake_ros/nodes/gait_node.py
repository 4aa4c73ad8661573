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

The winding angle α_o is live too (parameter ``winding_angle`` or a
``gait/winding_angle_cmd`` message, rad, in (0, π/2)): the amplitude ramps (a
smootherstep, so q̈ stays continuous too) over
``amplitude_ramp_time`` from ``omega_lead_time`` after the command
(``gait.WindingSchedule``), so q and q̇ stay continuous, and ``gait/winding_angle`` gives
the α_o in use.  An α_o whose motion the simulator's default joint limits (position,
velocity, acceleration) would refuse at the ω in use is refused.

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
from ..model.gait import WindingSchedule
from ..model.params import GaitParams
from ..model.params import robot_params_from
from ..model.trajectory import DEFAULT_ACCELERATION_LIMIT
from ..model.trajectory import DEFAULT_JOINT_LIMIT
from ..model.trajectory import DEFAULT_VELOCITY_LIMIT

MAX_POINTS = 5000                          # hard cap on points per message
# The node's own settings (the rest of its table is the serpenoid and the geometry).
SETTING_NAMES = ('omega_min', 'omega_max', 'omega_ramp_time', 'omega_lead_time',
                 'amplitude_ramp_time', 'horizon', 'num_points', 'max_phase_step',
                 'time_grid', 'publish_period')

# time_grid: the phase origin is the last multiple of this many seconds of the clock
# before its first reading (0 in sim time; bounded phases on a wall clock).
TIME_GRID_ANCHOR_S = 1000.0


def point_spacing(schedule: OmegaSchedule, omega_now: float, settings) -> float:
    """Return the largest spacing (s) of the points that num_points and max_phase_step allow."""
    # Pending ramps may go faster than where the schedule ends (a command stream).
    fastest = max(omega_now, schedule.fastest)
    return min(settings.horizon / (settings.num_points - 1), settings.max_phase_step / fastest)


def winding_reason(serpenoid: SerpenoidGait, alpha_from: float, alpha: float, omega: float,
                   ramp_time: float) -> str | None:
    """
    Say why the simulator's default joint limits would refuse α_o = ``alpha``, or None.

    Bounds of the motion of a ramp from ``alpha_from`` over ``ramp_time`` at ``omega``
    (rad/s): |q| <= A, |q̇| <= A ω + |Ȧ|, |q̈| <= A ω² + 2 |Ȧ| ω + |Ä| (smootherstep:
    |Ȧ| <= 1.875 ΔA / T, |Ä| <= 5.78 ΔA / T²).
    """
    if not (isinstance(alpha, float) and 0.0 < alpha < math.pi / 2):
        return f'winding_angle = {alpha!r} is not allowed: must be in (0, pi/2) rad'
    amplitude = float(serpenoid.amplitude_of(max(alpha, alpha_from)))
    delta = abs(float(serpenoid.amplitude_of(alpha - alpha_from)))
    rate = 1.875 * delta / ramp_time if ramp_time > 0.0 else 0.0
    curvature = 5.78 * delta / ramp_time ** 2 if ramp_time > 0.0 else 0.0
    bounds = (('joint angle', amplitude, DEFAULT_JOINT_LIMIT, 'rad'),
              ('joint velocity', amplitude * omega + rate, DEFAULT_VELOCITY_LIMIT, 'rad/s'),
              ('joint acceleration', amplitude * omega ** 2 + 2.0 * rate * omega + curvature,
               DEFAULT_ACCELERATION_LIMIT, 'rad/s^2'))
    for what, value, limit, units in bounds:
        if value > limit:
            return (f'winding_angle = {alpha!r} is not allowed: its {what} reaches '
                    f'{value:.4g} {units} at omega = {omega:.4g} rad/s, above the '
                    f"simulator's limit {limit:g} {units}")
    return None


def horizon_times(schedule: OmegaSchedule, now: float, horizon: float,
                  spacing: float, windings: WindingSchedule | None = None) -> np.ndarray:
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
    if windings is not None:
        ramps = np.union1d(ramps, windings.boundaries(now, now + horizon) - now)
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
    """
    Publishes joint_trajectory, gait/omega, gait/celerity and gait/winding_angle.

    Listens to gait/omega_cmd and gait/winding_angle_cmd.
    """

    def __init__(self, **kwargs):
        super().__init__('snake_gait', **kwargs)
        self.parameters = NodeParameters(self, TABLE, check=self._check_parameters)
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
        reason = winding_reason(self._serpenoid, gait.winding_angle, gait.winding_angle,
                                gait.omega, 0.0)
        if reason:
            raise ValueError(reason)

        # φ(t), ω(t) on the node clock; created at the first clock reading.
        self._initial_omega = gait.omega
        self._initial_winding = gait.winding_angle
        self._schedule = None
        self._windings = None
        self._t_last = None

        self._trajectory_pub = self.create_publisher(
            JointTrajectory, 'joint_trajectory', TRAJECTORY_QOS)
        self._omega_pub = self.create_publisher(Float64, 'gait/omega', COMMAND_QOS)
        self._celerity_pub = self.create_publisher(Float64, 'gait/celerity', COMMAND_QOS)
        self._winding_pub = self.create_publisher(Float64, 'gait/winding_angle', COMMAND_QOS)
        self.create_subscription(Float64, 'gait/omega_cmd', self._on_omega_cmd, COMMAND_QOS)
        self.create_subscription(Float64, 'gait/winding_angle_cmd', self._on_winding_cmd,
                                 COMMAND_QOS)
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

    def _check_parameters(self, changes, current):
        """Return the node's own reason to refuse a set (a winding angle past the joint limits)."""
        if 'winding_angle' not in changes:
            return None
        return self._winding_reason(changes['winding_angle'], changes.get(
            'amplitude_ramp_time', current['amplitude_ramp_time']))

    def _winding_reason(self, alpha, ramp_time):
        """Say why ``alpha`` is refused at the ω in use and the ω pending, or None."""
        if self._windings is None:
            now_alpha, omega = self._initial_winding, self._initial_omega
        else:
            now_alpha = self._windings.target
            omega = self._schedule.fastest
        omega = max(omega, float(self._value('omega')))
        return winding_reason(self._serpenoid, now_alpha, alpha, omega, ramp_time)

    def _apply_parameters(self, parameters) -> None:
        for parameter in parameters:        # in order: an omega ramps by the settings so far
            if parameter.name in SETTING_NAMES:
                setattr(self._settings, parameter.name, parameter.value)
            elif parameter.name == 'omega':
                self._command_omega(float(parameter.value))
            elif parameter.name == 'winding_angle':
                self._command_winding(float(parameter.value))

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

    def _on_winding_cmd(self, msg: Float64) -> None:
        reason = (TABLE.reason({'winding_angle': msg.data}, self.parameters.current())
                  or self._winding_reason(msg.data, self._settings.amplitude_ramp_time))
        if reason is None and msg.data == self._value('winding_angle'):
            return
        if reason is None:
            # Through the parameter, so that the angle read back is the angle in use (a
            # command: not logged).
            with self.parameters.quiet():
                result = self.set_parameters([Parameter('winding_angle', Parameter.Type.DOUBLE,
                                                        msg.data)])[0]
            reason = None if result.successful else result.reason
        if reason:
            self.rejected_commands += 1
            self.get_logger().warning(
                f'gait/winding_angle_cmd ignored: {reason} ({self.rejected_commands} ignored)',
                throttle_duration_sec=2.0)

    def _command_winding(self, alpha: float) -> None:
        """Ramp the amplitude to ``alpha`` from ``omega_lead_time`` after now, and publish."""
        now = self._now()
        if self._windings is None or now is None:
            self._initial_winding = alpha
            return
        if alpha == self._windings.target:
            return
        settings = self._settings
        self._windings.command(now, alpha, settings.amplitude_ramp_time,
                               settings.omega_lead_time)
        self._publish()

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
            self._windings = WindingSchedule(self._initial_winding, origin)
        elif now < self._t_last:
            # The clock went back (simulator restarted): keep φ and ω, re-anchor.
            self._schedule.rebase(self._t_last, now, self._settings.omega_ramp_time)
            self._windings.rebase(self._t_last, now, self._settings.amplitude_ramp_time)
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
        self._windings.rebase(before, now, self._settings.amplitude_ramp_time)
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
        self._windings.forget_before(now)
        _, omega, _ = self._schedule.sample(now)
        msg = JointTrajectory()
        if self._settings.time_grid:
            stamp_ns, offsets_ns, absolute = grid_times(
                now_time.nanoseconds, self._settings.horizon, self._spacing(float(omega)))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            durations = [divmod(int(offset), 1_000_000_000) for offset in offsets_ns]
        else:
            times = horizon_times(self._schedule, now, self._settings.horizon,
                                  self._spacing(float(omega)), self._windings)
            absolute = now + times
            msg.header.stamp = now_time.to_msg()
            durations = None
        phases, omegas, omega_dots = self._schedule.sample(absolute)
        windings = self._windings.sample(absolute)
        q, qd, qdd = self._serpenoid.joint_motion(phases, omegas, omega_dots,  # Eqs. 16-18
                                                  winding=windings)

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
        self._winding_pub.publish(Float64(data=float(windings[0][0])))


def main(args=None):
    spin_node(GaitNode, args, node_name='snake_gait', description=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
