"""
Pacing of the snake simulator: which publish periods run when (no rclpy).

A :class:`Pacer` owns the simulation's progress in time: the joint trajectory in force,
the wait for the next one (at most ``trajectory_wait`` s of wall time, then the joints
hold), the catch-up with the wall clock (MAX_CATCH_UP_PERIODS), the tick budget at
real_time_factor 0 (TICK_BUDGET_S, MAX_TICK_SIM_S), refused steps, pause and the period
count. The simulator node drives it from a steady wall timer through
:class:`PacingHooks` (queued trajectories, publishing, the timer, logging); tests drive
it with a clock of their own.
"""

import math
import threading
import time
from typing import NamedTuple, Optional

import numpy as np

from snake_ros.model.dynamics import joint_torques
from snake_ros.model.dynamics import NonFiniteStep
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.trajectory import hold
from snake_ros.model.trajectory import Trajectory
from snake_ros.nodes.motion import MOTION_BLOCK_PERIODS
from snake_ros.nodes.motion import MotionSampler
from snake_ros.nodes.motion import TIME_EPS

# At most this many publish periods are run in one tick to catch up with the wall
# clock; a longer lag is dropped (the real-time factor falls below the target).
MAX_CATCH_UP_PERIODS = 5
WARN_THROTTLE_S = 1.0
# With real_time_factor 0, one tick runs publish periods for this much wall time, and
# at most MAX_TICK_SIM_S of sim time, before it yields to the executor. A turn of
# the executor costs ~0.1 ms in rclpy, and in bringup each turn also brings a new
# trajectory from the gait (~0.6 ms for both nodes), so a turn per 5 ms keeps that
# overhead near 10 %. The sim-time cap keeps the command source's lag (one tick) well
# inside its horizon (the gait's is 3 s), and a tick's odom (100 per s of sim time)
# inside the adaptation's queue.
TICK_BUDGET_S = 0.005
MAX_TICK_SIM_S = 1.0
# Wall period of the physics timer while it waits for a joint_trajectory.
WAIT_POLL_S = 0.001


def head_pose(x: float, y: float, yaw: float) -> tuple:
    """Model pose (x, y, theta_1) of head_link at (x, y) with ``yaw``: F_1 turned by pi."""
    return (x, y, yaw - math.pi)


class PeriodState(NamedTuple):
    """The state at the end of one publish period, as the outputs publish it."""

    index: int          # publish periods run before this one since start
    t: float            # sim time, s
    pose: np.ndarray    # (x, y, theta_1)
    eta: np.ndarray     # (V_1x, V_1y, omega_1)
    q: np.ndarray       # joint motion applied at t
    qd: np.ndarray
    qdd: np.ndarray
    current: bool       # t is the simulation's time now
    effort: Optional[np.ndarray] = None    # joint torques at t (when joint_states is wanted)


class PacingHooks:
    """What a Pacer needs from its node; here every hook does nothing (override them)."""

    def take_trajectories(self) -> None:
        """Hand every joint_trajectory already received to the pacer (Pacer.command)."""

    def refresh_outputs(self) -> None:
        """Check which outputs have subscribers (once per tick)."""

    def wants_joint_states(self) -> bool:
        """Tell whether joint_states has a subscriber."""
        return False

    def publish_state(self, state: PeriodState) -> None:
        """Publish the state at the end of a period."""

    def publish_clock(self, jumped: bool = False) -> None:
        """Publish the sim time now on /clock (``jumped``: time was set back)."""

    def timer_period_changed(self, period: float) -> None:
        """Fire the physics timer every ``period`` s of wall time from now (0: back to back)."""

    def log(self, level: str, text: str, throttle: bool = False) -> None:
        """Log ``text`` at ``level`` ('info', 'warning', 'error'); ``throttle``: repeated."""


