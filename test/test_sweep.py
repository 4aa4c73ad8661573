"""
The sweep CLI and the paper's findings on its default grid (no ROS).

The default grid is ω = 20, 40, ..., 3000°/s (150 values).  The ramp's cost of a step in ω
is also checked on the earlier 60-value grid (steps of 50.5°/s), where it passes the
separation rule at μ_s 0.2 on its own.

The default protocol is ``ramp`` (the paper's); ``--protocol rest`` is the earlier default
and keeps its numbers; ``--protocol steady`` is what the adaptive gait is judged against.
Signals and one-line errors at the level of the installed executable are in
test/test_sweep_cli.py.
"""

import csv
import math

import numpy as np
import pytest
from snake_ros.model import protocols
from snake_ros.model.measures import run_gait
from snake_ros.model.params import gait_params_from, GaitParams, robot_params_from, RobotParams
from snake_ros.nodes.parameters import default_config_path, load_param_file
from snake_ros.tools import sweep, sweep_report
from snake_ros.tools.output import format_float

MEASURE_HEADER = ('mu_s,mu_k,omega_deg_s,omega_rad_s,celerity_m_s,v1x_m_s,slip_percent,'
                  'com_speed_m_s')
SWEEP_HEADER = MEASURE_HEADER + ',protocol,cycles,converged'
SEPARATION_HEADER = 'mu_s,mu_k,omega_sep_deg_s,celerity_sep_m_s,v1x_sep_m_s,com_speed_sep_m_s'
FLOAT_COLUMNS = MEASURE_HEADER.split(',')


def _run(out, *argv):
    assert sweep.main(['--out', str(out), '--jobs', '2', '--no-progress', *argv]) == 0
    return out


@pytest.fixture(scope='module')
def default_sweep(tmp_path_factory):
    return _run(tmp_path_factory.mktemp('sweep_ramp'))


@pytest.fixture(scope='module')
def rest_sweep(tmp_path_factory):
    return _run(tmp_path_factory.mktemp('sweep_rest'), '--protocol', 'rest')


COARSE_GRID = '20:3000:60'          # the earlier default: steps of 2980/59 = 50.5°/s


@pytest.fixture(scope='module')
def coarse_ramp_sweep(tmp_path_factory):
    return _run(tmp_path_factory.mktemp('sweep_ramp_coarse'), '--mu-s', '0.2,0.4,0.6,0.8,1.0',
                '--omega-deg', COARSE_GRID)


def _rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def _curves(out):
    curves = {}
    for r in _rows(out / 'sweep.csv'):
        curves.setdefault(float(r['mu_s']), []).append(
            [float(r[k]) for k in ('omega_deg_s', 'celerity_m_s', 'v1x_m_s', 'slip_percent',
                                   'com_speed_m_s')])
    return {mu: np.array(sorted(v)) for mu, v in curves.items()}


def _separations(out):
    return {float(r['mu_s']): r for r in _rows(out / 'separation.csv')}


# ------------------------------------------------------------------ files and columns


@pytest.mark.parametrize('fixture, protocol, cycles', [('default_sweep', 'ramp', '1'),
                                                       ('rest_sweep', 'rest', '2')])
def test_outputs_have_the_exact_headers_and_figures(request, fixture, protocol, cycles):
    out = request.getfixturevalue(fixture)
    assert (out / 'sweep.csv').read_text().splitlines()[0] == SWEEP_HEADER
    assert (out / 'separation.csv').read_text().splitlines()[0] == SEPARATION_HEADER
    for name in sweep_report.FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20000
    assert not [p for p in out.iterdir() if p.name.startswith('.')], 'temporary files left'
    rows = _rows(out / 'sweep.csv')
    assert len(rows) == 6 * 150
    assert {float(r['mu_s']) for r in rows} == {0.0, 0.2, 0.4, 0.6, 0.8, 1.0}
    omegas = sorted({float(r['omega_deg_s']) for r in rows})
    assert omegas == [20.0 * k for k in range(1, 151)]      # 20, 40, ..., 3000 exactly
    for r in rows:
        assert float(r['mu_k']) == pytest.approx(0.8 * float(r['mu_s']))
        assert float(r['omega_rad_s']) == pytest.approx(math.radians(float(r['omega_deg_s'])))
        assert (r['protocol'], r['cycles'], r['converged']) == (protocol, cycles, 'true')


