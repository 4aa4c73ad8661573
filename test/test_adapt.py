"""
snake-adapt in closed loop: the claims of issue 4, measured on the model.

The reference ω_sep is the steady one: it comes from running the sweep tool
(``snake_ros.tools.sweep.main``) in the test with ``--protocol steady`` (each cell cycled from
rest until two cycles agree within 1e-4) on a grid of 20°/s (the plateau) and 2 % steps
from 200 to 1000°/s.  The closed loop runs the gait for many cycles in a row, so the
slip it meets is the steady one; the ``rest`` protocol measures the start from rest,
whose transient puts its ω_sep about 28 % lower.

Claims (issue 4, "What it must show"):
- constant ground, μ_s ∈ {0.2, 0.6, 1.0}: held ω within ±10 % of ω_sep (steady), within 20
  cycles from 20°/s;
- step and patches: after each change, slip within 1 pp of the plateau and ω within
  ±10 % of the new ω_sep (steady) within 10 cycles (the controller's one-cycle upward probes,
  state 'probing', are its tests of the ground and are not held);
- from the first hold on, mean CoM speed above that of the best fixed ω safe on the
  whole course (the lowest steady ω_sep).
"""

import csv
import dataclasses
import math
import os

import numpy as np
import pytest
from snake_ros.control.strategy import FixedOmega
from snake_ros.tools import adapt, adapt_report, ros_engine, sweep
from snake_ros.tools.adapt_report import change_indices, first_hold_index, mean_com_speed
from snake_ros.tools.closed_loop import CSV_COLUMNS, run_model
from snake_ros.tools.scenario import load_scenario

REFERENCE_PROTOCOL = 'steady'
COURSE_MU = (0.2, 0.3, 0.6, 0.8, 0.9, 1.0)
STATES = {'starting', 'ramping', 'descending', 'bracketing', 'holding', 'probing',
          'recovering', 'no_grip'}


def reference_grid():
    count = int(math.ceil(math.log(1000.0 / 200.0) / math.log(1.02))) + 1
    return [20.0] + [float(w) for w in np.geomspace(200.0, 1000.0, count)]


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """{μ_s: (steady ω_sep rad/s, plateau %)} from the sweep tool."""
    out = tmp_path_factory.mktemp('sweep')
    grid = ','.join(f'{w:.6g}' for w in reference_grid())
    assert sweep.main(['--mu-s', ','.join(str(m) for m in COURSE_MU), '--mu-k-ratio', '0.8',
                       '--omega-deg', grid, '--protocol', REFERENCE_PROTOCOL,
                       '--jobs', '1', '--no-progress', '--out', str(out)]) == 0
    with open(out / 'separation.csv', newline='') as stream:
        separation = {float(r['mu_s']): math.radians(float(r['omega_sep_deg_s']))
                      for r in csv.DictReader(stream)}
    with open(out / 'sweep.csv', newline='') as stream:
        plateau = {float(r['mu_s']): float(r['slip_percent']) for r in csv.DictReader(stream)
                   if float(r['omega_deg_s']) == 20.0}
    return {mu: (separation[mu], plateau[mu]) for mu in COURSE_MU}


def good(row, omega_sep, plateau):
    return (abs(row.omega_rad_s / omega_sep - 1.0) <= 0.10
            and row.slip_percent <= plateau + 1.0)


def settled_from(rows, omega_sep, plateau, start=0, stop=None):
    """First index from which every cycle up to ``stop`` (but one-cycle probes) is good."""
    stop = len(rows) if stop is None else stop
    for i in range(start, stop):
        if good(rows[i], omega_sep, plateau) and all(
                good(r, omega_sep, plateau) or r.state == 'probing' for r in rows[i:stop]):
            return i
    return None


