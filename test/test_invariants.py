"""
Physical invariants of the simulated snake (issue 2, Verification).

Every quantity (CoM, momenta, kinetic energy, joint and friction power) is computed by the
independent world-frame formulation of ``independent_model`` from the states that
snake_ros.model.dynamics.SnakeSimulation records, so the checks do not trust the model's own
bookkeeping. Joint motion is the head-first serpenoid q_j = A sin(omega t - (j-1) beta),
written in ``independent_model`` too.
"""

import math

from independent_model import (
    body_to_world_velocity,
    IndependentSnake,
    rk4_head,
    serpenoid,
    world_to_body_velocity,
)
import numpy as np
import pytest
from snake_ros.model.dynamics import default_dt, SnakeSimulation
from snake_ros.model.measures import run_gait
from snake_ros.model.params import GaitParams, RobotParams

OMEGA = math.radians(100.0)            # docs/model.md §5 default
PERIOD = 2.0 * math.pi / OMEGA         # 3.6 s
WINDING = math.radians(30.0)
FRICTIONLESS = RobotParams().replace(mu_s=0.0, mu_k=0.0)


def gait(t, robot=FRICTIONLESS, omega=OMEGA):
    return serpenoid(t, robot.num_modules, omega, WINDING, 1.0)


def whole_step(dt, period=PERIOD):
    """Return the step run_gait uses for ``dt``: a whole number of steps per cycle."""
    steps = max(int(round(period / dt)), 4)
    return period / steps, steps


def simulate(robot, dt, cycles, eta0=(0.0, 0.0, 0.0), omega=OMEGA):
    """
    Run a SnakeSimulation from pose 0 with joints on the gait from t = 0.

    Returns times, poses, etas, q, qd, qdd, all including the initial state at t = 0.
    """
    period = 2.0 * math.pi / omega
    steps = int(round(cycles * period / dt))
    sim = SnakeSimulation(robot, dt=dt)
    q0, qd0, qdd0 = gait(0.0, robot, omega)
    sim.reset(q0, qd0, pose=(0.0, 0.0, 0.0), eta=eta0)
    times = dt * np.arange(steps + 1)
    q, qd, qdd = gait(times[:, None], robot, omega)
    record = sim.advance(q[1:], qd[1:], qdd[1:])
    assert sim.unconverged_steps == 0
    poses = np.vstack(([0.0, 0.0, 0.0], record.pose))
    etas = np.vstack((np.asarray(eta0, dtype=float), record.eta))
    return times, poses, etas, q, qd, qdd


def zero_momentum_eta(model):
    q0, qd0, _ = gait(0.0)
    head_velocity = model.zero_momentum_head_velocity((0.0, 0.0, 0.0), q0, qd0)
    assert np.max(np.abs(model.linear_momentum((0, 0, 0), head_velocity, q0, qd0))) < 1e-15
    assert abs(model.angular_momentum((0, 0, 0), head_velocity, q0, qd0)) < 1e-15
    return world_to_body_velocity(0.0, head_velocity)


# ------------------------------------------------------------------ mu = 0, no momentum

MODEL_STEPS = {
    # what run_gait/the sweep use at 100 deg/s: default_dt on a whole number of steps
    'sweep_default_dt': lambda: whole_step(default_dt(OMEGA))[0],
    # what SnakeSimulation uses when no dt is given
    'simulation_default_dt': lambda: SnakeSimulation(FRICTIONLESS).dt,
}


@pytest.mark.parametrize('step', sorted(MODEL_STEPS))
def test_frictionless_zero_momentum_com_stays_put_and_angular_momentum_is_conserved(step):
    """
    With mu = 0 and zero total momentum, the CoM stays put and L stays zero.

    Over two cycles the CoM moves <= 1e-9 m (issue 2) and the angular momentum stays zero
    to 1e-9 kg m^2/s (about 1e-8 of the modules' gross angular momentum
    sum_j |m r_j x v_j| + I_G |thetadot_j| ~ 0.1 kg m^2/s).
    """
    model = IndependentSnake.from_attributes(FRICTIONLESS)
    dt = MODEL_STEPS[step]()
    times, poses, etas, q, qd, _ = simulate(FRICTIONLESS, dt, 2, zero_momentum_eta(model))
    com0 = model.com(poses[0], q[0])
    drift = np.array([np.linalg.norm(model.com(poses[i], q[i]) - com0) for i in range(len(times))])
    angular = np.array([
        model.angular_momentum(poses[i], body_to_world_velocity(poses[i, 2], etas[i]), q[i], qd[i])
        for i in range(len(times))])
    worst = int(np.argmax(drift))
    assert drift.max() <= 1e-9 and np.max(np.abs(angular)) <= 1e-9, (
        f'dt = {dt:.3e} s: max CoM drift {drift.max():.3e} m at t = {times[worst]:.4f} s '
        f'(bound 1e-9 m), max |angular momentum| {np.max(np.abs(angular)):.3e} kg m^2/s '
        f'(bound 1e-9)')


