"""Serpenoid gait, Eqs. 14-18 with the two corrections of docs/model.md §4 (no ROS)."""

import math

import numpy as np
import pytest

from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams


def test_amplitude_is_the_discrete_serpenoid_angle():
    gait = SerpenoidGait(RobotParams(), GaitParams())
    beta = 2 * math.pi / 10
    assert gait.beta == pytest.approx(beta)
    assert gait.amplitude == pytest.approx(2 * math.radians(30) * math.sin(beta / 2))
    # first-order agreement with k α_o L (Eq. 15's curvature times the module length)
    assert gait.amplitude == pytest.approx(gait.spatial_wavenumber * math.radians(30) * 0.1,
                                           rel=0.02)
    assert gait.celerity(math.radians(100)) == pytest.approx(math.radians(100) / (2 * math.pi))


def test_direction_signs_the_wave():
    robot = RobotParams()
    head_first = SerpenoidGait(robot, GaitParams(direction=1))
    literal = SerpenoidGait(robot, GaitParams(direction=-1))
    q1, _, _ = head_first.joint_motion(0.3, 1.0)
    q2, _, _ = literal.joint_motion(0.3, 1.0)
    j = np.arange(2, 11)
    np.testing.assert_allclose(q1, head_first.amplitude * np.sin(0.3 - (j - 1) * head_first.beta))
    np.testing.assert_allclose(q2, literal.amplitude * np.sin(0.3 + (j - 1) * literal.beta))


def test_derivatives_are_consistent_with_the_phase_including_omega_dot():
    gait = SerpenoidGait(RobotParams(), GaitParams())
    # ω(t) = 1 + 0.5 t, φ(t) = t + 0.25 t²: differentiate q numerically
    t = np.linspace(0.0, 2.0, 20001)
    omega = 1.0 + 0.5 * t
    phase = t + 0.25 * t ** 2
    q, qd, qdd = gait.joint_motion(phase, omega, 0.5 * np.ones_like(t))
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(q, dt, axis=0)[5:-5], qd[5:-5], atol=1e-6)
    np.testing.assert_allclose(np.gradient(qd, dt, axis=0)[5:-5], qdd[5:-5], atol=1e-5)


def test_phase_is_integrated_so_a_change_of_omega_keeps_q_continuous():
    from snake_ros.model.gait import OmegaSchedule
    gait = SerpenoidGait(RobotParams(), GaitParams())
    schedule = OmegaSchedule(1.0)
    schedule.command(now=1.0, omega=5.0, ramp_time=0.0)     # ω jumps from 1 to 5 rad/s
    phase, omega, _ = schedule.sample(1.0)
    q_before, _, _ = gait.joint_motion(phase, omega)
    phase, omega, _ = schedule.sample(1.0 + 1e-6)
    assert omega == 5.0
    # independent of the closed form: φ = 1 rad/s · 1 s + 5 rad/s · 1e-6 s
    assert phase == pytest.approx(1.0 + 5e-6, abs=1e-12)
    q_after, _, _ = gait.joint_motion(phase, omega)
    assert np.max(np.abs(q_after - q_before)) < 1e-5
    # recomputing as ω t would jump by A |sin(5 t) - sin(t)|
    q_wrong, _, _ = gait.joint_motion(5.0 * (1.0 + 1e-6), 5.0)
    assert np.max(np.abs(q_wrong - q_before)) > 0.1


def test_omega_schedule_rejects_bad_omega():
    from snake_ros.model.gait import OmegaSchedule
    with pytest.raises(ValueError, match='omega'):
        OmegaSchedule(0.0)
    schedule = OmegaSchedule(1.0)
    with pytest.raises(ValueError, match='omega = nan'):
        schedule.command(0.1, float('nan'), 0.1)
    assert schedule.target == 1.0 and schedule.sample(1.0)[0] == pytest.approx(1.0)


