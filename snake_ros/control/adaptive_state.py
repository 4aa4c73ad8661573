"""
The ground-adaptive controller's parts: its tunables, the slip plateau, the trial at one ω.

``GroundAdaptiveSettings`` checks the tunables; ``Plateau`` learns P online as a
median; ``Trial`` holds the cycles at the ω being tried and gives the verdict on it;
``settle_bias`` says which way the first cycle after a change of ω is biased and
``speed_match`` which ω gives the speed the robot makes.  The
controller that uses them is ``ground_adaptive.GroundAdaptiveController``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Optional

from ..model.separation import NO_PLATEAU_SLIP, SEPARATION_THRESHOLD_PP
from ..model.validation import check_count, check_positive, check_range

ON, OFF, WAIT = 'on', 'off', 'wait'  # verdicts on the ω being tried


@dataclass(frozen=True)
class GroundAdaptiveSettings:
    """The controller's tunables; pp are percentage points of slip, the rest ratios."""

    growth: float = 2.0                  # ω × this per on-verdict while ramping
    probe_growth: float = 1.4            # the same, ramping again after a probe
    tolerance: float = 0.05              # relative width the bracket is closed to
    target_pp: float = 0.5               # excess over P still 'on'
    band_pp: float = SEPARATION_THRESHOLD_PP   # excess over P that is off while holding
    probe_step: float = 0.04             # a probe is at ω × (1 + this)
    probe_interval: int = 4              # cycles on the plateau between probes
    probe_interval_max: int = 8
    probe_drop_pp: float = 0.15          # a drop of slip below the hold that probes at once
    edge_pp: float = 0.15                # excess of a trusted on-cycle near separation
    transient_ratio: float = 0.3         # decay of the settle transient per cycle
    max_settle_cycles: int = 4           # cycles after which the last one decides
    omega_tolerance: float = 0.02        # a cycle further from our ω is not ours
    no_grip_slip: float = NO_PLATEAU_SLIP   # slip (%) above which there is no plateau

    def __post_init__(self):
        pp = 'percentage points'
        checked = {
            'growth': check_range('growth', self.growth, 1.0, 100.0, low_open=True, units='1'),
            'probe_growth': check_range('probe_growth', self.probe_growth, 1.0, 100.0,
                                        low_open=True, units='1'),
            'tolerance': check_range('tolerance', self.tolerance, 0.0, 1.0, low_open=True,
                                     units='1'),
            'band_pp': check_positive('band_pp', self.band_pp, pp)}
        checked['target_pp'] = check_range('target_pp', self.target_pp, 0.0, checked['band_pp'],
                                           low_open=True, units=f'{pp}, at most band_pp')
        checked['probe_step'] = check_range('probe_step', self.probe_step, 0.0, 10.0,
                                            low_open=True, units='1')
        checked['probe_interval'] = check_count('probe_interval', self.probe_interval, 1, 10000)
        checked['probe_interval_max'] = check_count(
            'probe_interval_max', self.probe_interval_max, self.probe_interval, 10000)
        checked['probe_drop_pp'] = check_positive('probe_drop_pp', self.probe_drop_pp, pp)
        checked['edge_pp'] = check_range('edge_pp', self.edge_pp, 0.0, checked['target_pp'],
                                         units=f'{pp}, at most target_pp')
        checked['transient_ratio'] = check_range('transient_ratio', self.transient_ratio,
                                                 0.0, 0.95, units='1')
        checked['max_settle_cycles'] = check_count('max_settle_cycles', self.max_settle_cycles,
                                                   2, 100)
        checked['omega_tolerance'] = check_range('omega_tolerance', self.omega_tolerance, 0.0,
                                                 0.5, low_open=True, units='1')
        checked['no_grip_slip'] = check_range('no_grip_slip', self.no_grip_slip, 0.0, 100.0,
                                              low_open=True, units='%')
        for name, value in checked.items():
            object.__setattr__(self, name, value)


class Plateau:
    """The slip plateau P (%): the median of the last seven cycles found on it."""

    def __init__(self):
        self._samples = deque(maxlen=7)      # slip factors found on the plateau, %
        self.value = None                    # P, %
        self.omega = None                    # ω of the first plateau cycle (rad/s)
        self.confirmed = False               # seen on the plateau well above that ω

    def add(self, slip: float) -> None:
        self._samples.append(slip)
        ordered = sorted(self._samples)
        n = len(ordered)
        self.value = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])

    def clear(self) -> None:
        """Forget the samples (the next ``add`` sets P anew)."""
        self._samples.clear()


class Trial:
    """The cycles at the ω being tried: their slip factors and the bias of the first."""

    def __init__(self, bias: int):
        self.readings = []                   # slip factors at this ω, %
        self.bias = bias                     # +1 settle cycle biased high, -1 low, 0 neither

    def verdict(self, plateau: float, settings: GroundAdaptiveSettings) -> str:
        """Return on / off / wait for this ω, from its cycles so far."""
        excess = [s - plateau for s in self.readings]
        last = excess[-1]
        target = settings.target_pp
        if self.bias > 0 and last <= target:
            return ON        # biased high, and still on
        if self.bias < 0 and last > target:
            return OFF       # biased low, and still off
        if len(excess) == 1:
            return WAIT
        # what the transient may still add, if it keeps decaying by transient_ratio a cycle
        rho = settings.transient_ratio
        predicted = last + (last - excess[-2]) * rho / (1.0 - rho)
        if last <= target and predicted <= target:
            return ON
        if last > target and predicted > target:
            return OFF
        if len(excess) >= settings.max_settle_cycles:
            return ON if last <= target else OFF
        return WAIT

    def near_edge(self, slip: float, plateau: float, edge_pp: float) -> bool:
        """Return True for a trusted on-cycle whose slip already creeps above the plateau."""
        trusted = len(self.readings) >= 2 or self.bias <= 0
        return trusted and slip - plateau > edge_pp


def settle_bias(omega: float, omega_new: float, speeds, wavenumber: Optional[float],
                plateau: Optional[float]) -> int:
    """Return the sign of the speed change ``omega_new`` asks of the robot (+1: speed up).

    ``speeds``: |v1x| of the last two cycles at any ω (m/s), newest last.
    """
    if not speeds or wavenumber is None or plateau is None:
        return 1 if omega_new > omega else -1
    no_slip_speed = omega_new / wavenumber * (1.0 - plateau / 100.0)
    change = no_slip_speed - speeds[-1]
    if abs(change) > 0.02 * no_slip_speed:
        return 1 if change > 0.0 else -1
    if len(speeds) == 2:   # about matched: the robot's own trend goes on
        trend = speeds[-1] - speeds[-2]
        if abs(trend) > 0.002 * no_slip_speed:
            return 1 if trend > 0.0 else -1
    return 0


def speed_match(omega: float, slip: float, plateau: float) -> float:
    """Return the ω whose no-slip speed c (1 − P) is the speed made at ``omega`` (Eq. 20)."""
    return omega * (100.0 - slip) / (100.0 - plateau)
