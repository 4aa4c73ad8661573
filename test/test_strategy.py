"""
Adaptation strategies (snake_ros.control.strategy) on synthetic cycle data, no simulation.

The synthetic plant has what the model shows: a slip plateau at low ω, a steep rise
past a knee (cubic in ω/ω_knee − 1, as the model's steady cycles), and cycle means
that lag the steady speed after a change of ω (the settle cycle: high when the robot
must speed up, low when it must slow down).  Its μ is a knee ∝ √μ; the strategy is
never told it.
"""

import logging
import math
import random

import pytest
from snake_ros.control.strategy import (CycleMeasurement, Decision, FixedOmega,
                                        GroundAdaptiveController, make_strategy, RampAndHold)

DEG = math.pi / 180.0
WAVENUMBER = 2.0 * math.pi      # k of the default robot (1/m)


class Plant:
    """Cycle-mean forward speed of a robot on a ground with a slip knee."""

    def __init__(self, knee_deg=550.0, plateau=3.66, gain=280.0, lag=0.1, carry=0.005,
                 noise_pp=0.0, seed=1):
        self.knee = knee_deg * DEG
        self.plateau = plateau
        self.gain = gain
        self.lag = lag          # cycle mean = steady + lag s (start speed − steady)
        self.carry = carry      # end speed = steady + carry s (start speed − steady)
        #                         with s = min(1, (ω/ω_knee)²)
        self.noise = noise_pp
        self.rng = random.Random(seed)
        self.speed = 0.0        # at rest
        self.t = 0.0
        self.odd = {}           # cycle index -> pp added to the slip that cycle

    def steady_slip(self, omega):
        if self.knee <= 0.0:
            return 100.0        # μ = 0: no propulsion at any ω
        rise = self.gain * max(0.0, omega / self.knee - 1.0) ** 3
        return self.plateau + rise / (1.0 + rise / 40.0)   # far past it, speed saturates

    def crossing(self, excess_pp):
        """ω (rad/s) where the steady slip is plateau + excess_pp."""
        rise = excess_pp / (1.0 - excess_pp / 40.0)
        return self.knee * (1.0 + (rise / self.gain) ** (1.0 / 3.0))

    def cycle(self, omega, index):
        celerity = omega / WAVENUMBER
        steady = celerity * (1.0 - self.steady_slip(omega) / 100.0)
        # the faster the gait relative to the grip, the longer the robot takes to follow
        scale = min(1.0, (omega / self.knee) ** 2) if self.knee > 0.0 else 1.0
        mean = steady + self.lag * scale * (self.speed - steady)
        self.speed = steady + self.carry * scale * (self.speed - steady)
        slip = (celerity - mean) / celerity * 100.0 + self.rng.gauss(0.0, self.noise) \
            + self.odd.get(index, 0.0)
        self.t += 2.0 * math.pi / omega + 0.1
        return CycleMeasurement(self.t, omega, celerity, celerity * (1.0 - slip / 100.0))


def run(strategy, plant, cycles, events=None):
    """[(index, ω of the cycle, measured slip, state of the cycle)]; events: {i: f(plant)}."""
    rows = []
    omega, state = strategy.omega, strategy.state
    for i in range(cycles):
        if events and i in events:
            events[i](plant)
        m = plant.cycle(omega, i)
        slip = (m.celerity - abs(m.v1x)) / m.celerity * 100.0
        decision = strategy.update(m)
        rows.append((i, omega, slip, state))
        omega, state = decision.omega, decision.state
    return rows


def settled_from(rows, target, plateau, start=0, stop=None, band=1.0, window=0.10):
    """
    Return the first index of ``rows`` from which every cycle has settled, up to ``stop``.

    Settled: every cycle (but the controller's one-cycle probes) has |ω/target − 1| ≤
    window and slip ≤ plateau + band. None if no such index.
    """
    stop = len(rows) if stop is None else stop
    good = [abs(r[1] / target - 1.0) <= window and r[2] <= plateau + band
            for r in rows[start:stop]]
    probes = [r[3] == 'probing' for r in rows[start:stop]]
    for i in range(len(good)):
        if all(g or p for g, p in zip(good[i:], probes[i:])) and good[i]:
            return start + i
    return None


def held(rows, last=5):
    return [r[1] for r in rows[-last:] if r[3] == 'holding']


# ------------------------------------------------------------------ interface


def test_make_strategy_names_and_errors():
    assert isinstance(make_strategy('ground_adaptive'), GroundAdaptiveController)
    assert isinstance(make_strategy('ramp_and_hold'), RampAndHold)
    assert isinstance(make_strategy('fixed', omega=0.7), FixedOmega)
    with pytest.raises(ValueError, match="strategy = 'sideways'"):
        make_strategy('sideways')
    with pytest.raises(ValueError, match='growth'):
        make_strategy('ground_adaptive', growth=0.5)
    with pytest.raises(ValueError, match='omega_start'):
        make_strategy('ground_adaptive', omega_start=10.0, omega_max=5.0)
    with pytest.raises(ValueError, match='unexpected keyword'):
        make_strategy('ramp_and_hold', wobble=1)


