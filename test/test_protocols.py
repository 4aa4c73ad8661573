"""
The three sweep protocols of snake_ros.model.protocols (ramp, steady, rest), without ROS.

- rest reproduces measures.run_gait bit for bit (today's sweep), and a ramp that holds a
  single grid value reproduces rest with the same number of cycles bit for bit;
- across every ramp boundary φ, q, the head pose and the robot's momentum are continuous
  while q̇ jumps by ω_new/ω_old (momenta from the independent formulation);
- the steady criterion stops at the first pair of cycles within 1e-4 and flags a cell
  that cannot get there;
- bad combinations of options are refused with one line.
"""

import math

from independent_model import body_to_world_velocity, IndependentSnake, ramp_cycle_means
import numpy as np
import pytest
from snake_ros.model import protocols
from snake_ros.model.measures import run_gait
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.model.runner import GaitRunner, StepState

GAIT = GaitParams()


def _same(result, cell):
    return (result.omega, result.celerity, result.v1x, result.slip_percent,
            result.com_speed) == (cell.omega_rad_s, cell.celerity_m_s, cell.v1x_m_s,
                                  cell.slip_percent, cell.com_speed_m_s)


@pytest.mark.parametrize('mu_s, omega_deg, settle', [(0.6, 20.0, 1), (0.6, 374.0, 0),
                                                     (0.2, 700.0, 3), (1.0, 3000.0, 1),
                                                     (0.6, 1.0, 1)])
def test_rest_is_run_gait_bit_for_bit(mu_s, omega_deg, settle):
    """1°/s has 180,000 steps per cycle: stepped in chunks, still the same bits."""
    robot = RobotParams(mu_s=mu_s, mu_k=0.8 * mu_s)
    expected = run_gait(robot, GAIT, math.radians(omega_deg), settle)
    cell = protocols.run_cell(robot, GAIT, 'rest', omega_deg, settle)
    assert _same(expected, cell), (expected, cell)
    assert cell.cycles == settle + 1 and cell.converged is True
    assert cell.omega_deg_s == omega_deg


def test_rest_default_is_one_settle_cycle():
    robot = RobotParams()
    assert _same(run_gait(robot, GAIT, math.radians(300.0)),
                 protocols.run_cell(robot, GAIT, 'rest', 300.0))


@pytest.mark.parametrize('settle', [0, 1, 2])
def test_ramp_of_one_value_is_rest_bit_for_bit(settle):
    robot = RobotParams(mu_s=0.4, mu_k=0.32)
    for omega_deg in (60.0, 500.0):
        (ramp,) = protocols.run_ramp(robot, GAIT, [omega_deg], settle)
        rest = protocols.run_cell(robot, GAIT, 'rest', omega_deg, settle)
        assert ramp == rest


def _momenta(model, state):
    vel = body_to_world_velocity(state.pose[2], state.eta)
    linear = model.linear_momentum(state.pose, vel, state.q, state.qd)
    angular = model.angular_momentum(state.pose, vel, state.q, state.qd,
                                     about=model.com(state.pose, state.q))
    return linear, angular


def test_ramp_boundaries_keep_phase_joints_pose_and_momentum_continuous():
    robot = RobotParams(mu_s=0.6, mu_k=0.48)
    model = IndependentSnake.from_attributes(robot)
    weight = robot.module_mass * robot.gravity
    grid = [200.0, 300.0, 450.0, 700.0, 1100.0]
    run = GaitRunner(robot, GAIT)
    previous = None
    for n, omega_deg in enumerate(grid):
        omega = math.radians(omega_deg)
        run.hold(omega)
        measure = run.cycle()
        first, last = run.ends
        dt = measure.dt
        if previous is not None:
            old_omega, old_last = previous
            # φ: the boundary is at 2πn, reached by both sides.
            assert abs(old_last.phase - 2 * math.pi * n) < 1e-9
            assert abs(first.phase - (2 * math.pi * n + omega * dt)) < 1e-9
            # q continuous: the new block's first step is one small step away.
            q_boundary, qd_old, _ = run.serpenoid.joint_motion(2 * math.pi * n, old_omega)
            np.testing.assert_allclose(old_last.q, q_boundary, atol=1e-9)
            assert np.max(np.abs(first.q - old_last.q)) <= 1.05 * np.max(np.abs(qd_old)) \
                * omega / old_omega * dt
            # q̇ jumps with ω.
            _, qd_new, _ = run.serpenoid.joint_motion(2 * math.pi * n, omega)
            np.testing.assert_allclose(qd_new, old_last.qd * omega / old_omega,
                                       atol=1e-6 * np.max(np.abs(qd_new)))
            assert np.max(np.abs(first.qd - old_last.qd)) > 0.3 * np.max(np.abs(qd_old))
            # head pose: moves by about |v| dt; momentum: changes only by the wheel forces
            # of one step (at most p μ_s m g dt), although q̇ and η jumped.
            speed = max(np.hypot(*old_last.eta[:2]), np.hypot(*first.eta[:2]))
            assert np.hypot(*(first.pose[:2] - old_last.pose[:2])) <= 1.5 * speed * dt + 1e-12
            assert abs(first.pose[2] - old_last.pose[2]) <= \
                1.5 * max(abs(first.eta[2]), abs(old_last.eta[2])) * dt + 1e-12
            p_old, l_old = _momenta(model, old_last)
            p_new, l_new = _momenta(model, first)
            impulse = robot.num_modules * robot.mu_s * weight * dt
            assert np.hypot(*(p_new - p_old)) <= 1.01 * impulse
            assert abs(l_new - l_old) <= 1.01 * impulse * robot.total_length
            # ... whereas with η held, the jump of q̇ alone would change the momentum
            # more than ten times as much: η follows q̇ so that the momentum carries over.
            frozen = StepState(first.phase, first.q, first.qd, first.pose, old_last.eta)
            p_frozen, _ = _momenta(model, frozen)
            assert np.hypot(*(p_frozen - p_old)) > 10 * np.hypot(*(p_new - p_old))
        previous = (omega, last)