def test_csvs_carry_no_float_noise(default_sweep):
    text = (default_sweep / 'sweep.csv').read_text()
    assert '0.16000000000000003' not in text and '0.48000000000000004' not in text
    for row in _rows(default_sweep / 'sweep.csv'):
        for column in FLOAT_COLUMNS:
            assert row[column] == format_float(float(row[column]))
            assert len(row[column].lstrip('-').replace('.', '').lstrip('0')) <= 12
    assert {r['mu_k'] for r in _rows(default_sweep / 'sweep.csv')} == \
        {'0.0', '0.16', '0.32', '0.48', '0.64', '0.8'}


def test_rest_protocol_keeps_the_numbers_of_the_earlier_sweep(rest_sweep):
    """
    The rest CSV is run_gait (today's code path) cell for cell, to its 12 digits.

    This holds for the robot of config/snake.yaml (whose I_z is 1 ulp off RobotParams' default).
    """
    config = load_param_file(default_config_path())
    robot, gait = robot_params_from(config), gait_params_from(config)
    rows = _rows(rest_sweep / 'sweep.csv')
    grid = sweep.parse_omega_grid(sweep.DEFAULT_OMEGA_DEG)     # the CSV has 12 digits of ω
    for r in rows[::37]:
        mu_s = float(r['mu_s'])
        omega_deg = grid[np.argmin(np.abs(grid - float(r['omega_deg_s'])))]
        expected = run_gait(robot.replace(mu_s=mu_s, mu_k=mu_s * 0.8), gait,
                            math.radians(omega_deg), 1)
        assert r['v1x_m_s'] == format_float(expected.v1x)
        assert r['slip_percent'] == format_float(expected.slip_percent)
        assert r['com_speed_m_s'] == format_float(expected.com_speed)
    seps = _separations(rest_sweep)
    assert [float(seps[mu]['omega_sep_deg_s']) for mu in (0.2, 0.4, 0.6, 0.8, 1.0)] \
        == [220.0, 320.0, 400.0, 460.0, 520.0]


# ------------------------------------------------------- the paper's findings (rest)


def test_rest_propulsion_follows_celerity_up_to_separation_then_slip_jumps(rest_sweep):
    curves, seps = _curves(rest_sweep), _separations(rest_sweep)
    assert seps[0.0]['omega_sep_deg_s'] == ''          # μ = 0: no plateau, no separation
    for mu in (0.2, 0.4, 0.6, 0.8, 1.0):
        c = curves[mu]
        omega_sep = float(seps[mu]['omega_sep_deg_s'])
        below = c[:, 0] <= omega_sep
        plateau = c[0, 3]
        assert 3.0 < plateau < 4.2
        np.testing.assert_array_less(c[below, 3], plateau + 1.0)
        np.testing.assert_allclose(c[below, 2], c[below, 1] * (1 - plateau / 100), rtol=0.011)
        after = c[np.argmax(c[:, 0] >= omega_sep + 150.0), 3]
        assert after > plateau + 15.0, 'slip must jump within 150°/s of the separation point'


@pytest.mark.parametrize('fixture, low, high', [('rest_sweep', 0.45, 0.6),
                                                ('default_sweep', 0.45, 0.65)])
def test_separation_grows_with_mu(request, fixture, low, high):
    seps = _separations(request.getfixturevalue(fixture))
    mus = np.array([0.2, 0.4, 0.6, 0.8, 1.0])
    omega_sep = np.array([float(seps[mu]['omega_sep_deg_s']) for mu in mus])
    assert np.all(np.diff(omega_sep) > 0)
    slope = np.polyfit(np.log(mus), np.log(omega_sep), 1)[0]
    assert low < slope < high, f'ω_sep ~ μ^{slope:.2f}, expected ~μ^0.5'


