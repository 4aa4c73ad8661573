"""
Node ``snake_adaptation``: slip factor per undulation cycle, and ω from a strategy.

Subscribes to ``odom`` (forward head speed = twist.linear.x, head-first positive,
at the odometry's header.stamp), ``gait/omega`` (the ω in use, which gives the gait
phase) and ``gait/celerity`` (c).  A ``CycleMonitor`` cuts the odometry into complete
undulation cycles (2π of ∫ω dt); for each it publishes ``slip_factor`` = ε of Eq. 21
(``separation.slip_factor``, %) from the cycle-mean forward speed.  A change of the ω
in use starts a fresh cycle, so every cycle is at one ω.

With ``enabled`` true, every such cycle goes to the strategy
(``strategy.make_strategy``; the strategy decides which cycles after a change of ω
it trusts), and its ω goes out on ``gait/omega_cmd``; the node also re-sends its ω
whenever ``gait/omega`` shows a different one (a restarted gait).  With ``enabled``
false it only measures.

The strategy is also told the CoM speed of each cycle (|CoM(t_end) − CoM(t_start)| / T
from ``com``) and the winding angle in use (``gait/winding_angle``); a strategy that
tunes the winding angle (``fastest_gait``) has it sent on ``gait/winding_angle_cmd``.  A
change of the winding angle in use starts a fresh cycle too.
"""

from collections import deque

import copy
import math
import struct

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.serialization import deserialize_message
from snake_ros.nodes import ros_common
from std_msgs.msg import Float64

from . import diagnostics
from .param_table import NodeParameters
from .parameters import ADAPTATION as TABLE
from .qos import COMMAND_QOS
from .qos import STATE_QOS
from .rclpy_compat import odometry_reader_works
from .rclpy_compat import odometry_time_and_forward_speed
from .rclpy_compat import PolledCallbackGroup
from .rclpy_compat import take_messages
from .ros_common import spin_node

from ..control.cycle_monitor import CycleMonitor
from ..control.strategy import CycleMeasurement
from ..control.strategy import make_strategy
from ..model.separation import slip_factor

# odom as STATE_QOS, with as deep a queue as the publisher's history (100 s of
# 100 Hz samples): the cycle mean needs every sample, and at real_time_factor 0 the
# simulator publishes up to 1 s of sim time in one go (pacing.MAX_TICK_SIM_S).
ODOM_MEASURE_QOS = copy.copy(STATE_QOS)
COM_SAMPLES = 20000     # com samples kept (200 s at 100 Hz): more than any cycle measured
STRATEGY_PARAMETERS = ('strategy', 'omega_start', 'omega_min', 'omega_max')
# odom is taken from its queue every ODOM_POLL_S of wall time, at most ODOM_BATCH
# samples a time (see _take_odom).
ODOM_POLL_S = 0.01
ODOM_BATCH = 1000


