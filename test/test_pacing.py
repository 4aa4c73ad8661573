"""
The simulator's pacing (snake_ros.nodes.pacing.Pacer) on its own, without rclpy.

As joint_trajectory_controller's test_trajectory.cpp tests its Trajectory: a Pacer is
fed a clock and trajectories, and each test asserts which publish periods it steps,
when it waits, how it catches up and where it stops. The simulation is a stand-in
that only counts time (dm_control tests its environment with a mock Physics); one test
runs the real SnakeSimulation to check that blocks of periods step as one period at a
time does.
"""

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from snake_ros.model.dynamics import NonFiniteStep
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.params import FrictionZones
from snake_ros.model.params import RobotParams
from snake_ros.model.trajectory import hold
from snake_ros.model.trajectory import Trajectory
from snake_ros.model.trajectory import TrajectoryPoints
from snake_ros.nodes.pacing import MAX_CATCH_UP_PERIODS
from snake_ros.nodes.pacing import MOTION_BLOCK_PERIODS
from snake_ros.nodes.pacing import Pacer
from snake_ros.nodes.pacing import PacingHooks
from snake_ros.nodes.pacing import TICK_BUDGET_S
from snake_ros.nodes.pacing import WAIT_POLL_S

DT = 1e-3
PERIOD = 0.01             # publish_rate 100 Hz: 10 steps of dt
JOINTS = 2


class FakeClock:
    """Wall time that moves only when told to (``step``: s added at every reading)."""

    def __init__(self, step=0.0):
        self.now, self.step = 0.0, step

    def __call__(self):
        now = self.now
        self.now += self.step
        return now


class FakeSimulation:
    """Stands in for SnakeSimulation: t = t_reset + steps * dt; records every advance."""

    def __init__(self, joints=JOINTS, dt=DT):
        self.dt = dt
        self.robot = SimpleNamespace(num_joints=joints)
        self.zones = FrictionZones()
        self.advances = []          # rows of every advance call that stepped
        self.refuse = False
        self.refused_steps = 0
        self.reset(np.zeros(joints), np.zeros(joints))

    def reset(self, q, qd, pose=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0), t=0.0):
        self.q, self.qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        self.qdd = np.zeros_like(self.q)
        self.pose, self.eta = np.array(pose, dtype=float), np.array(eta, dtype=float)
        self._t_reset, self._steps = float(t), 0

    @property
    def t(self):
        return self._t_reset + self._steps * self.dt

    def joint_torques(self):
        return np.arange(len(self.q)) + self.t          # distinct per joint and time

    def advance(self, q, qd, qdd):
        rows = len(q)
        if self.refuse:
            self.refused_steps += rows
            raise NonFiniteStep(f'{rows} steps from t = {self.t:.6f} s refused: test')
        first = self._steps + 1
        self._steps += rows
        self.q, self.qd, self.qdd = q[-1].copy(), qd[-1].copy(), qdd[-1].copy()
        self.advances.append(rows)
        times = self._t_reset + self.dt * np.arange(first, self._steps + 1)
        return SimpleNamespace(t=times, pose=np.zeros((rows, 3)), eta=np.zeros((rows, 3)))


class Recorder(PacingHooks):
    """Hooks that record what the pacer publishes, logs and asks of the timer."""

    def __init__(self):
        self.pacer = None
        self.inbox = []             # trajectories "received", taken by take_trajectories
        self.states, self.clocks, self.timer_periods, self.logs = [], [], [], []
        self.joint_states = False

    def take_trajectories(self):
        while self.inbox:
            self.pacer.command(self.inbox.pop(0))

    def wants_joint_states(self):
        return self.joint_states

    def publish_state(self, state):
        self.states.append(state)

    def publish_clock(self, jumped=False):
        self.clocks.append((self.pacer.sim.t, jumped))

    def timer_period_changed(self, period):
        self.timer_periods.append(period)

    def log(self, level, text, throttle=False):
        self.logs.append((level, text))


def make(real_time_factor=1.0, trajectory_wait=1.0, max_tick_periods=1000, sim=None,
         clock=None, publish_rate=100.0):
    hooks = Recorder()
    pacer = Pacer(sim or FakeSimulation(), hooks, publish_rate,
                  real_time_factor=real_time_factor, trajectory_wait=trajectory_wait,
                  initial_pose=(1.0, 2.0, 0.5), max_tick_periods=max_tick_periods,
                  clock=clock or FakeClock())
    hooks.pacer = pacer
    return pacer, hooks


def ramp(start, duration, joints=JOINTS, to=0.5):
    """Joints from 0 to ``to`` rad linearly over ``duration`` s from ``start``."""
    points = TrajectoryPoints(times=np.array([0.0, duration]),
                              positions=np.array([[0.0] * joints, [to] * joints]))
    return Trajectory(points, start)