def test_slip_tends_to_the_frictionless_value_from_rest(rest_sweep):
    curves = _curves(rest_sweep)
    frictionless = curves[0.0][:, 3]
    assert np.ptp(frictionless) < 0.5 and frictionless[0] > 50.0
    for mu in (0.2, 0.6, 1.0):
        gap = frictionless - curves[mu][:, 3]
        assert gap[-1] < 5.0
        assert gap[-1] < gap[len(gap) // 2] < gap[np.argmax(curves[mu][:, 3] > 10)]


def test_com_speed_rises_linearly_then_falls(rest_sweep):
    curves, seps = _curves(rest_sweep), _separations(rest_sweep)
    for mu in (0.2, 0.4, 0.6, 0.8, 1.0):
        c = curves[mu]
        omega_sep = float(seps[mu]['omega_sep_deg_s'])
        below = c[:, 0] <= omega_sep
        ratio = c[below, 4] / c[below, 0]
        assert np.ptp(ratio) / ratio.mean() < 0.06, 'CoM speed ∝ ω on the plateau'
        peak = int(np.argmax(np.diff(c[:, 4]) < 0))
        assert omega_sep <= c[peak, 0] <= omega_sep + 150.0
        later = c[np.argmax(c[:, 0] >= c[peak, 0] + 250.0), 4]
        assert later < 0.9 * c[peak, 4], 'CoM speed falls after separation'


# ------------------------------------------------------------------ the ramp (default)


def _step_excess(curves):
    """Slip (pp) of the cycle just after the first step of ω, above the steady 3.67 %."""
    excess = {}
    for mu in (0.2, 0.4, 0.6, 0.8, 1.0):
        c = curves[mu]
        excess[mu] = c[1, 3] - 3.67
        assert 3.6 < c[0, 3] < 3.95             # the first cycle from rest
    for mu in (0.4, 0.6, 0.8, 1.0):
        assert excess[mu] * mu == pytest.approx(excess[0.2] * 0.2, rel=0.25)
    return excess


def test_ramp_each_step_of_omega_costs_slip_like_delta_omega_squared_over_mu(
        coarse_ramp_sweep, default_sweep):
    """
    Each step Δω of the ramp costs slip like Δc²/(2 a), a ∝ μ g: constant on a linear grid.

    After each step Δω the robot must speed up by Δc against friction: the distance it
    loses is ~Δc²/(2 a) with a ∝ μ g, a constant excess slip along a linear grid.
    """
    coarse = _step_excess(_curves(coarse_ramp_sweep))      # steps of 50.5°/s: 70.5°/s
    assert coarse[0.2] > 1.0 > coarse[1.0] > 0.2
    # so on that grid at μ_s 0.2 the first step passes the 1 pp rule: ω_sep is the first value
    assert float(_separations(coarse_ramp_sweep)[0.2]['omega_sep_deg_s']) == 20.0
    fine = _step_excess(_curves(default_sweep))            # steps of 20°/s: 40°/s
    for mu in (0.2, 0.4, 0.6, 0.8, 1.0):
        assert coarse[mu] / fine[mu] == pytest.approx((2980 / 59 / 20) ** 2, rel=0.1)
    assert fine[0.2] < 0.3                 # well inside the 1 pp rule at every μ_s
    seps = _separations(default_sweep)
    assert [float(seps[mu]['omega_sep_deg_s']) for mu in (0.2, 0.4, 0.6, 0.8, 1.0)] \
        == [280.0, 440.0, 540.0, 640.0, 720.0]
    assert seps[0.0]['omega_sep_deg_s'] == ''


def test_the_searched_default_sweep_finds_the_full_scan_separation(default_sweep, tmp_path):
    """--find separation: each μ's ramp stops past the threshold; ω_sep is the full scan's."""
    out = _run(tmp_path, '--find', 'separation')
    assert (out / 'separation.csv').read_bytes() == \
        (default_sweep / 'separation.csv').read_bytes()
    full = {(r['mu_s'], r['omega_deg_s']): r for r in _rows(default_sweep / 'sweep.csv')}
    searched = _rows(out / 'sweep.csv')
    assert len(searched) < len(full) / 4
    assert all(full[(r['mu_s'], r['omega_deg_s'])] == r for r in searched)


def test_ramp_slip_depends_on_history_above_separation(default_sweep, rest_sweep):
    """Coming from grip, the ramp keeps far more speed than a start from rest."""
    ramp, rest = _curves(default_sweep), _curves(rest_sweep)
    for mu in (0.4, 0.6, 1.0):
        high = ramp[mu][:, 0] >= 2000
        assert np.all(ramp[mu][high, 3] < 52.0)
        assert np.all(rest[mu][high, 3] > 75.0)


# -------------------------------------------------------------------- steady


def test_steady_separation_grows_like_sqrt_mu(tmp_path):
    """The fitted exponent of ω_sep ∝ μ_s^x on a 10°/s grid is 0.5 ± 0.03."""
    out = _run(tmp_path, '--protocol', 'steady', '--mu-s', '0.2,0.4,0.6,0.8,1.0',
               '--omega-deg', '100:800:71')
    seps = _separations(out)
    mus = np.array([0.2, 0.4, 0.6, 0.8, 1.0])
    omega_sep = np.array([float(seps[mu]['omega_sep_deg_s']) for mu in mus])
    slope = np.polyfit(np.log(mus), np.log(omega_sep), 1)[0]
    assert abs(slope - 0.5) <= 0.03, slope
    rows = _rows(out / 'sweep.csv')
    assert {r['protocol'] for r in rows} == {'steady'}
    below = [r for r in rows if float(r['omega_deg_s']) <= 300]
    assert all(r['converged'] == 'true' and 2 <= int(r['cycles']) <= 6 for r in below)
    # the search finds the same ω_sep from far fewer cells
    searched = _run(tmp_path / 'searched', '--protocol', 'steady', '--mu-s',
                    '0.2,0.4,0.6,0.8,1.0', '--omega-deg', '100:800:71', '--find', 'separation')
    assert (searched / 'separation.csv').read_bytes() == (out / 'separation.csv').read_bytes()
    assert len(_rows(searched / 'sweep.csv')) < len(rows) / 3


def test_steady_cli_flags_cells_that_do_not_converge(tmp_path, capsys):
    _run(tmp_path, '--protocol', 'steady', '--mu-s', '0.6', '--omega-deg', '100,900',
         '--max-cycles', '3')
    rows = {float(r['omega_deg_s']): r for r in _rows(tmp_path / 'sweep.csv')}
    assert rows[900.0]['converged'] == 'false' and rows[900.0]['cycles'] == '3'
    assert rows[100.0]['converged'] == 'true' and int(rows[100.0]['cycles']) <= 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'warning' in err[0] and 'mu_s = 0.6' in err[0] and '900' in err[0]


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize('argv, words', [
    (['--mu-s', '0.2,x'], '--mu-s'),
    (['--mu-s', '-0.2'], '--mu-s = -0.2'),
    (['--mu-s', '0.2,,0.4'], "--mu-s = '0.2,,0.4' is not allowed: it has an empty entry"),
    (['--mu-s', '0.2,'], 'empty entry'),
    (['--mu-s', ''], 'empty'),
    (['--mu-s', '0.2,0.2'], 'values repeat'),
    (['--omega-deg', '300:20:5'], '--omega-deg'),
    (['--omega-deg', '20,10'], 'strictly increasing'),
    (['--omega-deg', '1e-6'], 'every ω must be in [1, 36000] deg/s'),
    (['--omega-deg', '1e-6:1:2'], 'every ω must be in [1, 36000] deg/s'),
    (['--omega-deg', '20:3000:100000000'], 'count <= 10000'),
    (['--mu-k-ratio', '1.5'], '--mu-k-ratio = 1.5'),
    (['--jobs', '0'], '--jobs = 0'),
    (['--protocol', 'fast'], '--protocol'),
    (['--max-cycles', '5'], '--max-cycles = 5 is not allowed with --protocol ramp'),
    (['--protocol', 'rest', '--max-cycles', '5'], 'not allowed with --protocol rest'),
    (['--protocol', 'steady', '--settle-cycles', '2'], 'not allowed with --protocol steady'),
    (['--protocol', 'steady', '--max-cycles', '1'], '--max-cycles = 1'),
    (['--settle-cycles', '-1'], '--settle-cycles = -1'),
    (['--compare', '--protocol', 'rest'], '--compare runs each protocol'),
])
def test_bad_cli_input_exits_with_one_line(capsys, tmp_path, argv, words):
    with pytest.raises(SystemExit) as exit_info:
        sweep.main(argv + ['--out', str(tmp_path / 'o'), '--no-progress'])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'o').exists()


