"""
bringup's status line (``--status-period S``, default 10 s of wall time, 0 = off).

Every S seconds of wall time one line on standard output:

    bringup: status: sim time 52.3 s, real-time factor 1.00, forward speed 0.255 m/s,
    slip 3.79 %, omega 1.745 rad/s, adaptation measuring

(one line; the real-time factor is the sim time over the wall time since the last line;
the forward speed and the slip are those of the last complete cycle, as the adaptation
measured them, "-" before the first). On stop, a summary of the same figures over the
whole run:

    bringup: summary: sim time 120.4 s in 120.2 s of wall time, real-time factor 1.00,
    34 cycles; last cycle: forward speed 0.255 m/s, slip 3.79 %, omega 1.745 rad/s,
    adaptation measuring
"""

import sys
import time

from rclpy.clock import Clock
from rclpy.clock import ClockType

DEFAULT_PERIOD_S = 10.0


def _number(value, digits, units):
    return '-' if value is None else f'{value:.{digits}f}{units}'


class StatusLine:
    """The status line of one bringup: the three nodes, read in the simulator's executor."""

    def __init__(self, nodes, period=DEFAULT_PERIOD_S, prog='bringup', out=None,
                 wall=time.monotonic):
        by_name = {node.get_name(): node for node in nodes}
        self._sim = by_name['snake_simulator']
        self._gait = by_name['snake_gait']
        self._adaptation = by_name['snake_adaptation']
        self._prog = prog
        self._out = out or sys.stdout
        self._wall = wall
        self._start = self._last = (wall(), self._sim.simulation.t)
        self.period = period
        self._timer = None
        if period > 0.0:
            self._timer = self._sim.create_timer(
                period, self.report, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _figures(self):
        adaptation = self._adaptation
        return (f'forward speed {_number(adaptation.last_speed, 3, " m/s")}, '
                f'slip {_number(adaptation.last_slip, 2, " %")}, '
                f'omega {_number(self._gait.omega_published, 3, " rad/s")}, '
                f'adaptation {adaptation.state}')

    def _write(self, text):
        try:
            self._out.write(f'{self._prog}: {text}\n')
            self._out.flush()
        except (OSError, ValueError):     # standard output closed (a pipe's reader left)
            pass

    @staticmethod
    def _factor(before, now):
        wall = now[0] - before[0]
        return max(0.0, now[1] - before[1]) / wall if wall > 0.0 else 0.0

    def line(self) -> str:
        """Return the status now; the real-time factor is over the time since the last line."""
        now = (self._wall(), self._sim.simulation.t)
        before, self._last = self._last, now
        return (f'status: sim time {now[1]:.1f} s, real-time factor '
                f'{self._factor(before, now):.2f}, {self._figures()}')

    def report(self) -> None:
        """Print the status line (the timer's callback)."""
        self._write(self.line())

    def summary(self) -> str:
        """Return the figures over the whole run."""
        now = (self._wall(), self._sim.simulation.t)
        return (f'summary: sim time {now[1]:.1f} s in {now[0] - self._start[0]:.1f} s of wall '
                f'time, real-time factor {self._factor(self._start, now):.2f}, '
                f'{self._adaptation.cycles} cycles; last cycle: {self._figures()}')

    def finish(self) -> None:
        """Print the summary (unless the status line is off)."""
        if self.period > 0.0:
            self._write(self.summary())
