"""
The one stepping loop: advance a SnakeSimulation along a serpenoid gait, measure each cycle.

In the manner of dm_control's environment loop: ``hold(omega)`` (or ``start``) sets the
robot going, ``cycle()`` advances one complete gait cycle and returns its ``CycleMeasure``.
The sweep's protocols (``protocols``), ``measures.run_gait``, the closed loop on the model
(``tools.closed_loop.run_model``) and the tests step the model through ``GaitRunner``; the
cycle mean itself is ``separation.cycle_mean``, which the adaptation node's
``CycleMonitor`` uses too.  No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from .dynamics import default_dt, SnakeSimulation, zero_momentum_head_velocity
from .gait import SerpenoidGait
from .params import FrictionZones, GaitParams, RobotParams
from .separation import cycle_mean, slip_factor

CHUNK_STEPS = 65536              # steps integrated per call, bounds memory at low ω


@dataclass(frozen=True)
class CycleMeasure:
    """One simulated cycle: the cycle means and where the cycle ended."""

    omega: float             # rad/s
    celerity: float          # c = ω/k, m/s
    mean_v1x: float          # signed cycle mean of V_1x in F_1, m/s
    v1x: float               # |mean_v1x|, m/s
    slip_percent: float      # Eq. 21, %
    com_speed: float         # D/T, Eqs. 29-30, m/s
    steps: int               # integration steps in the cycle
    dt: float                # s


@dataclass(frozen=True)
class StepState:
    """
    The state after one integration step.

    φ (rad), q (rad), q̇ (rad/s), head pose (x, y m, θ rad) and head twist η_1
    (m/s, m/s, rad/s in F_1).
    """

    phase: float
    q: np.ndarray
    qd: np.ndarray
    pose: np.ndarray
    eta: np.ndarray


class GaitRunner:
    """
    One continuous simulation, advanced one gait cycle at a time.

    ``hold(omega)`` sets the ω of the following cycles (rad/s); it may only be called at a
    cycle boundary, where the phase is φ = 2πn.  The first ``hold`` starts the robot at
    rest (head twist zero, joints on the gait at φ = 0).  Each ω gets its own step
    ``dt = T / round(T / dt_ω)`` (a whole number of steps per cycle), dt_ω being
    ``default_dt(ω)`` or the ``dt`` given; on a change of step the integrator restarts
    its two-step history.  Between changes of ω the phase is φ_0 + ω·dt·k over the held
    cycles.

    A caller with its own phase source (the closed loop's ω ramps) calls ``start`` and
    then ``measure`` with its own ``advance``.
    """

    def __init__(self, robot: RobotParams, gait: GaitParams, zones: FrictionZones | None = None,
                 dt_max: float = 2.0e-3, steps_per_cycle: int = 400):
        self.robot = robot
        self.serpenoid = SerpenoidGait(robot, gait)
        self.zones = zones
        self.dt_max = float(dt_max)
        self.steps_per_cycle = int(steps_per_cycle)
        self.sim: SnakeSimulation | None = None
        self.cycles = 0                 # complete cycles simulated so far
        self.omega: float | None = None
        self._block_phase = 0.0         # φ at the start of the current hold, rad
        self._block_steps = 0           # steps since the start of the current hold
        self._steps = 0
        self._dt = 0.0
        self._jump = False              # ω changed at this boundary: q̇ and η jump
        self.ends: tuple | None = None  # (first, last) StepState of the last cycle

    @property
    def phase(self) -> float:
        """φ now (rad)."""
        return self._block_phase + self.omega * self._dt * self._block_steps \
            if self.omega is not None else 0.0

    def step_for(self, omega: float, dt: float | None = None) -> tuple[int, float]:
        """Return (steps per cycle, dt in s) used at ω (rad/s), near ``dt`` if given."""
        period = self.serpenoid.period(omega)
        if dt is None:
            dt = default_dt(omega, self.dt_max, self.steps_per_cycle)
        steps = max(int(round(period / dt)), 4)
        return steps, period / steps

    def start(self, omega: float, dt: float, pose=None) -> SnakeSimulation:
        """Put the robot at rest on the gait at φ = 0 (η_1 = 0), stepping by ``dt``."""
        self.sim = SnakeSimulation(self.robot, self.zones, dt)
        q0, qd0, _ = self.serpenoid.joint_motion(0.0, omega)
        if pose is None:
            self.sim.reset(q0, qd0)
        else:
            self.sim.reset(q0, qd0, pose=pose)
        return self.sim

    def hold(self, omega: float, dt: float | None = None) -> None:
        """Run the following cycles at ω (rad/s), starting at the current boundary."""
        if not (math.isfinite(omega) and omega > 0.0):
            raise ValueError(f'omega = {omega!r} is not allowed: must be > 0 rad/s')
        steps, dt = self.step_for(omega, dt)
        if self.sim is None:
            self.start(omega, dt)
        else:
            self.sim.set_dt(dt)
            self._jump = float(omega) != self.omega
        self.omega = float(omega)
        self._steps, self._dt = steps, dt
        self._block_phase = 0.0 if self.cycles == 0 else 2.0 * math.pi * self.cycles
        self._block_steps = 0

    def measure(self, steps: int, omega: float, period: float,
                advance: Callable[[int, int], np.ndarray],
                v1x_start: float | None = None) -> CycleMeasure:
        """
        Measure the cycle that ``advance`` steps: ``steps`` steps of the held simulation.

        ``advance(begin, end)`` integrates steps begin+1 .. end of the cycle and returns
        their V_1x (m/s).  The cycle mean is the trapezoidal ``cycle_mean`` over the
        start sample (``v1x_start``, default the simulation's now) and every step; the CoM
        speed is D/T over ``period`` (s), Eqs. 29-30.
        """
        sim = self.sim
        com_start = sim.com()
        v1x_samples = np.empty(steps + 1)
        v1x_samples[0] = sim.eta[0] if v1x_start is None else v1x_start
        for begin in range(0, steps, CHUNK_STEPS):
            end = min(steps, begin + CHUNK_STEPS)
            v1x_samples[begin + 1:end + 1] = advance(begin, end)
        com_end = sim.com()
        mean_v1x = cycle_mean(v1x_samples)
        v1x = abs(mean_v1x)
        celerity = self.serpenoid.celerity(omega)
        com_speed = float(np.hypot(*(com_end - com_start))) / period        # Eqs. 29-30
        return CycleMeasure(omega, celerity, mean_v1x, v1x, slip_factor(celerity, v1x),
                            com_speed, steps, sim.dt)

    def cycle(self) -> CycleMeasure:
        """
        Simulate one complete cycle at the held ω and measure it.

        Long cycles are stepped in chunks of CHUNK_STEPS (same samples, same result), so
        memory stays bounded at low ω.  ``self.ends`` then holds the first and the last
        step of the cycle (``StepState``).
        """
        if self.sim is None:
            raise RuntimeError('GaitRunner.cycle() before hold(omega)')
        omega, steps, dt, sim = self.omega, self._steps, self._dt, self.sim
        v1x_start = None
        if self._jump:
            # The cycle starts just after the step in q̇: the composite momentum
            # M+ η_1 + M^T q̇ (Eq. 23) carries over, so η_1 jumps with q̇.
            _, qd_start, _ = self.serpenoid.joint_motion(self._block_phase, omega)
            v1x_start = (sim.eta + zero_momentum_head_velocity(self.robot, sim.q, qd_start)
                         - zero_momentum_head_velocity(self.robot, sim.q, sim.qd))[0]
            self._jump = False
        ends = []

        def advance(begin, end):
            phase = self._block_phase + omega * dt * np.arange(self._block_steps + begin + 1,
                                                               self._block_steps + end + 1)
            q, qd, _ = joints = self.serpenoid.joint_motion(phase, omega)
            record = sim.advance(*joints)
            if not ends:
                ends.append(StepState(float(phase[0]), q[0], qd[0], record.pose[0],
                                      record.eta[0]))
            ends[1:] = [StepState(float(phase[-1]), q[-1], qd[-1], record.pose[-1],
                                  record.eta[-1])]
            return record.eta[:, 0]

        measure = self.measure(steps, omega, self.serpenoid.period(omega), advance, v1x_start)
        self.ends = (ends[0], ends[-1])
        self._block_steps += steps
        self.cycles += 1
        return measure