@pytest.mark.parametrize('mu_s', [0.2, 0.6, 1.0])
@pytest.mark.slow
def test_constant_ground_holds_the_separation_point(mu_s, reference):
    omega_sep, plateau = reference[mu_s]
    rows = run_model(load_scenario('constant', mu_s))
    first = settled_from(rows, omega_sep, plateau)
    held = [r.omega_rad_s for r in rows[first_hold_index(rows):] if r.state == 'holding']
    print(f'constant mu_s={mu_s}: settled after {first} cycles, held '
          f'{math.degrees(np.median(held)):.1f} deg/s vs omega_sep '
          f'{math.degrees(omega_sep):.1f} deg/s')
    assert first is not None and first < 20
    assert held and all(abs(w / omega_sep - 1.0) <= 0.10 for w in held)
    assert all(r.slip_percent <= plateau + 1.0 for r in rows if r.state == 'holding')
    assert rows[0].omega_rad_s == pytest.approx(math.radians(20.0))


@pytest.mark.parametrize('name', ['step', 'patches'])
@pytest.mark.slow
def test_changing_ground_resettles_within_10_cycles(name, reference):
    scenario = load_scenario(name)
    rows = run_model(scenario)
    changes = change_indices(scenario, rows)
    assert len(changes) == 2
    expected = [0.8, 0.3, 0.9]
    assert [rows[i].mu_s_head for i in [0] + changes] == expected
    bounds = [0] + changes + [len(rows)]
    for mu, start, stop in zip(expected, bounds[:-1], bounds[1:]):
        omega_sep, plateau = reference[mu]
        first = settled_from(rows, omega_sep, plateau, start, stop)
        print(f'{name}: mu_s={mu} from cycle {start}: settled after '
              f'{None if first is None else first - start} cycles')
        assert first is not None, (mu, start)
        assert first - start < (20 if start == 0 else 10), (mu, start, first)
        holding = [r for r in rows[first:stop] if r.state == 'holding']
        assert len(holding) >= 0.5 * (stop - first)


@pytest.mark.parametrize('name', ['step', 'patches'])
@pytest.mark.slow
def test_adaptive_beats_the_best_fixed_omega(name, reference):
    scenario = load_scenario(name)
    rows = run_model(scenario)
    start = first_hold_index(rows)
    safe = min(reference[mu][0] for mu in scenario.course_mu_s())
    fixed = run_model(dataclasses.replace(scenario, omega_start=safe),
                      strategy=FixedOmega(omega_start=safe, omega_min=safe))
    if scenario.schedule:
        # the ground changes in time: the same stretch of time
        window = [r for r in fixed if r.t_start >= rows[start].t_start - 1e-9
                  and r.time_s <= rows[-1].time_s + 1e-9]
    else:
        # the ground changes along x: the same stretch of course
        x_start = rows[start - 1].head_x
        window = [r for prev, r in zip(fixed, fixed[1:]) if prev.head_x >= x_start
                  and r.head_x <= rows[-1].head_x + 1e-9]
    assert len(window) > 10
    assert max(r.slip_percent for r in window) <= reference[0.3][1] + 1.0   # it is safe
    ratio = mean_com_speed(rows[start:]) / mean_com_speed(window)
    print(f'{name}: efficiency ratio {ratio:.3f} (adaptive {mean_com_speed(rows[start:]):.3f}'
          f' m/s, fixed {math.degrees(safe):.1f} deg/s {mean_com_speed(window):.3f} m/s)')
    assert ratio > 1.0


def test_zero_friction_does_not_run_away():
    rows = run_model(load_scenario('constant', 0.0), cycles=6)
    assert max(r.omega_rad_s for r in rows) <= math.radians(20.0) * (1 + 1e-12)
    assert rows[-1].next_state == 'no_grip'
    assert all(r.slip_percent > 50.0 for r in rows)