class Pacer:
    """
    Runs a SnakeSimulation in publish periods, paced against a wall clock.

    ``clock`` returns wall time in s (monotonic). Ticks, steps, commands and resets take
    ``lock`` (reentrant), which the node also holds around its own uses of ``sim``.
    """

    def __init__(self, sim: SnakeSimulation, hooks: PacingHooks, publish_rate: float, *,
                 real_time_factor: float, trajectory_wait: float, initial_pose,
                 max_tick_periods: int, clock=time.monotonic):
        self.lock = threading.RLock()
        self.sim = sim
        self.trajectory_wait = trajectory_wait
        self.initial_pose = tuple(initial_pose)
        self._hooks = hooks
        self._clock = clock
        self._max_tick_periods = max_tick_periods
        self.substeps = max(1, int(round(1.0 / (publish_rate * sim.dt))))
        self.period = self.substeps * sim.dt
        self._motion = MotionSampler(sim.dt, self.substeps, sim.robot.num_joints)
        self._real_time_factor = real_time_factor
        self._trajectory: Optional[Trajectory] = None    # None: hold q = 0 at rest
        self._paused = False
        self._wait_started = None       # wall time the physics began to wait, or None
        self._waited_out = None         # trajectory that already used up its wait
        self._refusing = False          # the last advance was refused as non-finite
        self._periods = 0               # publish periods run since start
        self._wall_reference = clock()
        self._periods_done = 0          # periods run since _wall_reference
        n = sim.robot.num_joints
        sim.reset(np.zeros(n), np.zeros(n), pose=self.initial_pose, t=0.0)

    # ------------------------------------------------------------ state

    @property
    def trajectory(self) -> Optional[Trajectory]:
        """Return the joint trajectory in force (None before the first: joints straight)."""
        return self._trajectory

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def wait_started(self) -> Optional[float]:
        """Wall time (clock) at which the physics began to wait for a trajectory, or None."""
        return self._wait_started

    @property
    def waited_out(self) -> Optional[Trajectory]:
        """Return the trajectory that has used up its wait (the joints hold after it), or None."""
        return self._waited_out

    @property
    def periods(self) -> int:
        """Publish periods run since start."""
        return self._periods

    @property
    def real_time_factor(self) -> float:
        return self._real_time_factor

    def set_real_time_factor(self, value: float) -> None:
        """Sim time per wall time from now on (0 = as fast as possible)."""
        with self.lock:
            self._real_time_factor = value
            self._retime()
            self.restart()

    def timer_period(self) -> float:
        """Wall period of the physics timer (s); 0 fires back to back."""
        if self._paused:
            return self.period        # /clock at publish_rate of wall time while paused
        if self._real_time_factor <= 0.0:
            return WAIT_POLL_S if self._wait_started is not None else 0.0
        return self.period / self._real_time_factor

    def restart(self) -> None:
        """Count the periods due from the wall time now (nothing is owed from before)."""
        self._wall_reference = self._clock()
        self._periods_done = 0

    def set_paused(self, paused: bool) -> None:
        """Pause the physics (ticks publish /clock only) or play it again."""
        with self.lock:
            if self._paused == paused:
                return
            self._paused = paused
            # A pause suspends a wait for a trajectory: paused, the simulator is not
            # waiting, and the wall time paused is no part of trajectory_wait (play starts
            # a whole wait again if one is still needed).
            self._wait_started = None
            self._retime()
            if not paused:
                self.restart()

    def _retime(self):
        self._hooks.timer_period_changed(self.timer_period())

    # ------------------------------------------------------------ commands

    def command(self, trajectory: Trajectory) -> None:
        """Put ``trajectory`` in force (validated by the caller)."""
        with self.lock:
            self._trajectory = trajectory
            if trajectory.end_time < self.sim.t + self.period - TIME_EPS:
                # No horizon (e.g. one point at time_from_start 0): nothing to wait for;
                # waiting would let a stream of such messages stall the physics.
                self._waited_out = trajectory

    def _commanded(self, t):
        """(q, q̇) the trajectory in force commands at ``t`` (zero before the first)."""
        if self._trajectory is None:
            zeros = np.zeros(self.sim.robot.num_joints)
            return zeros, zeros
        q, qd, _ = self._trajectory.sample(t)
        return q, qd

    def reset_robot(self) -> float:
        """Robot to initial_pose at rest, joints on the commanded motion; returns sim time."""
        with self.lock:
            now = self.sim.t
            q, qd = self._commanded(now)
            self.sim.reset(q, qd, pose=self.initial_pose, t=now)
            return now

    def set_head_state(self, pose, eta) -> None:
        """Head pose (x, y, theta_1) and twist (V_1x, V_1y, omega_1) now; joints as commanded."""
        with self.lock:
            now = self.sim.t
            q, qd = self._commanded(now)
            self.sim.reset(q, qd, pose=pose, eta=eta, t=now)

    def reset_all(self) -> None:
        """As if started again: time 0, initial_pose at rest, joints straight (q = 0)."""
        with self.lock:
            n = self.sim.robot.num_joints
            self._trajectory = None
            self.sim.reset(np.zeros(n), np.zeros(n), pose=self.initial_pose, t=0.0)
            self._after_time_change()

    def reset_time(self) -> float:
        """Sim time back to 0, the motion goes on (trajectory shifted); returns the shift."""
        with self.lock:
            sim = self.sim
            shift = sim.t
            if self._trajectory is not None:
                self._trajectory = Trajectory(self._trajectory.points,
                                              self._trajectory.start_time - shift)
            sim.reset(sim.q, sim.qd, pose=sim.pose, eta=sim.eta, t=0.0)
            self._after_time_change()
            return shift

    def _after_time_change(self):
        self._motion.clear()
        self._waited_out = None
        if self._wait_started is not None:
            self._end_wait()
        self.restart()
        self._hooks.publish_clock(jumped=True)   # every use_sim_time node sees the jump

    # ------------------------------------------------------------ ticks

    def tick(self) -> None:
        """One turn of the physics timer: run the periods that are due and publish them."""
        with self.lock:
            hooks = self._hooks
            hooks.refresh_outputs()
            if self._paused:
                hooks.publish_clock()
            elif self._real_time_factor <= 0.0:
                self._tick_free_run()
            else:
                self._tick_paced()

    def _tick_free_run(self):
        """As fast as possible, for up to TICK_BUDGET_S, then back to the executor."""
        hooks = self._hooks
        hooks.take_trajectories()
        deadline = self._clock() + TICK_BUDGET_S
        sim_deadline = self.sim.t + MAX_TICK_SIM_S - TIME_EPS
        periods = 0
        while self.ready_to_step():
            done = self.run_periods(min(MOTION_BLOCK_PERIODS, self._max_tick_periods - periods))
            periods += done
            if not done or periods >= self._max_tick_periods:
                break
            if self._clock() >= deadline or self.sim.t >= sim_deadline:
                break
        # The time reached goes out now, so that the command source, which runs next,
        # stamps its trajectory with it (the thinned /clock may lag).
        hooks.publish_clock()

    def _tick_paced(self):
        """
        Return the periods due at real_time_factor since restart().

        MAX_CATCH_UP_PERIODS at most.
        """
        elapsed = (self._clock() - self._wall_reference) * self._real_time_factor
        periods = int(elapsed / self.period + 1e-6) - self._periods_done
        lagging = periods > MAX_CATCH_UP_PERIODS
        due = min(periods, MAX_CATCH_UP_PERIODS)
        while due > 0:
            if not self.ready_to_step():
                return
            done = self.run_periods(due)
            if not done:          # refused (non-finite): try again next tick
                self.restart()
                return
            self._periods_done += done
            due -= done
        if lagging:       # drop the rest of the lag: the real-time factor falls short
            self.restart()

    def step(self, wanted: int) -> Optional[int]:
        """
        Run up to ``wanted`` periods now, then publish /clock (a step of a paused simulation).

        Returns how many ran, or None while the physics waits for a joint trajectory: it
        first takes the trajectories already received and, like the free run, waits up to
        trajectory_wait s of wall time for a new one (the caller tries again later).
        """
        with self.lock:
            self._hooks.take_trajectories()
            if not self.ready_to_step():
                return None
            self._hooks.refresh_outputs()
            done = self.run_periods(wanted)
            self._hooks.publish_clock()
            return done

    def take_trajectories(self) -> None:
        """Put the joint trajectories already received in force (the newest wins)."""
        with self.lock:
            self._hooks.take_trajectories()

    def step_period(self) -> int:
        """Advance one publish period and publish its state, whatever the pacing."""
        with self.lock:
            return self.run_periods(1)

    def ready_to_step(self) -> bool:
        """
        Tell whether the physics may step.

        False while the physics waits for a joint trajectory (``trajectory_wait``).
        It waits when the trajectory in force ends within the next publish period, for
        at most ``trajectory_wait`` s of wall time; then it holds the joints and goes on
        (and does not wait again for the same trajectory). So a command source that
        lags never makes the joints hold, and a dead one stalls the simulation for only
        that long.
        """
        trajectory = self._trajectory
        if (trajectory is None or self.trajectory_wait <= 0.0
                or trajectory is self._waited_out
                or trajectory.end_time >= self.sim.t + self.period - TIME_EPS):
            if self._wait_started is not None:
                self._end_wait()
            return True
        now = self._clock()
        if self._wait_started is None:
            self._wait_started = now
            self._retime()
            self._hooks.publish_clock()      # the command source must see the latest time
            return False
        if now - self._wait_started < self.trajectory_wait:
            return False
        self._waited_out = trajectory
        self._end_wait()
        self._hooks.log(
            'warning',
            f'no new joint_trajectory within trajectory_wait={self.trajectory_wait:g} s '
            f'(wall) at sim time {self.sim.t:.3f} s: the joints hold their last position',
            throttle=True)
        return True

    def _end_wait(self):
        self._wait_started = None
        self._retime()
        self.restart()

    # ------------------------------------------------------------ stepping

    def run_periods(self, wanted: int) -> int:
        """
        Advance up to ``wanted`` publish periods in one call of the model.

        Publishes the state at the end of each and returns how many ran (at least one,
        0 when the step was refused as non-finite). One call of SnakeSimulation.advance
        for several periods gives exactly the same states as one call per period. It
        stops where the trajectory in force would make the physics wait, and runs one
        period at a time when joint_states is wanted and the friction varies along x:
        the torques of the periods before the last need the state of a period, which
        only the simulation's own joint_torques() handles with friction zones.
        """
        sim = self.sim
        count = min(wanted, self._motion.periods_left(self._trajectory, sim.t),
                    self._periods_covered())
        if self._hooks.wants_joint_states() and not sim.zones.is_uniform:
            count = 1
        count = max(1, count)
        q, qd, qdd = self._motion.sample(self._trajectory, sim.t, count)
        try:
            record = sim.advance(q, qd, qdd)
        except NonFiniteStep as error:
            self._on_refused_step(error)
            return 0
        if self._refusing:
            self._refusing = False
            self._hooks.log('info', f'stepping again at sim time {sim.t:.3f} s '
                                    f'({sim.refused_steps} steps refused in all)')
        substeps, publish = self.substeps, self._hooks.publish_state
        torques = self._hooks.wants_joint_states()
        for index in range(count):
            last = (index + 1) * substeps - 1
            current = index == count - 1
            effort = None
            if torques:
                # The simulation's own torques at its current state (friction zones and
                # all); for an earlier period (uniform friction only, see above) the same
                # Eq. from that period's state.
                effort = sim.joint_torques() if current else joint_torques(
                    sim.robot, record.eta[last], q[last], qd[last], qdd[last])
            publish(PeriodState(
                self._periods, record.t[last], record.pose[last], record.eta[last],
                q[last], qd[last], qdd[last], current=current, effort=effort))
            self._periods += 1
        return count

    def _on_refused_step(self, error):
        """Keep the state, hold the joints where they are, log once until a step works."""
        self._trajectory = hold(self.sim.q, self.sim.t)
        self._waited_out = self._trajectory
        self._motion.clear()
        if not self._refusing:
            self._refusing = True
            self._hooks.log(
                'error',
                f'{error}. The joints hold at their last finite position; the state steps '
                'again once the inputs allow it (check mu_s, mu_k, friction_zones, '
                'friction_velocity_eps and the joint_trajectory)')

    def _periods_covered(self) -> int:
        """Whole publish periods from now that need no wait for a new trajectory."""
        trajectory = self._trajectory
        if (trajectory is None or self.trajectory_wait <= 0.0
                or trajectory is self._waited_out):
            return MOTION_BLOCK_PERIODS
        return int((trajectory.end_time - self.sim.t + TIME_EPS) // self.period)