def stamps(hooks):
    return [round(state.t, 9) for state in hooks.states]


# ---------------------------------------------------------------- construction


def test_pacing_imports_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None; "
            'import snake_ros.nodes.pacing, snake_ros.nodes.motion; '
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120.0, env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "['rclpy']"       # only the blocked entry itself


@pytest.mark.parametrize('rate, substeps', [(100.0, 10), (300.0, 3), (2000.0, 1)])
def test_publish_period_is_a_whole_number_of_steps(rate, substeps):
    pacer, _ = make(publish_rate=rate)
    assert pacer.substeps == substeps
    assert pacer.period == pytest.approx(substeps * DT)


def test_starts_at_the_initial_pose_at_time_zero_with_nothing_in_force():
    pacer, hooks = make()
    assert pacer.sim.t == 0.0 and pacer.sim.pose.tolist() == [1.0, 2.0, 0.5]
    assert pacer.trajectory is None and pacer.periods == 0 and not pacer.paused
    assert hooks.states == [] and hooks.timer_periods == []


# ---------------------------------------------------------------- paced ticks


def test_a_paced_tick_runs_the_periods_due_by_the_wall_clock():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=1.0, clock=clock)
    pacer.tick()
    assert hooks.states == []                           # nothing due yet
    clock.now = 0.01
    pacer.tick()
    assert stamps(hooks) == [0.01]
    clock.now = 0.035                                   # 3.5 periods since start
    pacer.tick()
    assert stamps(hooks) == [0.01, 0.02, 0.03]
    assert [s.index for s in hooks.states] == [0, 1, 2] and pacer.periods == 3
    assert [s.current for s in hooks.states] == [True, False, True]   # one call for two


def test_real_time_factor_scales_the_periods_due_and_the_timer():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=4.0, clock=clock)
    assert pacer.timer_period() == pytest.approx(PERIOD / 4.0)
    clock.now = 0.01
    pacer.tick()
    assert stamps(hooks) == [0.01, 0.02, 0.03, 0.04]
    pacer.set_real_time_factor(0.0)
    assert hooks.timer_periods == [0.0]                 # back to back


def test_catch_up_is_limited_and_the_rest_of_the_lag_is_dropped():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=1.0, clock=clock)
    clock.now = 1.0                                     # 100 periods late
    pacer.tick()
    assert len(hooks.states) == MAX_CATCH_UP_PERIODS
    clock.now = 1.01
    pacer.tick()                                        # one period more, not 95
    assert len(hooks.states) == MAX_CATCH_UP_PERIODS + 1
    assert pacer.sim.t == pytest.approx((MAX_CATCH_UP_PERIODS + 1) * PERIOD)


# ---------------------------------------------------------------- free run


def test_a_free_run_tick_stops_at_max_tick_periods_in_blocks():
    pacer, hooks = make(real_time_factor=0.0, max_tick_periods=25)
    pacer.tick()
    assert pacer.sim.advances == [100, 100, 50]         # 10 + 10 + 5 periods of 10 steps
    assert len(hooks.states) == 25
    assert hooks.clocks == [(pytest.approx(0.25), False)]   # /clock of the time reached


def test_a_free_run_tick_stops_at_one_second_of_sim_time():
    pacer, hooks = make(real_time_factor=0.0)
    pacer.tick()
    assert len(hooks.states) == 100 and pacer.sim.t == pytest.approx(1.0)


def test_a_free_run_tick_stops_at_its_wall_budget():
    # Every reading of the clock takes 2 ms: the budget ends after the third block.
    pacer, hooks = make(real_time_factor=0.0, clock=FakeClock(step=0.4 * TICK_BUDGET_S))
    pacer.tick()
    assert len(hooks.states) == 3 * MOTION_BLOCK_PERIODS


def test_a_free_run_tick_takes_the_trajectories_received_first():
    pacer, hooks = make(real_time_factor=0.0, max_tick_periods=1)
    trajectory = ramp(0.0, 2.0)
    hooks.inbox.append(trajectory)
    pacer.tick()
    assert pacer.trajectory is trajectory
    np.testing.assert_allclose(hooks.states[0].q, trajectory.sample(0.01)[0])


# ---------------------------------------------------------------- waiting for commands