def test_bad_params_file_exits_with_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        sweep.main(['--params', str(tmp_path / 'none.yaml'), '--out', str(tmp_path / 'o')])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert 'cannot be read' in err and len(err.strip().splitlines()) == 1


def test_unordered_comma_grid_is_sorted_for_steady_and_rest(tmp_path):
    _run(tmp_path, '--protocol', 'rest', '--mu-s', '0.6', '--omega-deg', '400,100')
    assert [float(r['omega_deg_s']) for r in _rows(tmp_path / 'sweep.csv')] == [100.0, 400.0]


@pytest.mark.parametrize('protocol', protocols.PROTOCOLS)
def test_comma_grid_and_one_worker_give_the_same_numbers(protocol):
    grid = sweep.parse_omega_grid('100,400,900')
    serial = sweep.run_sweep(RobotParams(), GaitParams(), [0.6, 0.2], 0.8, grid, jobs=1,
                             progress=False, protocol=protocol)
    parallel = sweep.run_sweep(RobotParams(), GaitParams(), [0.6, 0.2], 0.8, grid, jobs=2,
                               progress=False, protocol=protocol)
    assert serial == parallel
    assert [p.omega_deg_s for p in serial] == [100.0, 400.0, 900.0] * 2
    assert {p.protocol for p in serial} == {protocol}


