"""
The composite-body model (snake_ros.model.dynamics, Eqs. 22-26) against a second formulation.

``independent_model`` writes Lagrange's equations for the free head coordinates in the
world frame with complex positions of the module centres; it shares no code with
snake_ros. The first tests check that formulation on its own (finite differences of its
kinetic energy, momentum conservation of its own RK4); the others compare it with
snake_ros along simulated trajectories and at random states.

Tolerance: both models evaluate the same explicit algebra (Eq. 1 friction taken at the
given state), so they must agree to rounding. Differences are asked to be within 1e-9 of
the size of the largest terms of the equation: the compared vector itself, or the wheel
force scale (mu_s g for accelerations, mu_s m g L for torques), because in the stick band
each wheel force is mu_s m g V/eps with a gain of ~3e3 N s/m that multiplies the rounding
of V. Measured: 3e-12 m/s^2 absolute (5e-13 of mu_s g) along the default trajectory,
1e-11 relative on torques; a 1e-6 relative change of one inertia already fails by 10x.
States with a wheel within 1e-9 m/s of |V_c,y| = eps, where Eq. 1 jumps from mu_s to
mu_k, are skipped (none occur in practice; the test requires 99 % compared).
"""

import math

from independent_model import (
    body_to_world_velocity,
    IndependentSnake,
    rk4_head,
    serpenoid,
    world_to_body_acceleration,
    world_to_body_velocity,
)
import numpy as np
import pytest
from snake_ros.model import dynamics
from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams

RTOL = 1e-9
DEFAULTS = {'num_modules': 10, 'module_mass': 0.5, 'module_length': 0.1,
            'contact_offset': 0.05, 'module_inertia': 0.5 * 0.1 ** 2 / 3, 'gravity': 9.81,
            'mu_s': 0.6, 'mu_k': 0.48, 'friction_velocity_eps': 1e-3}
WINDING = math.radians(30.0)