@pytest.fixture(scope='module')
def rk4_reference():
    """Own RK4 of the independent model, mu = 0, two cycles at 4 ms (error ~2e-10 m)."""
    model = IndependentSnake.from_attributes(FRICTIONLESS)
    out = {}
    for start in ('zero_momentum', 'from_rest'):
        eta0 = zero_momentum_eta(model) if start == 'zero_momentum' else np.zeros(3)
        times, poses, _ = rk4_head(model, (0.0, 0.0, 0.0), body_to_world_velocity(0.0, eta0),
                                   0.0, PERIOD / 900, 1800, gait)
        out[start] = (eta0, times, poses)
    return out


@pytest.mark.parametrize('start', ['zero_momentum', 'from_rest'])
def test_frictionless_head_trajectory_matches_independent_rk4(rk4_reference, start):
    """
    With mu = 0, SnakeSimulation's head pose follows the independent RK4 solution.

    The difference is the model's truncation error: at the sweep step it must be within
    1e-5 m and 2.5e-5 rad over two cycles (measured 2.5e-6 m, 6e-6 rad, second order) and
    shrink at least 3x when the step is halved; a wrong term in either model would give a
    difference that does not shrink with the step. From rest the head travels ~0.7 m.
    """
    eta0, ref_times, ref_poses = rk4_reference[start]
    dt, _ = whole_step(default_dt(OMEGA))
    differences = []
    for step in (dt, dt / 2):
        times, poses, *_ = simulate(FRICTIONLESS, step, 2, eta0)
        # common instants: every 4 ms (the reference grid is T/900)
        stride = int(round((PERIOD / 900) / step))
        assert np.allclose(times[::stride], ref_times, rtol=0, atol=1e-9)
        diff = np.abs(poses[::stride] - ref_poses)
        differences.append((diff[:, :2].max(), diff[:, 2].max()))
    (dxy, dth), (dxy_half, dth_half) = differences
    assert dxy <= 1e-5 and dth <= 2.5e-5, differences
    assert dxy_half <= dxy / 3 and dth_half <= dth / 3, differences


# ---------------------------------------------------------------- energy balance


@pytest.fixture(scope='module')
def energy_runs():
    """
    Run the defaults (mu_s = 0.6, 100 deg/s) from rest over two cycles.

    At the sweep step and half of it; per recorded state: joint power, friction power,
    kinetic energy (independent).
    """
    robot = RobotParams()
    model = IndependentSnake.from_attributes(robot)
    dt, steps = whole_step(default_dt(OMEGA))
    runs = {}
    for step in (dt, dt / 2):
        times, poses, etas, q, qd, qdd = simulate(robot, step, 2)
        terms = np.array([model.energy_terms(poses[i],
                                             body_to_world_velocity(poses[i, 2], etas[i]),
                                             q[i], qd[i], qdd[i]) for i in range(len(times))])
        runs[step] = (int(round(PERIOD / step)), terms)
    return dt, runs


def cumulative_trapezoid(values, dt):
    return np.concatenate(([0.0], np.cumsum(0.5 * dt * (values[1:] + values[:-1]))))


def energy_balance(step, steps_per_cycle, terms, cycle):
    """
    Return the energy terms over ``cycle`` (0, 1) and the worst running residual in it.

    Work W = int tau qdot, change of KE, dissipation D = -int sum f V, trapezoidal on the
    step samples.
    """
    part = terms[cycle * steps_per_cycle:(cycle + 1) * steps_per_cycle + 1]
    joint_power, friction_power, kinetic = part.T
    work = cumulative_trapezoid(joint_power, step)
    dissipated = -cumulative_trapezoid(friction_power, step)
    residual = work - (kinetic - kinetic[0]) - dissipated
    gross = float(np.sum(np.abs(joint_power[1:]))) * step
    return work[-1], kinetic[-1] - kinetic[0], dissipated[-1], residual, gross