def _numeric_phase(schedule, times):
    """φ by fine trapezoidal integration of the sampled ω: independent of the closed form."""
    fine = np.linspace(times[0], times[-1], 200001)
    _, omega, _ = schedule.sample(fine)
    phase0, _, _ = schedule.sample(times[0])
    cumulative = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(fine))))
    return phase0 + np.interp(times, fine, cumulative)


def test_omega_schedule_ramp_is_smooth_and_integrates_exactly():
    from snake_ros.model.gait import OmegaSchedule
    schedule = OmegaSchedule(1.0, t0=10.0, phase=0.5)
    schedule.command(now=11.0, omega=3.0, ramp_time=0.4, lead=0.1)
    times = np.linspace(10.0, 13.0, 301)
    phase, omega, omega_dot = schedule.sample(times)
    np.testing.assert_allclose(phase, _numeric_phase(schedule, times), atol=1e-9)
    assert np.all(omega[times <= 11.1] == 1.0) and np.all(omega[times >= 11.5] == 3.0)
    assert omega_dot[np.argmin(abs(times - 11.3))] == pytest.approx(2.0 * 1.5 / 0.4)
    # ω̇ is zero at both ends of the ramp, so q̈ has no jump
    _, _, ends = schedule.sample(np.array([11.1, 11.5]))
    np.testing.assert_allclose(ends, 0.0)
    np.testing.assert_allclose(np.gradient(omega, times)[1:-1], omega_dot[1:-1], atol=0.2)


def test_omega_schedule_keeps_what_was_published_before_the_lead():
    from snake_ros.model.gait import OmegaSchedule
    schedule = OmegaSchedule(2.0, t0=0.0)
    before = schedule.sample(np.linspace(5.0, 5.05, 11))[0]
    schedule.command(now=5.0, omega=4.0, ramp_time=0.2, lead=0.05)
    after = schedule.sample(np.linspace(5.0, 5.05, 11))[0]
    np.testing.assert_allclose(after, before, atol=1e-12)
    assert schedule.target == 4.0


def test_omega_schedule_command_mid_ramp_and_rebase_keep_phase_continuous():
    from snake_ros.model.gait import OmegaSchedule
    schedule = OmegaSchedule(1.0)
    schedule.command(0.0, 5.0, 1.0)
    phase_mid, omega_mid, _ = schedule.sample(0.5)
    schedule.command(0.5, 2.0, 1.0)                # new target while ramping
    phase_again, omega_again, _ = schedule.sample(0.5)
    assert phase_again == pytest.approx(phase_mid) and omega_again == pytest.approx(omega_mid)
    times = np.linspace(0.5, 3.0, 101)
    np.testing.assert_allclose(schedule.sample(times)[0], _numeric_phase(schedule, times),
                               atol=1e-9)
    phase_last, omega_last, _ = schedule.sample(2.0)
    schedule.rebase(last=2.0, now=0.1)             # the clock went back to 0.1 s
    phase_new, omega_new, _ = schedule.sample(0.1)
    assert phase_new == pytest.approx(phase_last) and omega_new == pytest.approx(omega_last)
    with pytest.raises(ValueError, match='omega'):
        schedule.command(1.0, -2.0, 0.1)


def test_pending_ramps_count_the_ramps_running_or_to_come():
    from snake_ros.model.gait import OmegaSchedule
    schedule = OmegaSchedule(1.0)
    assert schedule.pending_ramps(0.0) == 0
    schedule.command(0.0, 2.0, ramp_time=1.0, lead=0.5)       # ramp over [0.5, 1.5]
    schedule.command(0.2, 3.0, ramp_time=1.0, lead=2.0)       # and over [2.2, 3.2]
    assert [schedule.pending_ramps(t) for t in (0.3, 1.0, 1.6, 3.0, 3.3)] == [2, 2, 1, 1, 0]
    schedule.command(4.0, 3.0, ramp_time=1.0)                 # already there: no ramp
    assert schedule.pending_ramps(4.0) == 0