def test_waits_where_the_trajectory_runs_out_then_holds():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=0.0, trajectory_wait=0.3, clock=clock)
    trajectory = ramp(0.0, 0.055)
    pacer.command(trajectory)
    pacer.tick()
    assert pacer.sim.t == pytest.approx(0.05)            # the 6th period would outrun it
    assert pacer.wait_started == 0.0
    assert hooks.timer_periods == [WAIT_POLL_S]          # polls while it waits
    clock.now = 0.2
    pacer.tick()
    assert pacer.sim.t == pytest.approx(0.05) and pacer.wait_started == 0.0
    clock.now = 0.3                                      # trajectory_wait is over
    pacer.tick()
    assert pacer.wait_started is None and pacer.waited_out is trajectory
    assert hooks.timer_periods == [WAIT_POLL_S, 0.0]
    # A whole tick more: the rest of the block sampled at 0 s (5 periods), then blocks
    # of 10 until the one that passes MAX_TICK_SIM_S (checked after each block).
    assert pacer.sim.t == pytest.approx(1.1)
    assert pacer.sim.advances[:3] == [50, 50, 100]
    assert [level for level, _ in hooks.logs] == ['warning']
    np.testing.assert_array_equal(hooks.states[-1].q, [0.5, 0.5])    # held at the end
    np.testing.assert_array_equal(hooks.states[-1].qd, [0.0, 0.0])


def test_a_new_trajectory_ends_the_wait():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=0.0, trajectory_wait=0.3, max_tick_periods=20,
                        clock=clock)
    pacer.command(ramp(0.0, 0.055))
    pacer.tick()
    assert pacer.wait_started is not None
    clock.now = 0.1
    hooks.inbox.append(ramp(0.05, 3.0))
    pacer.tick()
    assert pacer.wait_started is None and pacer.waited_out is None
    assert pacer.sim.t == pytest.approx(0.25)            # 20 more periods
    assert hooks.logs == []


def test_the_paced_run_waits_too():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=1.0, trajectory_wait=0.3, clock=clock)
    pacer.command(ramp(0.0, 0.025))
    clock.now = 0.05
    pacer.tick()
    assert stamps(hooks) == [0.01, 0.02] and pacer.wait_started == 0.05


@pytest.mark.parametrize('wait', [0.0, 1.0])
def test_never_waits_without_a_wait_or_for_a_trajectory_without_horizon(wait):
    pacer, hooks = make(real_time_factor=0.0, trajectory_wait=wait, max_tick_periods=30)
    if wait:
        pacer.command(hold([0.1, 0.1], 0.0))            # ends now: nothing to wait for
        assert pacer.waited_out is pacer.trajectory
    else:
        pacer.command(ramp(0.0, 0.055))
    pacer.tick()
    assert pacer.wait_started is None and len(hooks.states) == 30


def test_never_waits_before_the_first_trajectory():
    pacer, hooks = make(real_time_factor=0.0, trajectory_wait=1.0, max_tick_periods=30)
    pacer.tick()
    assert pacer.wait_started is None and len(hooks.states) == 30
    np.testing.assert_array_equal(hooks.states[-1].q, [0.0, 0.0])    # straight


def test_step_returns_none_while_it_waits():
    pacer, hooks = make(trajectory_wait=1.0)
    pacer.set_paused(True)
    pacer.command(ramp(0.0, 0.055))
    assert pacer.step(10) == 5                          # up to where it would wait
    assert pacer.step(10) is None and pacer.wait_started is not None
    hooks.inbox.append(ramp(0.05, 1.0))
    assert pacer.step(3) == 3 and pacer.sim.t == pytest.approx(0.08)


# ---------------------------------------------------------------- blocks of motion


def test_the_motion_is_sampled_once_per_block_and_equals_the_trajectory():
    pacer, hooks = make()
    trajectory = ramp(0.0, 1.0)
    calls = []
    sample = trajectory.sample
    trajectory.sample = lambda times: calls.append(np.size(times)) or sample(times)
    pacer.command(trajectory)
    for _ in range(25):
        pacer.step_period()
    assert calls == [MOTION_BLOCK_PERIODS * 10] * 3     # at 0, 0.1 and 0.2 s
    for state in hooks.states:
        np.testing.assert_allclose(state.q, sample(state.t)[0], atol=1e-12)


def test_with_joint_states_and_friction_zones_it_runs_one_period_per_call():
    pacer, hooks = make()
    pacer.sim.zones = FrictionZones((1.0,), (0.6, 0.3), (0.4, 0.2))
    assert pacer.run_periods(10) == 10
    assert all(state.effort is None for state in hooks.states)    # nobody wants them
    hooks.joint_states = True
    assert pacer.run_periods(10) == 1
    assert pacer.sim.advances == [100, 10]
    # the period carries the simulation's own torques at its state
    assert np.array_equal(hooks.states[-1].effort, pacer.sim.joint_torques())


# ---------------------------------------------------------------- refused steps


