"""Measures of docs/model.md §6–7 on the model (no ROS)."""

import math

import numpy as np
import pytest

from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.measures import find_separation, run_gait, slip_factor
from snake_ros.model.params import GaitParams, RobotParams


def test_slip_factor_is_eq_21():
    assert slip_factor(2.0, 1.5) == pytest.approx(25.0)
    assert slip_factor(2.0, -1.5) == pytest.approx(25.0)      # |V_1x|
    with pytest.raises(ValueError, match='celerity'):
        slip_factor(0.0, 1.0)


def test_find_separation_rules():
    omegas = np.arange(1.0, 8.0)
    assert find_separation(omegas, [3.6, 3.7, 4.5, 4.7, 9.0, 30.0, 60.0]) == 2
    assert find_separation(omegas, [3.6] * 7) is None                  # never leaves the plateau
    assert find_separation(omegas, [85.0] * 7) is None                 # μ = 0: no plateau at all
    assert find_separation(omegas, [3.6, 20, 30, 40, 50, 60, 70]) == 0
    with pytest.raises(ValueError, match='increasing'):
        find_separation([1.0, 1.0], [3.0, 3.0])


def test_head_first_by_default_and_tail_first_with_literal_eq16():
    robot = RobotParams()
    omega = math.radians(100)
    forward = run_gait(robot, GaitParams(direction=1), omega)
    backward = run_gait(robot, GaitParams(direction=-1), omega)
    # both grip; the measures are |mean V_1x|, so look at the sign in the simulation itself
    assert forward.slip_percent < 5.0 and backward.slip_percent < 5.0
    from snake_ros.model.dynamics import SnakeSimulation
    for direction, sign in ((1, -1.0), (-1, 1.0)):
        gait = SerpenoidGait(robot, GaitParams(direction=direction))
        sim = SnakeSimulation(robot, dt=2e-3)
        q, qd, _ = gait.joint_motion(0.0, omega)
        sim.reset(q, qd)
        phase = omega * 2e-3 * np.arange(1, 1801)
        record = sim.advance(*gait.joint_motion(phase, omega))
        # F_1's x axis points to the tail: head-first motion has V_1x < 0
        assert sign * record.eta[:, 0].mean() > 0.2


def test_plateau_slip_of_a_discrete_chain_is_about_3_6_percent():
    result = run_gait(RobotParams(), GaitParams(), math.radians(100))
    assert 3.0 < result.slip_percent < 4.2
    assert result.v1x == pytest.approx(result.celerity * (1 - result.slip_percent / 100))
    # from rest, the CoM advances at nearly the head speed when nothing slips
    assert 0.85 * result.v1x < result.com_speed <= result.v1x


def test_run_gait_rejects_bad_input():
    with pytest.raises(ValueError, match='omega'):
        run_gait(RobotParams(), GaitParams(), -1.0)
    with pytest.raises(ValueError, match='settle_cycles'):
        run_gait(RobotParams(), GaitParams(), 1.0, settle_cycles=-1)