def test_patches_crawl_toward_plus_x():
    scenario = load_scenario('patches')
    rows = run_model(scenario, cycles=4)
    x = [r.head_x for r in rows]
    assert all(b > a + 0.5 for a, b in zip(x, x[1:]))      # ~1 m per cycle, toward +x
    assert rows[0].mu_s_head == 0.8


def test_cli_writes_csv_and_figure(tmp_path, capsys):
    out = tmp_path / 'run'
    assert adapt.main(['--scenario', 'constant', '--mu-s', '0.6', '--engine', 'model',
                       '--out', str(out), '--cycles', '25', '--no-reference',
                       '--no-progress']) == 0
    with open(out / 'adapt.csv', newline='') as stream:
        lines = list(csv.reader(stream))
    assert lines[0] == CSV_COLUMNS
    assert ','.join(lines[0]) == 'time_s,omega_rad_s,celerity_m_s,v1x_m_s,slip_percent,' \
        'mu_s_head,state,winding_angle_rad,com_speed_m_s'
    assert len(lines) == 26
    rows = adapt_report.read_csv(str(out / 'adapt.csv'))
    assert {r.state for r in rows} <= STATES
    assert all(r.mu_s_head == 0.6 for r in rows)
    times = [r.time_s for r in rows]
    assert all(b > a for a, b in zip(times, times[1:]))
    for r in rows:     # Eq. 21 and c = ω/k, with k = 2π/l for the default robot
        assert r.celerity_m_s == pytest.approx(r.omega_rad_s / (2 * math.pi))
        assert r.slip_percent == pytest.approx((r.celerity_m_s - abs(r.v1x_m_s))
                                               / r.celerity_m_s * 100.0)
    assert os.path.getsize(out / 'adapt.png') > 10000
    assert 'mu_s = 0.60' in capsys.readouterr().out


def test_cli_rejects_bad_input(tmp_path):
    with pytest.raises(SystemExit) as error:
        adapt.main(['--scenario', 'nowhere', '--out', str(tmp_path)])
    assert error.value.code == 2
    with pytest.raises(SystemExit):
        adapt.main(['--scenario', 'step', '--mu-s', '0.5', '--out', str(tmp_path)])
    with pytest.raises(SystemExit):
        adapt.main(['--scenario', 'constant', '--mu-s', '-1', '--out', str(tmp_path)])
    with pytest.raises(ValueError, match='known scenarios'):
        load_scenario('nowhere')
    with pytest.raises(ValueError, match='--mu-s applies to a uniform ground'):
        load_scenario('patches', mu_s=0.4)


def test_scenario_files_say_what_the_issue_asks():
    constant = load_scenario('constant')
    assert constant.uniform and constant.mu_s == 0.6
    assert constant.mu_s_choices == (0.2, 0.6, 1.0)
    assert constant.omega_start == pytest.approx(math.radians(20.0))
    step = load_scenario('step')
    assert step.mu_s == 0.8 and [mu for _, mu in step.schedule] == [0.3, 0.9]
    patches = load_scenario('patches')
    assert patches.zones.mu_s == (0.8, 0.3, 0.9)
    assert patches.zones.mu_k == pytest.approx((0.64, 0.24, 0.72))
    for scenario in (constant, step, patches):
        assert scenario.mu_k_ratio == 0.8 and scenario.strategy == 'ground_adaptive'


@pytest.mark.ros
@pytest.mark.slow
def test_the_ros_engine_leaves_this_process_environment_as_it_was(monkeypatch):
    """The nodes get their environment through env=; os.environ is the same after a run."""
    from domain_coordinator import domain_id

    # ros_env.sh exports the discovery range: unset here, an engine that set it would show.
    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    before = dict(os.environ)
    info = {}
    with domain_id() as domain:
        # From 200°/s: two cycles in 3.6 s of sim time (36 s from the default 20°/s).
        scenario = dataclasses.replace(load_scenario('constant', 0.6),
                                       omega_start=math.radians(200.0))
        rows = ros_engine.run_ros(scenario, cycles=2, domain=int(domain), info=info,
                                  timeout=300.0)
    assert dict(os.environ) == before
    assert len(rows) == 2
    assert info['exit_codes'] == {'adaptation': 0, 'gait': 0, 'simulator': 0}, info