# Tolerances, at the sweep step (2 ms at 100 deg/s). The residual W - dKE - D is the
# integrator's truncation error (the formulation evaluating W, KE and D is exact), so each
# tolerance is set at 5-10x the residual measured at that step, and the test also requires
# the residual to shrink when the step is halved: a missing or wrong force term in the model
# would leave a residual that does not go away with dt. In the start-up cycle wheels switch
# between stick and slip (Eq. 1 jumps from mu_s to mu_k), so the error is first order there
# (measured |res|/W = 1.0e-3 at 2 ms, 5.0e-4 at 1 ms); in the steady cycle every wheel
# sticks and it is of higher order (7.7e-6 at 2 ms, 9.7e-7 at 1 ms). Inside a cycle the
# running residual is compared with the gross joint work int |tau qdot| dt (measured
# 1.2e-3 and 1.1e-4 of it).
ENERGY_CASES = {
    # case: (cycle, end tolerance / W, running tolerance / gross work, shrink on dt/2)
    'startup_cycle_from_rest': (0, 5e-3, 5e-3, 0.7),
    'steady_second_cycle': (1, 1e-4, 5e-4, 0.4),
}


@pytest.mark.parametrize('case', sorted(ENERGY_CASES))
def test_energy_balance_over_a_cycle(energy_runs, case):
    """Joint work int sum tau_j qdot_j dt = change of KE + wheel dissipation (defaults)."""
    cycle, tolerance, running_tolerance, shrink = ENERGY_CASES[case]
    dt, runs = energy_runs
    relative = {}
    for step, (steps_per_cycle, terms) in runs.items():
        work, delta_kinetic, dissipated, residual, gross = energy_balance(
            step, steps_per_cycle, terms, cycle)
        assert work > 0 and dissipated > 0
        relative[step] = abs(residual[-1]) / work
        running = float(np.max(np.abs(residual)))
        assert running <= running_tolerance * gross, (
            f'dt = {step:.3e} s: running residual {running:.3e} J > {running_tolerance:g} * '
            f'gross joint work {gross:.3e} J')
    summary = (f'W = {work:.6e} J, dKE = {delta_kinetic:.6e} J, D = {dissipated:.6e} J, '
               f'|residual|/W by dt: {relative}')
    assert relative[dt] <= tolerance, summary
    assert relative[dt / 2] <= shrink * relative[dt], summary


def test_startup_cycle_moves_real_energy(energy_runs):
    """The start-up cycle exercises the balance with energies of the size of the KE."""
    dt, runs = energy_runs
    steps_per_cycle, terms = runs[dt]
    work, delta_kinetic, dissipated, _, _ = energy_balance(dt, steps_per_cycle, terms, 0)
    kinetic_max = terms[:steps_per_cycle + 1, 2].max()
    assert delta_kinetic > 0.5 * kinetic_max and dissipated > 0.1 * work


# --------------------------------------------------------------- step convergence

HALVING_CASES = {
    'defaults_100deg_s': ({}, 100.0),                          # issue 2: < 0.1 %
    'slipping_1200deg_s_mu0.2': ({'mu_s': 0.2, 'mu_k': 0.16}, 1200.0),  # stricter: slip regime
}


@pytest.mark.parametrize('case', sorted(HALVING_CASES))
def test_halving_the_step_changes_v1x_by_less_than_a_thousandth(case):
    changes, omega_deg = HALVING_CASES[case]
    robot = RobotParams().replace(**changes)
    omega = math.radians(omega_deg)
    dt = default_dt(omega)
    coarse = run_gait(robot, GaitParams(), omega, dt=dt)
    fine = run_gait(robot, GaitParams(), omega, dt=dt / 2)
    change = abs(fine.v1x - coarse.v1x) / fine.v1x
    assert fine.v1x > 0.05
    assert change < 1e-3, (f'dt = {dt:.3e} s: v1x = {coarse.v1x:.9f} m/s, dt/2: '
                           f'v1x = {fine.v1x:.9f} m/s, relative change {change:.3e}')


def test_no_slip_plateau_between_100_and_300_deg_s():
    """
    With mu_s = 0.6 the slip factor is constant within 0.5 pp from 100 to 300 deg/s.

    It is a plateau of grip (a few %, model.md §6), not the flat ~85 % of a frictionless
    robot.
    """
    robot = RobotParams()          # mu_s = 0.6, mu_k = 0.48
    slips = [run_gait(robot, GaitParams(), math.radians(deg)).slip_percent
             for deg in (100.0, 150.0, 200.0, 250.0, 300.0)]
    assert max(slips) - min(slips) <= 0.5, slips
    assert 0.0 < min(slips) and max(slips) < 10.0, slips