def test_reset_starts_again_from_the_given_omega():
    strategy = GroundAdaptiveController(omega_start=20 * DEG)
    rows = run(strategy, Plant(), 30)
    assert strategy.plateau is not None and rows[-1][3] in ('holding', 'probing')
    decision = strategy.reset(30 * DEG)
    assert decision == Decision(30 * DEG, 'starting')
    assert strategy.plateau is None and strategy.lo is None
    with pytest.raises(ValueError, match='omega'):
        strategy.reset(-1.0)


# ------------------------------------------------------- ground-adaptive


@pytest.mark.parametrize('knee_deg', [280.0, 490.0, 640.0])   # about μ_s = 0.2, 0.6, 1.0
def test_converges_near_separation_within_20_cycles(knee_deg):
    plant = Plant(knee_deg)
    strategy = GroundAdaptiveController()
    rows = run(strategy, plant, 40)
    separation = plant.crossing(1.0)
    first = settled_from(rows, separation, plant.plateau)
    assert first is not None and first < 20, first
    omega = held(rows)
    assert omega and all(abs(w / separation - 1.0) <= 0.10 for w in omega)
    assert rows[-1][2] <= plant.plateau + 1.0


def test_beats_the_paper_ramp():
    plant = Plant(490.0)
    separation = plant.crossing(1.0)
    adaptive = run(GroundAdaptiveController(), Plant(490.0), 80)
    ramp = run(RampAndHold(), Plant(490.0), 80)
    first_adaptive = settled_from(adaptive, separation, plant.plateau)
    first_ramp = settled_from(ramp, separation, plant.plateau)
    assert first_adaptive is not None and first_ramp is not None
    assert first_adaptive < first_ramp / 2, (first_adaptive, first_ramp)


@pytest.mark.parametrize('plateau', [1.5, 7.0])
def test_plateau_is_learned_not_assumed(plateau):
    plant = Plant(490.0, plateau=plateau)
    strategy = GroundAdaptiveController()
    rows = run(strategy, plant, 40)
    assert strategy.plateau == pytest.approx(plateau, abs=0.1)
    separation = plant.crossing(1.0)
    assert settled_from(rows, separation, plateau) is not None
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows))


def test_settle_cycles_are_not_taken_at_face_value():
    # A robot that lags a lot: the settle cycle after ×2 reads ~25 pp of slip.
    plant = Plant(490.0, lag=0.5, carry=0.1)
    strategy = GroundAdaptiveController()
    rows = run(strategy, plant, 50)
    separation = plant.crossing(1.0)
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows, 10))
    # it did try ω well above the first transient reading's 'separation'
    assert max(r[1] for r in rows) > separation


def test_approaches_separation_from_above():
    plant = Plant(490.0)
    strategy = GroundAdaptiveController(omega_start=900 * DEG, omega_min=20 * DEG)
    rows = run(strategy, plant, 40)
    separation = plant.crossing(1.0)
    assert strategy.plateau == pytest.approx(plant.plateau, abs=0.1)
    assert settled_from(rows, separation, plant.plateau) is not None
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows))


def test_one_odd_cycle_while_holding_changes_nothing():
    plant = Plant(490.0)
    strategy = GroundAdaptiveController(probe_interval=50, probe_interval_max=50)
    rows = run(strategy, plant, 25)
    assert rows[-1][3] == 'holding'
    omega = strategy.omega
    plant.odd[25] = 25.0                            # one cycle reads 25 pp more slip
    rows += run_more(strategy, plant, 25, 10)
    assert [r[1] for r in rows[25:]] == [omega] * 10
    assert {r[3] for r in rows[25:]} == {'holding'}


def run_more(strategy, plant, start, count):
    rows = []
    omega, state = strategy.omega, strategy.state
    for i in range(start, start + count):
        m = plant.cycle(omega, i)
        slip = (m.celerity - abs(m.v1x)) / m.celerity * 100.0
        decision = strategy.update(m)
        rows.append((i, omega, slip, state))
        omega, state = decision.omega, decision.state
    return rows


@pytest.mark.parametrize('index', [4, 7, 9])
def test_one_odd_cycle_while_ramping_does_not_spoil_the_hold(index):
    plant = Plant(490.0)
    plant.odd[index] = 30.0
    rows = run(GroundAdaptiveController(), plant, 60)
    separation = plant.crossing(1.0)
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows, 10))
    assert 'no_grip' not in {r[3] for r in rows}


def test_noise_does_not_start_false_recoveries():
    plant = Plant(490.0, noise_pp=0.05, seed=7)
    rows = run(GroundAdaptiveController(), plant, 120)
    separation = plant.crossing(1.0)
    first = settled_from(rows, separation, plant.plateau)
    assert first is not None and first < 25
    assert 'recovering' not in {r[3] for r in rows[first:]}


