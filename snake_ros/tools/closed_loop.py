"""
The closed loop on the model: ``SnakeSimulation`` and a strategy, one cycle at a time.

``run_model`` runs a scenario as the nodes do it, stepping the model through
``runner.GaitRunner`` (its cycle measure): the gait's phase integral
(``OmegaSchedule``) reaches a new ω by the gait node's smoothstep ramp of
``omega_ramp_time`` that starts ``omega_lead_time`` after the command, and a cycle (2π
of phase at the new ω) starts when the ramp ends; the strategy sees every cycle and
judges the settle cycles itself.  A strategy that also sets the winding angle has it
reached by the gait node's ramp of ``amplitude_ramp_time`` (``gait.WindingSchedule``,
a smootherstep).  ``CycleRow`` is one row of adapt.csv, for either
engine.  No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Callable, Optional

import numpy as np

from .reporting import progress_bar
from .scenario import build_strategy, Scenario
from ..control.strategy import CycleMeasurement, Strategy
from ..model.dynamics import module_frames
from ..model.gait import OmegaSchedule, SerpenoidGait, WindingSchedule
from ..model.params import GaitParams, RobotParams
from ..model.runner import GaitRunner
from ..nodes.parameters import GAIT, SIMULATOR
from ..runtime.stop import check_stop

# The nodes' defaults of the loop's timing, from their parameter tables:
DEFAULT_RAMP_TIME = GAIT.row('omega_ramp_time').default     # s
DEFAULT_LEAD_TIME = GAIT.row('omega_lead_time').default     # s
DEFAULT_AMPLITUDE_RAMP_TIME = GAIT.row('amplitude_ramp_time').default   # s
DEFAULT_GAIT_PERIOD = GAIT.row('publish_period').default    # s
DEFAULT_DT = SIMULATOR.row('dt').default                    # s
DEFAULT_PUBLISH_RATE = SIMULATOR.row('publish_rate').default  # Hz
CSV_COLUMNS = ['time_s', 'omega_rad_s', 'celerity_m_s', 'v1x_m_s', 'slip_percent',
               'mu_s_head', 'state', 'winding_angle_rad', 'com_speed_m_s']


@dataclass(frozen=True)
class CycleRow:
    """One undulation cycle of a closed-loop run."""

    time_s: float          # end of the cycle, s
    omega_rad_s: float     # ω during the cycle
    celerity_m_s: float    # c = ω/k
    v1x_m_s: float         # cycle-mean forward head speed (+ = head-first), m/s
    slip_percent: float    # Eq. 21
    mu_s_head: float       # μ_s under the head wheel at the end of the cycle
    state: str             # strategy state in force during the cycle
    t_start: float = math.nan     # start of the cycle, s
    com_speed: float = math.nan   # D/T of the cycle (Eqs. 29-30), m/s
    head_x: float = math.nan      # world x of the head wheel at the end, m
    next_omega: float = math.nan  # the strategy's ω for the next cycle
    next_state: str = ''          # and its state
    winding_angle_rad: float = math.nan   # α_o in use during the cycle, rad

    @property
    def com_speed_m_s(self) -> float:
        """Return the CoM speed of the cycle (column ``com_speed_m_s``), m/s."""
        return self.com_speed


def crawl_pose(robot: RobotParams, gait: GaitParams, heading: float = 0.0):
    """
    Head pose (x, y, θ_1) at phase 0 that makes the robot crawl along ``heading``.

    Head-first, the robot moves along the chord from the tail end to the nose (one
    full wave on the body for K_n = 1), so θ_1 turns that chord onto ``heading``.
    """
    serpenoid = SerpenoidGait(robot, gait)
    q0, _, _ = serpenoid.joint_motion(0.0, gait.omega)
    origins, headings, _ = module_frames((0.0, 0.0, 0.0), q0, robot.module_length,
                                         robot.contact_offset)
    tail = origins[-1] + robot.module_length * np.array([math.cos(headings[-1]),
                                                         math.sin(headings[-1])])
    chord = origins[0] - tail
    theta = heading - math.atan2(chord[1], chord[0])
    return (0.0, 0.0, math.atan2(math.sin(theta), math.cos(theta)))


def run_model(scenario: Scenario, robot: RobotParams | None = None,
              gait: GaitParams | None = None, strategy: Strategy | None = None,
              dt: float = DEFAULT_DT, ramp_time: float = DEFAULT_RAMP_TIME,
              lead_time: float = DEFAULT_LEAD_TIME, cycles: Optional[int] = None,
              progress: bool = False,
              measurement_hook: Optional[Callable] = None,
              rows: Optional[list] = None, bag=None,
              amplitude_ramp_time: float = DEFAULT_AMPLITUDE_RAMP_TIME) -> list[CycleRow]:
    """
    Run the closed loop on the model, one cycle at a time.

    After each cycle the strategy's ω is commanded as the gait node does it: a
    smoothstep ramp of ``ramp_time`` starting ``lead_time`` after the command
    (``gait.OmegaSchedule``); the next cycle, 2π of phase at the new ω, starts when
    the ramp ends, as the adaptation node starts a fresh cycle at each change of the
    ω in use.  ``measurement_hook(measurement) -> measurement`` may alter what the
    strategy sees.  Each finished cycle is appended to ``rows`` (a new list by default)
    at once, so that a caller interrupted mid-run keeps the cycles that finished.
    ``bag`` (adapt_bag.ModelBagRecorder) records the run's topics.
    """
    robot = (robot or RobotParams()).replace(mu_s=scenario.mu_s,
                                             mu_k=scenario.mu_k(scenario.mu_s))
    gait = gait or GaitParams()
    strategy = strategy or build_strategy(scenario)
    first = strategy.reset(scenario.omega_start)
    omega = first.omega
    if first.winding_angle is not None:
        gait = gait.replace(winding_angle=first.winding_angle)
    runner = GaitRunner(robot, gait, scenario.zones)
    serpenoid = runner.serpenoid
    sim = runner.start(omega, dt, pose=crawl_pose(robot, gait))
    omegas = OmegaSchedule(omega, sim.t)
    windings = WindingSchedule(gait.winding_angle, sim.t)
    alpha = gait.winding_angle
    schedule = list(scenario.schedule)
    state = strategy.state
    # steps from a command to the end of its ramp (not measured)
    change_steps = int(math.ceil((lead_time + ramp_time) / dt - 1e-9))
    alpha_steps = int(math.ceil((lead_time + amplitude_ramp_time) / dt - 1e-9))
    total = cycles or scenario.cycles
    bar = progress_bar(total, f'adapt {scenario.name}', 'cycle', progress)
    rows = [] if rows is None else rows

    def advance(begin, end):
        """Integrate steps begin+1 .. end (sim.t is at step begin); return their V_1x."""
        count = end - begin
        times = sim.t + dt * np.arange(1, count + 1)
        phase, omega_now, omega_dot = omegas.sample(times)
        winding = windings.sample(times)
        q, qd, qdd = serpenoid.joint_motion(phase, omega_now, omega_dot,   # Eqs. 16-18
                                            winding=winding)
        speeds = []
        start = 0
        while start < count:
            stop = count
            if schedule:
                # step n of this call ends at sim.t + n dt; a change applies from its time on
                to_change = math.ceil((schedule[0][0] - sim.t) / dt - 1e-6)
                stop = min(count, start + max(to_change, 0))
            if stop > start:
                record = sim.advance(q[start:stop], qd[start:stop], qdd[start:stop])
                speeds.append(record.eta[:, 0])
                if bag is not None:
                    bag.steps(record, q[start:stop], qd[start:stop], qdd[start:stop],
                              np.broadcast_to(omega_now, (count,))[start:stop], sim.robot,
                              winding[0][start:stop])
            while schedule and sim.t >= schedule[0][0] - 1e-6 * dt:
                _, mu = schedule.pop(0)
                sim.set_robot(sim.robot.replace(mu_s=mu, mu_k=scenario.mu_k(mu)))
            start = stop
        return np.concatenate(speeds) if speeds else np.empty(0)

    for _ in range(total):
        check_stop()
        steps_to_change = 0
        if omega != omegas.target:
            omegas.command(sim.t, omega, ramp_time, lead_time)
            steps_to_change = max(change_steps, 1)
        if alpha != windings.target:
            windings.command(sim.t, alpha, amplitude_ramp_time, lead_time)
            steps_to_change = max(steps_to_change, alpha_steps, 1)
        if steps_to_change:
            advance(0, steps_to_change)
        steps = max(8, int(round(2.0 * math.pi / (omega * dt))))
        t_start = sim.t
        cycle = runner.measure(steps, omega, steps * dt, advance)
        mean_forward = -cycle.mean_v1x          # head-first positive
        celerity = cycle.celerity
        measurement = CycleMeasurement(sim.t, omega, celerity, mean_forward,
                                       com_speed=cycle.com_speed, winding_angle=alpha)
        seen = measurement_hook(measurement) if measurement_hook else measurement
        decision = strategy.update(seen)
        head_x = float(sim.module_centres()[0, 0])
        mu_head = (sim.zones.lookup(head_x)[0] if not sim.zones.is_uniform
                   else sim.robot.mu_s)
        rows.append(CycleRow(
            time_s=sim.t, omega_rad_s=omega, celerity_m_s=celerity, v1x_m_s=mean_forward,
            slip_percent=cycle.slip_percent, mu_s_head=mu_head,
            state=state, t_start=t_start, com_speed=cycle.com_speed,
            head_x=head_x, next_omega=decision.omega, next_state=decision.state,
            winding_angle_rad=alpha))
        if bag is not None:
            bag.cycle(sim.t, rows[-1].slip_percent)
        bar.update(1)
        omega, state = decision.omega, decision.state
        if decision.winding_angle is not None:
            alpha = decision.winding_angle
        if scenario.finished(sim.t, head_x):
            break
    bar.close()
    return rows


def noise_hook(sigma_pp: float, seed: int = 0) -> Optional[Callable]:
    """Make a measurement_hook that adds N(0, sigma_pp²) percentage points to the slip."""
    if not sigma_pp:
        return None
    rng = np.random.default_rng(seed)

    def hook(m: CycleMeasurement) -> CycleMeasurement:
        return replace(m, v1x=m.v1x - m.celerity * rng.normal(0.0, sigma_pp) / 100.0)
    return hook


def com_speed_between(samples, t0: float, t1: float) -> float:
    """|CoM(t1) − CoM(t0)| / (t1 − t0) from stamped samples (nan if they do not cover it)."""
    if len(samples) < 2 or samples[0][0] > t0 or samples[-1][0] < t1 - 0.02:
        return math.nan
    times = np.array([s[0] for s in samples])
    xs = np.array([s[1] for s in samples])
    ys = np.array([s[2] for s in samples])
    x0, y0 = np.interp(t0, times, xs), np.interp(t0, times, ys)
    x1, y1 = np.interp(t1, times, xs), np.interp(t1, times, ys)
    return float(math.hypot(x1 - x0, y1 - y0) / (t1 - t0))