def assert_vectors_close(actual, expected, rtol=RTOL, what='', scale=None):
    """Assert max |actual - expected| <= rtol * scale; scale defaults to max |expected|."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    if scale is None:
        scale = max(float(np.max(np.abs(expected))), 1e-12)
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * scale, (f'{what}: max abs difference {err:.3e} > {rtol:g} * {scale:.3e}\n'
                                 f'  snake_ros  : {actual!r}\n  independent: {expected!r}')


def random_state(rng, p, velocity_scale):
    pose = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi)])
    q = rng.uniform(-0.8, 0.8, p - 1)
    qd = rng.uniform(-1, 1, p - 1) * velocity_scale * 10
    qdd = rng.uniform(-1, 1, p - 1) * 50.0
    head_velocity = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1) * 10]) \
        * velocity_scale
    return pose, head_velocity, q, qd, qdd


# --------------------------------------------------- the independent model on its own


def test_independent_jacobians_match_finite_differences_of_geometry():
    model = IndependentSnake(**DEFAULTS)
    rng = np.random.default_rng(1)
    pose, _, q, _, _ = random_state(rng, model.p, 1.0)
    jg, jt, _, _, _ = model.jacobians(pose, q)
    s0 = np.concatenate((pose, q))
    h = 1e-6
    for k in range(model.n):
        sp, sm = s0.copy(), s0.copy()
        sp[k] += h
        sm[k] -= h
        _, thp, gp = model.geometry(sp[:3], sp[3:])
        _, thm, gm = model.geometry(sm[:3], sm[3:])
        np.testing.assert_allclose((gp - gm) / (2 * h), jg[:, k], atol=1e-9)
        np.testing.assert_allclose((thp - thm) / (2 * h), jt[:, k], atol=1e-9)


@pytest.mark.parametrize('velocity_scale', [1e-3, 0.3])
def test_independent_model_satisfies_lagrange_equations_of_its_kinetic_energy(velocity_scale):
    """d/dt(dT/dsdot) - dT/ds = Q_friction + (0, 0, 0, tau), by finite differences of T only."""
    model = IndependentSnake(**DEFAULTS)
    rng = np.random.default_rng(2)
    pose, vel, q, qd, qdd = random_state(rng, model.p, velocity_scale)
    acc = model.world_acceleration(pose, vel, q, qd, qdd)
    tau = model.joint_torques(pose, vel, q, qd, qdd)
    s, sd, sdd = np.concatenate((pose, q)), np.concatenate((vel, qd)), np.concatenate((acc, qdd))

    def kinetic(s_, sd_):
        return model.kinetic_energy(s_[:3], sd_[:3], s_[3:], sd_[3:])

    def momenta(s_, sd_):   # dT/dsdot; T is quadratic in sdot, so central differences are exact
        out = np.empty(model.n)
        for k in range(model.n):
            e = np.zeros(model.n)
            e[k] = 1.0
            out[k] = (kinetic(s_, sd_ + e) - kinetic(s_, sd_ - e)) / 2.0
        return out

    h = 1e-5
    dpdt = (momenta(s + h * sd + 0.5 * h * h * sdd, sd + h * sdd)
            - momenta(s - h * sd + 0.5 * h * h * sdd, sd - h * sdd)) / (2 * h)
    dtds = np.empty(model.n)
    for k in range(model.n):
        e = np.zeros(model.n)
        e[k] = 1e-6
        dtds[k] = (kinetic(s + e, sd) - kinetic(s - e, sd)) / 2e-6
    # friction generalized forces from the wheel forces and the virtual displacements
    jg, _, _, th, _ = model.jacobians(pose, q)
    force = model.friction(model.lateral_velocities(pose, vel, q, qd)) * 1j * np.exp(1j * th)
    friction_q = np.real(jg.conj().T @ force)
    lhs = dpdt - dtds - friction_q
    expected = np.concatenate((np.zeros(3), tau))
    scale = np.max(np.abs(dpdt)) + np.max(np.abs(friction_q))
    assert np.max(np.abs(lhs - expected)) <= 1e-6 * scale, (lhs, expected)
    # and the friction generalized force does the wheel-force power
    assert friction_q @ sd == pytest.approx(model.friction_power(pose, vel, q, qd), rel=1e-12,
                                            abs=1e-15)


def test_independent_rk4_conserves_momentum_without_friction():
    """Own RK4, mu = 0, zero initial momentum: momentum stays zero, 4th-order convergence."""
    model = IndependentSnake(**{**DEFAULTS, 'mu_s': 0.0, 'mu_k': 0.0})
    omega = math.radians(100.0)
    period = 2 * math.pi / omega

    def gait(t):
        return serpenoid(t, model.p, omega, WINDING, 1.0)

    q0, qd0, _ = gait(0.0)
    v0 = model.zero_momentum_head_velocity((0.0, 0.0, 0.0), q0, qd0)
    assert np.max(np.abs(model.linear_momentum((0, 0, 0), v0, q0, qd0))) < 1e-15
    assert abs(model.angular_momentum((0, 0, 0), v0, q0, qd0)) < 1e-15
    drifts = []
    for steps in (360, 720):          # dt = 10 ms and 5 ms over one cycle
        dt = period / steps
        times, poses, vels = rk4_head(model, (0, 0, 0), v0, 0.0, dt, steps, gait)
        com0 = model.com(poses[0], q0)
        com_drift = max(np.linalg.norm(model.com(poses[i], gait(times[i])[0]) - com0)
                        for i in range(steps + 1))
        ang = max(abs(model.angular_momentum(poses[i], vels[i], *gait(times[i])[:2]))
                  for i in range(steps + 1))
        drifts.append(com_drift)
        assert com_drift < 2e-8 and ang < 3e-9, (dt, com_drift, ang)
    assert drifts[1] < drifts[0] / 8.0, drifts     # RK4: 16x per halving ideally


def test_independent_energy_balance_without_friction():
    """Own RK4, mu = 0, over a quarter cycle: work of the joint torques = change of KE."""
    model = IndependentSnake(**{**DEFAULTS, 'mu_s': 0.0, 'mu_k': 0.0})
    omega = math.radians(300.0)
    steps = 200
    dt = (0.5 * math.pi / omega) / steps

    def gait(t):
        return serpenoid(t, model.p, omega, WINDING, 1.0)

    times, poses, vels = rk4_head(model, (0, 0, 0), (0.0, 0.0, 0.0), 0.0, dt, steps, gait)
    power = np.array([model.joint_power(poses[i], vels[i], *gait(times[i]))
                      for i in range(steps + 1)])
    kinetic = [model.kinetic_energy(poses[i], vels[i], *gait(times[i])[:2]) for i in (0, -1)]
    work = dt / 3.0 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    assert abs(work) > 1e-3
    assert work == pytest.approx(kinetic[1] - kinetic[0], rel=1e-8)


def test_frame_conversions_round_trip():
    rng = np.random.default_rng(3)
    theta, eta = 0.7, rng.normal(size=3)
    np.testing.assert_allclose(world_to_body_velocity(theta, body_to_world_velocity(theta, eta)),
                               eta, atol=1e-15)


# ------------------------------------------------------ snake_ros against the formulation

STICK_BAND_MARGIN = 1e-9   # m/s: skip states with a wheel this close to |V_c,y| = eps (Eq. 1 jump)


def acceleration_scale(robot, acc):
    """Size of the largest terms of the head equation: the result, or a wheel force/m."""
    return max(float(np.max(np.abs(acc))), robot.mu_s * robot.gravity, 1e-12)


def torque_scale(robot, tau):
    """Size of the largest terms of the torque equation: the result, or a wheel force * L."""
    return max(float(np.max(np.abs(tau))),
               robot.mu_s * robot.module_mass * robot.gravity * robot.module_length, 1e-12)


def compare_state(robot, model, pose, eta, q, qd, qdd):
    """Compare head acceleration and torques at one state; return the wheel lateral speeds."""
    vel = body_to_world_velocity(pose[2], eta)
    lateral = model.lateral_velocities(pose, vel, q, qd)
    if np.min(np.abs(np.abs(lateral) - robot.friction_velocity_eps)) < STICK_BAND_MARGIN:
        return None
    expected = world_to_body_acceleration(pose[2], eta,
                                          model.world_acceleration(pose, vel, q, qd, qdd))
    actual = dynamics.head_acceleration(robot, eta, q, qd, qdd)
    assert_vectors_close(actual, expected, scale=acceleration_scale(robot, expected),
                         what=f'head acceleration at pose={pose.tolist()} eta={eta.tolist()} '
                              f'q={q.tolist()} qd={qd.tolist()} qdd={qdd.tolist()}')
    tau_expected = model.joint_torques(pose, vel, q, qd, qdd)
    tau_actual = dynamics.joint_torques(robot, eta, q, qd, qdd)
    assert_vectors_close(tau_actual, tau_expected, scale=torque_scale(robot, tau_expected),
                         what=f'joint torques at pose={pose.tolist()} eta={eta.tolist()} '
                              f'q={q.tolist()}')
    return lateral


TRAJECTORY_CASES = {
    'defaults_100deg_s': ({}, 100.0),
    'slipping_1200deg_s_mu0.2': ({'mu_s': 0.2, 'mu_k': 0.16}, 1200.0),
}


@pytest.mark.parametrize('case', sorted(TRAJECTORY_CASES))
def test_composite_body_model_matches_lagrange_along_trajectory(case):
    """
    Two cycles from rest, simulated by SnakeSimulation, agree with the Lagrange model.

    Compared at the recorded states (head acceleration, torques) and at chunk ends (the
    simulation's own outputs).
    """
    changes, omega_deg = TRAJECTORY_CASES[case]
    robot = RobotParams().replace(**changes)
    model = IndependentSnake.from_attributes(robot)
    omega = math.radians(omega_deg)
    sim = dynamics.SnakeSimulation(robot)
    dt = sim.dt
    steps = int(round(2 * (2 * math.pi / omega) / dt))
    q0, qd0, _ = serpenoid(0.0, robot.num_modules, omega, WINDING, 1.0)
    sim.reset(q0, qd0)
    chunk = 37
    compared = skipped = sampled = 0
    lateral_speeds = []
    for start in range(0, steps, chunk):
        times = dt * np.arange(start + 1, min(start + chunk, steps) + 1)
        q, qd, qdd = serpenoid(times[:, None], robot.num_modules, omega, WINDING, 1.0)
        record = sim.advance(q, qd, qdd)
        np.testing.assert_allclose(record.t, times, rtol=0, atol=1e-12)
        for i in range(len(times)):
            if start + i >= 300 and (start + i) % 3:
                continue     # every state of the start-up transient, then every third
            sampled += 1
            lateral = compare_state(robot, model, record.pose[i], record.eta[i],
                                    q[i], qd[i], qdd[i])
            if lateral is None:
                skipped += 1
                continue
            compared += 1
            lateral_speeds.append(lateral)
        # the simulation's own outputs at its current state (the last recorded one)
        pose, eta = sim.pose, sim.eta
        np.testing.assert_array_equal(pose, record.pose[-1])
        np.testing.assert_array_equal(eta, record.eta[-1])
        vel = body_to_world_velocity(pose[2], eta)
        joints, headings, centres = model.geometry(pose, q[-1])
        origins, sim_headings = sim.module_frames()
        np.testing.assert_allclose(origins[:, 0] + 1j * origins[:, 1], joints, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sim_headings, headings, rtol=0, atol=1e-12)
        sim_centres = sim.module_centres()
        np.testing.assert_allclose(sim_centres[:, 0] + 1j * sim_centres[:, 1], centres,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(sim.com(), model.com(pose, q[-1]), rtol=0, atol=1e-12)
        assert sim.kinetic_energy() == pytest.approx(
            model.kinetic_energy(pose, vel, q[-1], qd[-1]), rel=1e-12)
        lateral = model.lateral_velocities(pose, vel, q[-1], qd[-1])
        if np.min(np.abs(np.abs(lateral) - robot.friction_velocity_eps)) >= STICK_BAND_MARGIN:
            acc = world_to_body_acceleration(
                pose[2], eta, model.world_acceleration(pose, vel, q[-1], qd[-1], qdd[-1]))
            assert_vectors_close(sim.head_acceleration(), acc,
                                 scale=acceleration_scale(robot, acc),
                                 what='SnakeSimulation.head_acceleration')
            tau = model.joint_torques(pose, vel, q[-1], qd[-1], qdd[-1])
            assert_vectors_close(sim.joint_torques(), tau,
                                 scale=torque_scale(robot, tau),
                                 what='SnakeSimulation.joint_torques')
            forces = model.friction(lateral)
            np.testing.assert_allclose(sim.friction_forces(), forces, rtol=0,
                                       atol=1e-9 * robot.mu_s * robot.module_mass * robot.gravity)
    assert compared >= 0.99 * sampled, (compared, skipped)
    speeds = np.abs(np.concatenate(lateral_speeds))
    # both branches of Eq. 1 were exercised
    assert np.count_nonzero(speeds <= robot.friction_velocity_eps) > 0
    assert np.count_nonzero(speeds > robot.friction_velocity_eps) > 0
    # and the robot did move
    assert np.hypot(*sim.pose[:2]) > 0.05


def random_robot(rng, p):
    mass = rng.uniform(0.1, 2.0)
    length = rng.uniform(0.05, 0.3)
    offset = rng.uniform(0.1, 0.9) * length
    inertia = mass * offset ** 2 + rng.uniform(0.02, 0.5) * mass * length ** 2
    mu_s = rng.uniform(0.05, 1.2)
    return RobotParams(num_modules=p, module_mass=mass, module_length=length,
                       contact_offset=offset, module_inertia=inertia,
                       gravity=rng.uniform(1.0, 20.0), mu_s=mu_s,
                       mu_k=rng.uniform(0.3, 1.0) * mu_s,
                       friction_velocity_eps=10 ** rng.uniform(-4, -2))


@pytest.mark.parametrize('p', [2, 3, 6, 10, 17])
def test_composite_body_model_matches_lagrange_at_random_states(p):
    """
    Random robots and random states agree with the Lagrange model.

    Random mass, lengths, offset, inertia, mu and eps; wheels in the stick band (velocity
    scale ~eps) and slipping; also mu = 0.
    """
    rng = np.random.default_rng(100 + p)
    regimes = set()
    for trial in range(24):
        robot = random_robot(rng, p)
        if trial % 6 == 5:
            robot = robot.replace(mu_s=0.0, mu_k=0.0)
        model = IndependentSnake.from_attributes(robot)
        scale = robot.friction_velocity_eps if trial % 2 else 1.0
        pose, vel, q, qd, qdd = random_state(rng, p, scale)
        eta = world_to_body_velocity(pose[2], vel)
        lateral = compare_state(robot, model, pose, eta, q, qd, qdd)
        assert lateral is not None
        regimes.update(np.where(np.abs(lateral) <= robot.friction_velocity_eps, 'stick', 'slip'))
        # frames, centres (free function) and the zero-momentum head velocity
        origins, headings, centres = dynamics.module_frames(
            pose, q, robot.module_length, robot.contact_offset)
        joints, th, g = model.geometry(pose, q)
        np.testing.assert_allclose(origins[:, 0] + 1j * origins[:, 1], joints, rtol=0, atol=1e-12)
        np.testing.assert_allclose(headings, th, rtol=0, atol=1e-12)
        np.testing.assert_allclose(centres[:, 0] + 1j * centres[:, 1], g, rtol=0, atol=1e-12)
        eta0 = dynamics.zero_momentum_head_velocity(robot, q, qd)
        expected = world_to_body_velocity(pose[2], model.zero_momentum_head_velocity(pose, q, qd))
        assert_vectors_close(eta0, expected, 1e-10, what='zero_momentum_head_velocity')
    assert regimes == {'stick', 'slip'}


@pytest.mark.parametrize('direction', [1, -1])
def test_gait_module_matches_independent_serpenoid(direction):
    robot = RobotParams(num_modules=7)
    gait = GaitParams(omega=math.radians(140.0), direction=direction)
    serp = SerpenoidGait(robot, gait)
    omega = gait.omega
    times = np.linspace(0.0, 3.0, 31)
    q, qd, qdd = serp.joint_motion(omega * times, omega)
    mine = serpenoid(times[:, None], 7, omega, gait.winding_angle, gait.wave_number, direction)
    for actual, expected in zip((q, qd, qdd), mine):
        np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12)