RAMP_DEG = [300.0, 400.0, 500.0, 600.0]


def test_independent_formulation_reproduces_a_short_ramp():
    """
    A short ramp agrees with the independent formulation.

    μ_s 0.6, ω 300 → 600°/s in 100°/s steps, one cycle each, from rest: the cycle means
    of V_1x agree within 1e-6 m/s with the world-frame Lagrange model integrated by its own
    adaptive Dormand-Prince (rtol 1e-9; 1e-11 changes them by < 3e-8), with the head
    velocity carried over each step of q̇ by conservation of momentum.

    Why not the defaults: after each step of ω the wheels slip and stick again, and the
    regularised stick band of Eq. 1 is stiff (time constant ~ε/(μ_s g)).  At ε = 1e-3 m/s
    the explicit reference needs ~1e5 steps per cycle (minutes in Python); at ε = 0.05 m/s
    it needs ~1e3.  snake_ros converges at first order through the stick-slip transitions
    (measured: 4e-4 m/s at its default dt in the cycle after 300 → 400°/s, 1.3e-5 at 12800
    steps per cycle), so it runs with 102400 steps per cycle here (all within 2e-7 then).
    The ramp itself (phase continuity, the jump of q̇, the change of dt at each boundary,
    the cycle means) is the same code at any ε.
    """
    robot = RobotParams(mu_s=0.6, mu_k=0.48, friction_velocity_eps=0.05)
    run = GaitRunner(robot, GAIT, dt_max=1.0, steps_per_cycle=102400)
    ours = []
    for omega_deg in RAMP_DEG:
        run.hold(math.radians(omega_deg))
        ours.append(run.cycle().mean_v1x)
    model = IndependentSnake.from_attributes(robot)
    theirs = ramp_cycle_means(model, [math.radians(w) for w in RAMP_DEG], GAIT.winding_angle,
                              GAIT.wave_number, GAIT.direction, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
    # the steps of ω matter: the ramp is not four cycles from rest
    rest = [GaitRunner(robot, GAIT, dt_max=1.0, steps_per_cycle=1600)
            for _ in RAMP_DEG]
    for r, w in zip(rest, RAMP_DEG):
        r.hold(math.radians(w))
    assert abs(rest[2].cycle().mean_v1x - theirs[2]) > 1e-3
    # and the default step is close: within 0.05 % of the speed
    run = GaitRunner(robot, GAIT)
    for omega_deg, reference in zip(RAMP_DEG, theirs):
        run.hold(math.radians(omega_deg))
        assert run.cycle().mean_v1x == pytest.approx(reference, rel=5e-4)


def test_ramp_runs_the_grid_in_one_simulation():
    robot = RobotParams(mu_s=0.6, mu_k=0.48)
    grid = [100.0, 200.0, 300.0]
    calls = []
    cells = protocols.run_ramp(robot, GAIT, grid, settle_cycles=1, progress=calls.append)
    assert [c.omega_deg_s for c in cells] == grid
    assert calls == [1] * 6 and all(c.cycles == 2 for c in cells)
    # The same by hand: one CycleRun, two cycles per value, the second measured.
    run = GaitRunner(robot, GAIT)
    for cell, omega_deg in zip(cells, grid):
        run.hold(math.radians(omega_deg))
        run.cycle()
        assert run.cycle().v1x == cell.v1x_m_s
    # and not the same as restarting from rest at each value
    assert cells[2].v1x_m_s != protocols.run_cell(robot, GAIT, 'rest', 300.0, 1).v1x_m_s


def _cycle_means(robot, omega_deg, count):
    run = GaitRunner(robot, GAIT)
    run.hold(math.radians(omega_deg))
    return [run.cycle() for _ in range(count)]


@pytest.mark.parametrize('mu_s, omega_deg', [(0.6, 300.0), (0.6, 800.0), (0.2, 600.0)])
def test_steady_stops_at_the_first_pair_of_cycles_within_the_tolerance(mu_s, omega_deg):
    robot = RobotParams(mu_s=mu_s, mu_k=0.8 * mu_s)
    cell = protocols.run_cell(robot, GAIT, 'steady', omega_deg)
    assert cell.converged
    measures = _cycle_means(robot, omega_deg, cell.cycles)
    means = [m.mean_v1x for m in measures]
    relative = [abs(b - a) / max(abs(a), abs(b)) for a, b in zip(means, means[1:])]
    assert relative[-1] <= protocols.STEADY_TOLERANCE
    assert all(r > protocols.STEADY_TOLERANCE for r in relative[:-1])
    assert cell.v1x_m_s == measures[-1].v1x and cell.slip_percent == measures[-1].slip_percent
    assert cell.cycles >= 2


def test_steady_flags_a_cell_that_does_not_settle_within_max_cycles():
    robot = RobotParams(mu_s=0.6, mu_k=0.48)
    full = protocols.run_cell(robot, GAIT, 'steady', 800.0)
    assert full.converged and full.cycles > 4
    capped = protocols.run_cell(robot, GAIT, 'steady', 800.0, max_cycles=4)
    assert not capped.converged and capped.cycles == 4
    assert capped.v1x_m_s == _cycle_means(robot, 800.0, 4)[-1].v1x
    # μ = 0 from rest spins forever: its cycle means never repeat
    frictionless = protocols.run_cell(RobotParams(mu_s=0.0, mu_k=0.0), GAIT, 'steady', 300.0,
                                      max_cycles=10)
    assert not frictionless.converged and frictionless.cycles == 10


def test_is_steady():
    assert protocols.is_steady(1.0, 1.0 + 0.9e-4)
    assert not protocols.is_steady(1.0, 1.0 + 1.1e-4)
    assert protocols.is_steady(-2.0, -2.0 - 1.9e-4)
    assert protocols.is_steady(0.0, 0.0)


@pytest.mark.parametrize('args, words', [
    (('fast', [100.0], None, None), "--protocol = 'fast'"),
    (('ramp', [100.0, 50.0], None, None), 'strictly increasing'),
    (('ramp', [100.0], None, 10), '--max-cycles = 10 is not allowed with --protocol ramp'),
    (('rest', [100.0], None, 10), '--max-cycles = 10 is not allowed with --protocol rest'),
    (('steady', [100.0], 2, None), '--settle-cycles = 2 is not allowed with --protocol steady'),
    (('steady', [100.0], None, 1), '--max-cycles = 1 is not allowed: must be an integer in '
                                   '[2, 1000]'),
    (('rest', [100.0], -1, None), '--settle-cycles = -1 is not allowed'),
    (('rest', [100.0], 5000, None), '[0, 1000]'),
    (('rest', [1e-6], None, None), '--omega-deg value 1e-06 is not allowed: every ω must be '
                                   'in [1, 36000] deg/s'),
    (('steady', [100.0, 1e9], None, None), '[1, 36000] deg/s'),
    (('rest', [float('nan')], None, None), '[1, 36000] deg/s'),
    (('rest', [100.0, 100.0], None, None), 'values repeat'),
    (('rest', [], None, None), 'empty'),
])
def test_bad_protocol_options_are_refused_in_one_line(args, words):
    with pytest.raises(ValueError) as error:
        protocols.validate_protocol_options(*args)
    assert words in str(error.value) and '\n' not in str(error.value)


def test_good_protocol_options_pass():
    protocols.validate_protocol_options('ramp', [20.0, 30.0], 0, None)
    protocols.validate_protocol_options('steady', [30.0, 20.0], None, 40)
    protocols.validate_protocol_options('rest', [30.0, 20.0], 4, None)


def test_run_cell_refuses_ramp_and_bad_input():
    with pytest.raises(ValueError, match='run_ramp'):
        protocols.run_cell(RobotParams(), GAIT, 'ramp', 100.0)
    with pytest.raises(ValueError, match=r'\[1, 36000\] deg/s'):
        protocols.run_cell(RobotParams(), GAIT, 'rest', 1e-6)
    with pytest.raises(ValueError, match='strictly increasing'):
        protocols.run_ramp(RobotParams(), GAIT, [300.0, 200.0])