def test_run_sweep_ramp_is_run_ramp_per_mu():
    grid = [100.0, 400.0, 900.0]
    points = sweep.run_sweep(RobotParams(), GaitParams(), [0.6], 0.8, grid, jobs=1,
                             progress=False)
    cells = protocols.run_ramp(RobotParams(mu_s=0.6, mu_k=0.6 * 0.8), GaitParams(), grid)
    assert [p.v1x_m_s for p in points] == [c.v1x_m_s for c in cells]


def test_compare_prints_the_table_and_draws_the_protocols_figure(tmp_path, capsys):
    _run(tmp_path, '--compare', '--mu-s', '0.6,1.0', '--omega-deg', '20:1000:15')
    out = capsys.readouterr().out.splitlines()
    table = [line for line in out if line.startswith('|')]
    assert table[0] == '| μ_s | ω_sep ramp (°/s) | ω_sep steady (°/s) | ω_sep rest (°/s) |'
    assert table[2].startswith('| 0.6 | ') and table[3].startswith('| 1 | ')
    assert table[-1].startswith('| fitted exponent')
    for name in protocols.PROTOCOLS:
        seps = _separations(tmp_path / name)
        cell = table[2].split('|')[2 + protocols.PROTOCOLS.index(name)].strip()
        assert cell == f"{float(seps[0.6]['omega_sep_deg_s']):.0f}"
        assert {r['protocol'] for r in _rows(tmp_path / name / 'sweep.csv')} == {name}
    assert (tmp_path / 'protocols.png').read_bytes()[:4] == b'\x89PNG'