def test_a_refused_step_holds_the_joints_logs_once_and_recovers():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=1.0, clock=clock)
    pacer.command(ramp(0.0, 1.0))
    clock.now = 0.02
    pacer.tick()
    q_before = pacer.sim.q.copy()
    pacer.sim.refuse = True
    clock.now = 0.05
    pacer.tick()                                        # refused: the pacing restarts
    clock.now = 0.06
    pacer.tick()                                        # refused again, not logged again
    assert pacer.sim.refused_steps == 40
    assert pacer.sim.t == pytest.approx(0.02)
    assert pacer.trajectory.end_time == pytest.approx(0.02)       # a hold from now
    np.testing.assert_array_equal(pacer.trajectory.sample(0.5)[0], q_before)
    assert [level for level, _ in hooks.logs] == ['error']
    pacer.sim.refuse = False
    clock.now = 0.07                                    # one period since the restart
    pacer.tick()
    assert stamps(hooks)[-1] == pytest.approx(0.03)
    assert [level for level, _ in hooks.logs] == ['error', 'info']
    assert 'stepping again' in hooks.logs[-1][1]


# ---------------------------------------------------------------- pause and resets


def test_paused_ticks_publish_the_clock_only_and_unpause_owes_nothing():
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=1.0, clock=clock)
    pacer.set_paused(True)
    assert hooks.timer_periods == [PERIOD]              # /clock at publish_rate of wall
    clock.now = 5.0
    pacer.tick()
    assert hooks.states == [] and hooks.clocks == [(0.0, False)]
    pacer.set_paused(False)
    assert hooks.timer_periods == [PERIOD, PERIOD]
    clock.now = 5.01
    pacer.tick()
    assert stamps(hooks) == [0.01]


def test_a_pause_suspends_the_wait_and_play_waits_afresh():
    """Paused mid-wait, the simulator is paused, not waiting; play gives a whole wait again."""
    clock = FakeClock()
    pacer, hooks = make(real_time_factor=0.0, trajectory_wait=0.3, clock=clock)
    trajectory = ramp(0.0, 0.055)
    pacer.command(trajectory)
    pacer.tick()
    assert pacer.wait_started == 0.0
    pacer.set_paused(True)
    assert pacer.wait_started is None
    clock.now = 5.0                                      # far past trajectory_wait
    pacer.tick()
    pacer.set_paused(False)
    pacer.tick()
    assert pacer.wait_started == 5.0 and pacer.waited_out is None
    assert pacer.sim.t == pytest.approx(0.05) and hooks.logs == []
    clock.now = 5.31                                     # a whole wait later: it holds
    pacer.tick()
    assert pacer.waited_out is trajectory and [level for level, _ in hooks.logs] == ['warning']


def test_reset_time_shifts_the_trajectory_and_tells_the_clock():
    pacer, hooks = make()
    trajectory = ramp(0.0, 1.0)
    pacer.command(trajectory)
    for _ in range(30):
        pacer.step_period()
    q = pacer.sim.q.copy()
    assert pacer.reset_time() == pytest.approx(0.3)
    assert pacer.sim.t == 0.0 and hooks.clocks[-1] == (0.0, True)
    np.testing.assert_allclose(pacer.trajectory.sample(0.0)[0], q)
    pacer.step_period()
    assert hooks.states[-1].index == 30                 # the period count goes on
    np.testing.assert_allclose(hooks.states[-1].q, trajectory.sample(0.31)[0])


def test_reset_all_and_reset_robot():
    pacer, hooks = make()
    pacer.command(ramp(0.0, 1.0))
    for _ in range(20):
        pacer.step_period()
    pacer.initial_pose = (3.0, 4.0, 0.0)
    assert pacer.reset_robot() == pytest.approx(0.2)    # time goes on
    assert pacer.sim.t == pytest.approx(0.2) and pacer.sim.pose.tolist() == [3.0, 4.0, 0.0]
    np.testing.assert_allclose(pacer.sim.q, pacer.trajectory.sample(0.2)[0])
    pacer.reset_all()
    assert pacer.sim.t == 0.0 and pacer.trajectory is None
    np.testing.assert_array_equal(pacer.sim.q, [0.0, 0.0])
    assert hooks.clocks[-1] == (0.0, True)


# ---------------------------------------------------------------- the real model


def test_blocks_of_periods_step_the_real_model_as_one_period_at_a_time():
    robot = RobotParams()
    runs = []
    for blocks in (True, False):
        sim = SnakeSimulation(robot, FrictionZones(), dt=DT)
        pacer, hooks = make(real_time_factor=0.0, sim=sim, max_tick_periods=35)
        points = TrajectoryPoints(
            times=np.linspace(0.0, 1.0, 11),
            positions=0.3 * np.sin(np.linspace(0.0, 3.0, 11)[:, None]
                                   + np.arange(robot.num_joints)))
        pacer.command(Trajectory(points, 0.0))
        if blocks:
            pacer.tick()
        else:
            for _ in range(35):
                pacer.step_period()
        assert len(hooks.states) == 35
        runs.append(np.array([np.concatenate([s.pose, s.eta, s.q]) for s in hooks.states]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0][-1, :2]).max() > 0.0                      # it moved