@pytest.mark.ros
@pytest.mark.slow
def test_the_ros_engine_logs_go_under_out_and_nothing_to_the_temp_dir(tmp_path, capsys):
    """The nodes' logs and parameter files land in DIR/logs/; the system temp dir stays empty."""
    import tempfile
    system_tmp = tempfile.gettempdir()      # this test's own (conftest), empty so far
    assert os.listdir(system_tmp) == []
    out = tmp_path / 'out'
    # The constant scenario from 200°/s: two cycles in 3.6 s of sim time (36 s from 20°/s).
    scenario = tmp_path / 'fast_start.yaml'
    scenario.write_text('name: fast_start\nmu_s: 0.6\nomega_start_deg_s: 200.0\ncycles: 40\n'
                        'strategy: ground_adaptive\n')
    assert adapt.main(['--scenario', str(scenario), '--engine', 'ros',
                       '--cycles', '2', '--no-reference', '--no-progress',
                       '--out', str(out)]) == 0, capsys.readouterr().err
    logs = sorted(os.listdir(out / 'logs'))
    assert logs == ['adaptation.log', 'gait.log', 'scenario.yaml', 'simulator.log'], logs
    assert (out / 'logs' / 'simulator.log').stat().st_size > 0
    assert os.listdir(system_tmp) == []


def test_the_ros_engine_sends_an_unanswered_request_again(monkeypatch):
    """A request whose answer is lost goes again each RESEND_S, until the deadline."""
    import time
    import types

    from rclpy.task import Future
    monkeypatch.setattr(ros_engine, 'RESEND_S', 0.02)
    engine = ros_engine.RosEngine.__new__(ros_engine.RosEngine)
    engine.processes = []
    engine.executor = types.SimpleNamespace(spin_once=lambda timeout_sec: time.sleep(0.002))
    sent = []

    def send(answer_at=3):
        sent.append(Future())
        if len(sent) == answer_at:
            sent[-1].set_result('answered')
        return sent[-1]

    engine.deadline = time.monotonic() + 30.0
    assert engine.answer(send, 'the answer') == 'answered'
    assert len(sent) == 3                 # two lost, the third answered
    sent.clear()
    engine.deadline = time.monotonic() + 0.2
    with pytest.raises(RuntimeError, match='timed out waiting for the answer'):
        engine.answer(lambda: send(answer_at=None), 'the answer')
    assert len(sent) >= 5


@pytest.mark.ros
@pytest.mark.slow
def test_ros_engine_matches_the_model_engine():
    """--engine ros (the three installed nodes) holds the ω the model engine holds."""
    from domain_coordinator import domain_id

    scenario = load_scenario('constant', 0.6)
    model = run_model(scenario, cycles=25)
    info = {}
    with domain_id() as domain:
        ros = ros_engine.run_ros(scenario, cycles=25, domain=int(domain), info=info,
                                 timeout=600.0)
    assert info['exit_codes'] == {'adaptation': 0, 'gait': 0, 'simulator': 0}, info

    assert len(ros) == 25
    # the twin fed the node's readings made the node's decisions
    assert info['command_mismatches'] == 0, info

    def held(rows):
        return float(np.median([r.omega_rad_s for r in rows if r.state == 'holding']))

    print(f'held omega: ros {math.degrees(held(ros)):.1f} deg/s, model '
          f'{math.degrees(held(model)):.1f} deg/s '
          f'({100 * (held(ros) / held(model) - 1):+.2f} %)')
    assert abs(held(ros) / held(model) - 1.0) <= 0.05
    assert ros[1].slip_percent == pytest.approx(model[1].slip_percent, abs=0.05)  # plateau