def test_no_runaway_at_zero_friction():
    plant = Plant(knee_deg=0.0)                      # μ = 0: slip ≈ 100 % at every ω
    strategy = GroundAdaptiveController(omega_start=20 * DEG, omega_min=10 * DEG)
    rows = run(strategy, plant, 30)
    assert max(r[1] for r in rows) <= 20 * DEG * (1 + 1e-12)
    assert rows[-1][1] == pytest.approx(10 * DEG)
    assert strategy.state == 'no_grip'
    assert {r[3] for r in rows[-10:]} == {'no_grip'}
    # grip comes back: it ramps again and holds
    plant.knee = 490.0 * DEG
    rows = run_more(strategy, plant, 30, 40)
    separation = plant.crossing(1.0)
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows))


def test_ground_goes_to_zero_friction_while_holding():
    plant = Plant(490.0)
    strategy = GroundAdaptiveController(omega_min=20 * DEG)
    run(strategy, plant, 25)
    plant.knee = 0.0
    rows = run_more(strategy, plant, 25, 25)
    assert strategy.state == 'no_grip'
    assert rows[-1][1] == pytest.approx(20 * DEG)
    assert max(r[1] for r in rows) <= rows[0][1] * 1.0001   # it never went up


@pytest.mark.parametrize('new_knee', [300.0, 700.0])   # slipperier, grippier
def test_refinds_separation_within_10_cycles_after_a_change(new_knee):
    plant = Plant(560.0)
    strategy = GroundAdaptiveController()
    rows = run(strategy, plant, 40)
    assert rows[-1][3] in ('holding', 'probing')
    plant.knee = new_knee * DEG
    rows += run_more(strategy, plant, 40, 40)
    separation = plant.crossing(1.0)
    first = settled_from(rows, separation, plant.plateau, start=40)
    assert first is not None and first - 40 < 10, first
    assert 'no_grip' not in {r[3] for r in rows}


def test_bad_inputs_are_ignored_with_a_warning(caplog):
    warnings = []
    strategy = GroundAdaptiveController(on_warning=warnings.append)
    plant = Plant(490.0)
    run(strategy, plant, 12)
    before = strategy.decision
    cycles = strategy.cycles
    bad = [CycleMeasurement(100.0, strategy.omega, 0.5, math.nan),
           CycleMeasurement(100.0, strategy.omega, 0.0, 0.4),
           CycleMeasurement(100.0, strategy.omega, -0.5, 0.4),
           CycleMeasurement(100.0, math.inf, 0.5, 0.4),
           CycleMeasurement(math.nan, strategy.omega, 0.5, 0.4),
           CycleMeasurement(100.0, strategy.omega, 0.5, None)]
    with caplog.at_level(logging.WARNING, logger='snake_ros.strategy'):
        for m in bad:
            assert strategy.update(m) == before
    assert strategy.cycles == cycles and strategy.ignored_cycles == len(bad)
    assert len(warnings) == len(bad)
    assert 'v1x = nan' in warnings[0] and 'celerity = 0.0' in warnings[1]
    assert 'celerity = -0.5' in warnings[2] and 'omega = inf' in warnings[3]
    assert len([r for r in caplog.records if 'cycle ignored' in r.getMessage()]) == len(bad)
    # and it carries on as if they never came
    rows = run_more(strategy, plant, 12, 30)
    separation = plant.crossing(1.0)
    assert all(abs(w / separation - 1.0) <= 0.10 for w in held(rows))


def test_a_cycle_at_another_omega_is_not_judged():
    strategy = GroundAdaptiveController()
    plant = Plant(490.0)
    run(strategy, plant, 6)
    decision = strategy.decision
    other = plant.cycle(strategy.omega * 0.5, 99)           # the gait lags our command
    assert strategy.update(other) == decision
    assert strategy.cycles == 6


def test_holds_at_omega_max_when_it_never_slips():
    strategy = GroundAdaptiveController(omega_max=300 * DEG)
    rows = run(strategy, Plant(2000.0), 20)
    assert rows[-1][1] == pytest.approx(300 * DEG)
    assert rows[-1][3] == 'holding'


# --------------------------------------------------------------- ramp and hold


def test_ramp_and_hold_steps_up_then_holds_below_departure():
    plant = Plant(300.0, lag=0.0, carry=0.0)
    strategy = RampAndHold(omega_step=20 * DEG, settle_cycles=1)
    rows = run(strategy, plant, 60)
    omegas = [r[1] for r in rows]
    # two cycles per ω (one settle, one measured), 20°/s apart
    assert omegas[:6] == pytest.approx([20 * DEG, 20 * DEG, 40 * DEG, 40 * DEG, 60 * DEG,
                                        60 * DEG])
    assert strategy.state == 'holding'
    assert plant.steady_slip(strategy.omega) <= plant.plateau + 1.0
    assert plant.steady_slip(strategy.omega + 20 * DEG) > plant.plateau + 1.0
    assert all(r[1] == strategy.omega for r in rows[-10:])


def test_fixed_omega_never_moves():
    strategy = FixedOmega(omega=5.0)
    rows = run(strategy, Plant(100.0), 5)
    assert [r[1] for r in rows] == [5.0] * 5
    assert strategy.state == 'fixed'
