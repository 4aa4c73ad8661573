"""
The fastest_gait strategy against the efficiency map's table (docs/studies.md), model engine.

From rest at alpha_o = 30 deg and 20 deg/s on the default robot (K_n = 1): the held
gait's CoM speed (mean of the last 20 of 400 cycles) is at least 90 % of the map's
fastest speed for that mu_s, and the slip at hold stays within plateau + 1 pp.  mu_s 0.6
runs here; scripts/fastest_targets.py runs all three and the step and patches scenarios.
"""

from dataclasses import replace
import math
import os
import re

import pytest

from snake_ros.control.fastest_gait import FastestGait
from snake_ros.control.strategy import CycleMeasurement, make_strategy
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.model.protocols import run_cell
from snake_ros.tools.closed_loop import run_model
from snake_ros.tools.scenario import load_scenario

STUDIES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'docs',
                       'studies.md')


def map_best(mu_s: float, wave_number: int = 1) -> float:
    """Return the efficiency map's fastest CoM speed (m/s) for ``mu_s``, from its table."""
    with open(STUDIES, encoding='utf-8') as stream:
        for line in stream:
            cells = [c.strip() for c in line.strip().strip('|').split('|')]
            if len(cells) == 7 and cells[0] == str(wave_number) and \
                    re.fullmatch(r'[0-9.]+', cells[1]) and float(cells[1]) == mu_s:
                return float(cells[4])
    raise AssertionError(f'no row for mu_s {mu_s} in {STUDIES}')


@pytest.mark.parametrize('mu_s', [0.6])
def test_held_gait_reaches_90_percent_of_the_map_best(mu_s):
    scenario = replace(load_scenario('constant', mu_s), cycles=400, strategy='fastest_gait')
    rows = run_model(scenario)
    assert len(rows) == 400
    assert rows[0].winding_angle_rad == pytest.approx(math.radians(30.0))
    tail = rows[-20:]
    speed = sum(r.com_speed * (r.time_s - r.t_start) for r in tail) / \
        sum(r.time_s - r.t_start for r in tail)
    assert speed >= 0.9 * map_best(mu_s)
    # it got there by a smaller winding angle, not by ω alone
    assert tail[-1].winding_angle_rad < math.radians(20.0)
    # slip at hold: within 1 pp of the plateau, the map's rule: the steady slip at the
    # lowest ω of its grid (20 deg/s), at the angle held
    alpha = tail[-1].winding_angle_rad
    robot = replace(RobotParams(), mu_s=mu_s, mu_k=scenario.mu_k(mu_s))
    plateau = run_cell(robot, replace(GaitParams(), winding_angle=alpha), 'steady',
                       20.0).slip_percent
    assert 3.0 < plateau < 4.0
    assert all(r.slip_percent <= plateau + 1.0 for r in tail if r.state == 'holding')
    assert sum(r.state == 'holding' for r in tail) >= 10
    # reaches 90 % within 250 cycles
    first = next(i for i, r in enumerate(rows) if r.com_speed >= 0.9 * map_best(mu_s))
    assert first < 250


class Ground:
    """A toy ground for the strategy alone: steady slip = P below ω_sep(α), rising above."""

    def __init__(self, omega_sep_10deg=17.8, plateau=3.3):
        self.omega_sep_10deg = omega_sep_10deg
        self.plateau = plateau

    def cycle(self, t, omega, alpha):
        sep = self.omega_sep_10deg * math.sqrt(math.radians(10.0) / alpha)
        slip = self.plateau + max(0.0, omega / sep - 1.0) * 100.0
        k = 2.0 * math.pi
        c = omega / k
        v = c * (1.0 - slip / 100.0)
        return CycleMeasurement(t, omega, c, v, com_speed=v, winding_angle=alpha)


def test_strategy_on_a_toy_ground_goes_to_the_smallest_angle_and_holds_below_separation():
    # on this ground ω_sep grows as α_o shrinks, so the fastest gait is at alpha_min
    strategy = make_strategy('fastest_gait', omega_start=math.radians(20.0),
                             omega_min=0.1, omega_max=100.0)
    assert isinstance(strategy, FastestGait)
    ground = Ground()
    decision = strategy.reset()
    assert decision.winding_angle == pytest.approx(math.radians(30.0))
    t = 0.0
    for _ in range(400):
        t += 2.0 * math.pi / decision.omega
        decision = strategy.update(ground.cycle(t, decision.omega, decision.winding_angle))
    assert decision.state == 'holding'
    assert strategy.alpha_min <= decision.winding_angle <= 1.05 * strategy.alpha_min
    sep = ground.omega_sep_10deg * math.sqrt(math.radians(10.0) / decision.winding_angle)
    assert 0.9 * sep <= decision.omega <= sep * 1.005


@pytest.mark.parametrize('field, value', [
    ('alpha_min', 0.0), ('alpha_max', math.pi / 2), ('alpha_step', 1.0), ('target_pp', -1.0),
    ('winding_angle_start', 1.2), ('max_settle_cycles', 1)])
def test_bad_settings_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        make_strategy('fastest_gait', **{field: value})


def test_on_slipperier_ground_omega_drops_at_once_and_the_search_runs_again():
    strategy = make_strategy('fastest_gait', omega_start=math.radians(20.0),
                             omega_min=0.1, omega_max=100.0)
    ground = Ground()
    decision = strategy.reset()
    t = 0.0

    def run(cycles):
        nonlocal decision, t
        slips = []
        for _ in range(cycles):
            t += 2.0 * math.pi / decision.omega
            m = ground.cycle(t, decision.omega, decision.winding_angle)
            slips.append((m.celerity - m.v1x) / m.celerity * 100.0)
            decision = strategy.update(m)
        return slips

    run(400)
    assert decision.state == 'holding'
    alpha = decision.winding_angle
    assert len(strategy.results) >= 3          # angles tried on the first ground
    ground.omega_sep_10deg *= 0.6              # slipperier: separation at 0.6 of the ω
    slips = run(150)
    # ω drops at once: one cycle far above the plateau, then none above plateau + 5 pp
    assert slips[0] > ground.plateau + 5.0
    assert all(s <= ground.plateau + 5.0 for s in slips[1:])
    # the search ran again on the new ground (the old angles were forgotten), and it
    # holds below the new separation
    assert strategy.results and len(strategy.results) < 3
    assert decision.state == 'holding' and decision.winding_angle == pytest.approx(alpha)
    sep = ground.omega_sep_10deg * math.sqrt(math.radians(10.0) / decision.winding_angle)
    assert 0.9 * sep <= decision.omega <= sep * 1.005