class AdaptationNode(ros_common.SnakeNode):
    """Publishes slip_factor once per cycle and, when enabled, gait/omega_cmd."""

    def __init__(self, **kwargs):
        super().__init__('snake_adaptation', **kwargs)
        self.parameters = NodeParameters(self, TABLE, check=self._strategy_reason)
        values = self.parameters.values
        self._strategy = self._make_strategy(values)
        self._enabled = self.get_parameter('enabled').value
        self._gait_timeout = values['gait_timeout']

        self._monitor = CycleMonitor()      # a gap of over max_gap (s) restarts the cycle
        self._omega = None          # ω in use, from gait/omega
        self._measure_omega = None  # ω of the cycle being measured (odom timeline)
        self._pending = []          # (node clock s, ω): announced, not yet reached by odom
        self._celerity = None       # c in use, from gait/celerity
        self._gait_seen = None      # node clock (s) of the last gait/omega
        self._commanded = None      # ω this node wants, while enabled
        self.cycles = 0
        self.last_slip = None       # slip factor (%) of the last complete cycle
        self.last_speed = None      # its mean forward speed (m/s)
        self.rejected_samples = 0
        self._last_odom = None      # stamp of the last odom sample (s)
        self._largest_gap = 0.0     # largest odom gap in the cycle (s), for the debug log
        self._winding = math.nan    # α_o in use, from gait/winding_angle (rad)
        self._com = deque(maxlen=COM_SAMPLES)   # (t, x, y) of the CoM

        self._slip_pub = self.create_publisher(Float64, 'slip_factor', COMMAND_QOS)
        self._cmd_pub = self.create_publisher(Float64, 'gait/omega_cmd', COMMAND_QOS)
        self._winding_pub = self.create_publisher(Float64, 'gait/winding_angle_cmd',
                                                  COMMAND_QOS)
        # odom is taken serialized (raw), only its stamp and twist.linear.x are read,
        # and in batches, by a wall timer (PolledCallbackGroup).
        self._read_odom = (odometry_time_and_forward_speed if odometry_reader_works()
                           else self._read_odom_message)
        # The callback never runs (PolledCallbackGroup): _poll_odom takes the samples.
        self._odom_sub = self.create_subscription(
            Odometry, 'odom', lambda data: None, ODOM_MEASURE_QOS, raw=True,
            callback_group=PolledCallbackGroup())
        self._odom_timer = self.create_timer(
            ODOM_POLL_S, self._poll_odom, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(Float64, 'gait/omega', self._on_omega, COMMAND_QOS)
        self.create_subscription(Float64, 'gait/celerity', self._on_celerity, COMMAND_QOS)
        self.create_subscription(Float64, 'gait/winding_angle', self._on_winding, COMMAND_QOS)
        self.create_subscription(PointStamped, 'com', self._on_com, STATE_QOS)
        self.add_post_set_parameters_callback(self._apply_parameters)
        if self._enabled:
            self._start_adapting()
        self.diagnostics = diagnostics.Updater(self, diagnostics.AdaptationStatus(self))
        self.get_logger().info(
            f'slip factor per cycle; adaptation {"enabled" if self._enabled else "disabled"} '
            f'(strategy {values["strategy"]!r}, omega_start={values["omega_start"]:.4g} rad/s)')

    # ------------------------------------------------------------ parameters

    def _strategy_reason(self, changes, current):
        """Say why the strategy cannot be made with the values changed, or return None."""
        if not set(changes) & set(STRATEGY_PARAMETERS):
            return None
        values = {**current, **changes}
        try:
            self._make_strategy(values)
        except ValueError as error:
            if str(error).startswith('strategy'):    # already names the strategy
                return str(error)
            return f'strategy={values["strategy"]!r} is not allowed: {error}'
        return None

    def _make_strategy(self, values):
        return make_strategy(values['strategy'], omega_start=values['omega_start'],
                             omega_min=values['omega_min'], omega_max=values['omega_max'],
                             on_warning=self._strategy_warning)

    def _strategy_warning(self, text):
        self.get_logger().warning(text, throttle_duration_sec=2.0)

    def _apply_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        if 'gait_timeout' in names:
            self._gait_timeout = self.get_parameter('gait_timeout').value
        restart = False
        if names & set(STRATEGY_PARAMETERS):
            values = {name: self.get_parameter(name).value for name in STRATEGY_PARAMETERS}
            self._strategy = self._make_strategy(values)
            restart = self._enabled
        if 'enabled' in names:
            enabled = self.get_parameter('enabled').value
            restart = restart or (enabled and not self._enabled)
            self._enabled = enabled
            if not enabled:
                self._commanded = None
        if restart:
            self._start_adapting()

    def _start_adapting(self):
        omega_start = self.get_parameter('omega_start').value
        self._strategy.reset(omega_start)
        self._command(omega_start)
        if self._strategy.winding_angle is not None:
            self._winding_pub.publish(Float64(data=float(self._strategy.winding_angle)))

    def _command(self, omega):
        self._commanded = float(omega)
        self._cmd_pub.publish(Float64(data=self._commanded))

    # ------------------------------------------------------------ inputs

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    @property
    def gait_omega(self):
        """Return the ω in use (rad/s), from the last valid gait/omega; None before the first."""
        return self._omega

    @property
    def enabled(self) -> bool:
        return self._enabled

    @property
    def state(self) -> str:
        """Return the strategy's state while enabled; 'measuring' while it only measures."""
        return self._strategy.state if self._enabled else 'measuring'

    @property
    def plateau(self):
        """Return the slip plateau of the strategy in %, or None without one."""
        return getattr(self._strategy, 'plateau', None)

    @property
    def gait_alive(self) -> bool:
        """Tell whether gait/omega and gait/celerity came within gait_timeout."""
        return self._gait_alive()

    def _on_omega(self, msg: Float64) -> None:
        omega = msg.data
        if not (math.isfinite(omega) and omega > 0.0):
            self._warn_sample(f'gait/omega = {omega!r} ignored: must be in (0, inf) rad/s')
            return
        if omega != self._omega:
            # A new ω: the cycle in progress mixes two; start afresh. On sim time the
            # odom samples stamped before this moment are still at the old ω (at
            # real_time_factor 0 they can arrive later than this message), so the
            # new ω starts at the first sample stamped at or after now.
            self._omega = omega
            if self._measure_omega is None or not self.get_clock().ros_time_is_active:
                self._use_omega(omega)
            else:
                self._pending.append((self._now(), omega))
        self._gait_seen = self._now()
        if self._enabled and self._commanded is not None and omega != self._commanded:
            # The gait is not at our ω (it restarted, or is ramping): say it again.
            self._cmd_pub.publish(Float64(data=self._commanded))

    def _use_omega(self, omega):
        """Measure from now on at ``omega``: the cycle in progress is dropped."""
        self._monitor.reset()
        self._measure_omega = omega
        self._pending.clear()

    def _on_winding(self, msg: Float64) -> None:
        alpha = msg.data
        if not (math.isfinite(alpha) and 0.0 < alpha < 0.5 * math.pi):
            self._warn_sample(f'gait/winding_angle = {alpha!r} ignored: must be in (0, pi/2) '
                              'rad')
            return
        if alpha != self._winding and self._measure_omega is not None:
            # The amplitude changes: the cycle in progress mixes two gaits; start afresh.
            if self.get_clock().ros_time_is_active:
                self._pending.append((self._now(), self._pending[-1][1] if self._pending
                                      else self._measure_omega))
            else:
                self._use_omega(self._measure_omega)
        self._winding = alpha

    def _on_com(self, msg: PointStamped) -> None:
        t = ros_common.to_seconds(msg.header.stamp)
        x, y = msg.point.x, msg.point.y
        if not all(math.isfinite(v) for v in (t, x, y)):
            self._warn_sample('com ignored: not finite')
            return
        if self._com and t < self._com[-1][0]:
            self._com.clear()          # time went back (a simulator restart)
        self._com.append((t, x, y))

    def com_speed(self, t0: float, t1: float) -> float:
        """Return |CoM(t1) − CoM(t0)| / (t1 − t0) from ``com`` (nan where it has no samples)."""
        samples = self._com
        if len(samples) < 2 or samples[0][0] > t0 or samples[-1][0] < t1 - 0.02 or t1 <= t0:
            return math.nan

        def at(t):
            previous = samples[0]
            for sample in samples:      # newest last; a cycle is near the end
                if sample[0] >= t:
                    if sample[0] == previous[0]:
                        return sample[1], sample[2]
                    w = (t - previous[0]) / (sample[0] - previous[0])
                    return (previous[1] + w * (sample[1] - previous[1]),
                            previous[2] + w * (sample[2] - previous[2]))
                previous = sample
            return previous[1], previous[2]
        (x0, y0), (x1, y1) = at(t0), at(t1)
        return math.hypot(x1 - x0, y1 - y0) / (t1 - t0)

    def _on_celerity(self, msg: Float64) -> None:
        if not (math.isfinite(msg.data) and msg.data > 0.0):
            self._warn_sample(f'gait/celerity = {msg.data!r} ignored: must be in (0, inf) m/s')
            return
        self._celerity = msg.data

    def _gait_alive(self) -> bool:
        if self._omega is None or self._celerity is None or self._gait_seen is None:
            return False
        return self._now() - self._gait_seen <= self._gait_timeout

    @staticmethod
    def _read_odom_message(data: bytes):
        msg = deserialize_message(data, Odometry)
        return ros_common.to_seconds(msg.header.stamp), msg.twist.twist.linear.x

    def _take_odom(self) -> list:
        """Take the odom samples waiting (at most ODOM_BATCH), as (t, v_forward) in order."""
        read = self._read_odom
        result = []
        for raw in take_messages(self._odom_sub, raw=True, limit=ODOM_BATCH):
            try:
                sample = read(raw)
            except struct.error:
                sample = None
            if sample is None:      # not the encoding odometry_time_and_forward_speed reads
                sample = self._read_odom_message(raw)
            result.append(sample)
        return result

    def _poll_odom(self) -> None:
        """Wall timer: the odom samples that came since the last call."""
        samples = self._take_odom()
        if samples:
            self._on_odom_samples(samples)

    def _on_odom_samples(self, samples) -> None:
        if not self._gait_alive():
            # No gait: the joints hold, no undulation to measure.
            self._use_omega(self._omega)
            return
        for t, v_forward in samples:
            while self._pending and self._pending[0][0] <= t:
                self._monitor.reset()
                self._measure_omega = self._pending.pop(0)[1]
            try:
                cycles = self._monitor.add_sample(t, v_forward, self._measure_omega)
            except ValueError as error:
                self._warn_sample(f'odom ignored: {error}')
                continue
            if self._last_odom is not None and t > self._last_odom:
                self._largest_gap = max(self._largest_gap, t - self._last_odom)
            self._last_odom = t
            for cycle in cycles:
                self._on_cycle(cycle)

    def _warn_sample(self, text):
        self.rejected_samples += 1
        self.get_logger().warning(f'{text} ({self.rejected_samples} ignored)',
                                  throttle_duration_sec=2.0)

    def _on_cycle(self, cycle) -> None:
        # c = ω / k (Eq. 13) with the gait's fixed k: the celerity of the cycle's ω,
        # not the newest one (after a drop of ω that one is smaller, and the slip of
        # the last fast cycle came out at -50 %).
        omega = self._measure_omega
        celerity = self._celerity * omega / self._omega
        slip = slip_factor(celerity, cycle.mean_forward_speed)                 # Eq. 21
        self.cycles += 1
        self.last_slip, self.last_speed = slip, cycle.mean_forward_speed
        self._slip_pub.publish(Float64(data=slip))
        gap, self._largest_gap = self._largest_gap, 0.0
        if not self._enabled:
            return
        decision = self._strategy.update(CycleMeasurement(
            time=cycle.t_end, omega=omega, celerity=celerity,
            v1x=cycle.mean_forward_speed, com_speed=self.com_speed(cycle.t_start, cycle.t_end),
            winding_angle=self._winding))
        self.get_logger().debug(
            f'cycle at omega={omega:.4g} rad/s: slip={slip:.3g} % (odom gap up to '
            f'{gap * 1e3:.0f} ms) -> omega={decision.omega:.4g} rad/s ({decision.state})')
        self._command(decision.omega)
        if decision.winding_angle is not None and decision.winding_angle != self._winding:
            self._winding_pub.publish(Float64(data=float(decision.winding_angle)))


def main(args=None):
    spin_node(AdaptationNode, args, node_name='snake_adaptation',
              description=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
