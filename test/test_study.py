"""
The ``study`` tool on the embedded process pool: grid, validation, outputs, resume.

No ROS, no Dask; the Dask modes are in test_study_dask.py.
"""

import csv
import math
import os
import signal
import subprocess
import sys
import time

import pytest
from snake_ros.model import protocols
from snake_ros.model.params import gait_params_from, GaitParams, robot_params_from, RobotParams
from snake_ros.nodes.parameters import default_config_path, load_param_file
from snake_ros.tools import study
from snake_ros.tools.study_grid import Axis, parse_spec, StudyGrid

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The study's base robot and gait: the package's config/snake.yaml, as the CLI reads it.
BASE_ROBOT = robot_params_from(load_param_file(default_config_path()))
BASE_GAIT = gait_params_from(load_param_file(default_config_path()))
TINY = ['--grid', 'mu_s=0.3,0.6', '--grid', 'winding_angle_deg=20,40',
        '--grid', 'omega_deg=100:1300:4', '--protocol', 'rest', '--no-progress']


def _rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def _run(args, capsys=None):
    code = study.main(args)
    return code, (capsys.readouterr() if capsys else None)


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp('tiny')
    assert study.main(TINY + ['--out', str(out), '--jobs', '2']) == 0
    return out


# ------------------------------------------------------------------ grid and validation


def test_specs_are_inclusive_ranges_or_lists_without_float_noise():
    assert parse_spec('mu_s', '0.1:0.3:3') == (0.1, 0.2, 0.3)
    assert parse_spec('mu_s', '0.1:1.0:10')[2] == 0.3          # linspace gives 0.30000000000000004
    assert parse_spec('num_modules', '4:12:5') == (4, 6, 8, 10, 12)
    assert parse_spec('wave_number', [1, 2]) == (1.0, 2.0)
    assert parse_spec('omega_deg', '50') == (50.0,)


@pytest.mark.parametrize('grid, words', [
    (['mu_s=-0.5,0.5'], ['--grid mu_s', '-0.5', '[0, 10]']),
    (['mu_k_ratio=0.5,1.5'], ['mu_k_ratio', '1.5', '[0, 1]']),
    (['winding_angle_deg=30,95'], ['winding_angle_deg', '95', '(0, 90]']),
    (['omega_deg=0.5,100'], ['omega_deg', '0.5', '[1, 36000]']),
    (['omega_deg=300,100'], ['omega_deg', 'strictly increasing']),
    (['num_modules=4,6.5'], ['num_modules', 'whole numbers']),
    (['module_mass=0,1'], ['module_mass', '0.0', '(0, inf)']),
    (['mu_k=0.4'], ['mu_k', 'mu_k_ratio']),
    (['speed=1'], ['speed', 'not a study parameter']),
    (['mu_s=1:0:3'], ['mu_s', 'stop > start']),
    (['mu_s=0.2,0.2'], ['mu_s', 'distinct']),
    (['module_length=0.1', 'contact_offset=0.05,0.2'], ['contact_offset', '0.2', '[0, 0.1]']),
])
def test_a_bad_grid_value_is_one_line_naming_it_before_any_work(tmp_path, capsys, grid, words):
    args = [a for g in grid for a in ('--grid', g)]
    with pytest.raises(SystemExit) as error:
        study.main(args + ['--out', str(tmp_path / 'out'), '--no-progress'])
    assert error.value.code == 2
    message = capsys.readouterr().err.strip().splitlines()[-1]
    for word in words:
        assert word in message, message
    assert not (tmp_path / 'out' / 'journal.csv').exists()   # refused before any cell ran


def test_protocol_options_are_checked_too(tmp_path, capsys):
    with pytest.raises(SystemExit):
        study.main(['--protocol', 'steady', '--settle-cycles', '2', '--out', str(tmp_path)])
    assert '--settle-cycles' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        study.main(['--protocol', 'fast', '--out', str(tmp_path)])
    assert 'ramp, steady, rest' in capsys.readouterr().err


def test_a_longer_module_keeps_its_shape_unless_told_otherwise():
    robot, gait = RobotParams(), GaitParams()
    grid = StudyGrid([Axis('module_length', (0.1, 0.2)), Axis('module_mass', (0.5, 1.0)),
                      Axis('omega_deg', (100.0, 200.0))], robot, gait)
    long_heavy = grid.groups[3].robot
    assert long_heavy.module_length == 0.2 and long_heavy.module_mass == 1.0
    assert long_heavy.contact_offset == pytest.approx(0.1)
    assert long_heavy.module_inertia == pytest.approx(1.0 * 0.2 ** 2 / 3)
    assert [g.index for g in grid.groups] == [0, 1, 2, 3]
    assert list(grid.group_cells(1)) == [2, 3]


# -------------------------------------------------------------------------- outputs


def test_study_csv_has_the_grid_then_the_sweep_measures_of_the_protocol(tiny):
    header = (tiny / 'study.csv').read_text().splitlines()[0]
    assert header == ('mu_s,winding_angle_deg,omega_deg,mu_k,omega_deg_s,omega_rad_s,'
                      'celerity_m_s,v1x_m_s,slip_percent,com_speed_m_s,protocol,cycles,converged')
    rows = _rows(tiny / 'study.csv')
    assert len(rows) == 2 * 2 * 4
    # Grid order: ω fastest, then the axes in the order given.
    assert [(r['mu_s'], r['winding_angle_deg'], r['omega_deg']) for r in rows[:5]] == [
        ('0.3', '20.0', '100.0'), ('0.3', '20.0', '500.0'), ('0.3', '20.0', '900.0'),
        ('0.3', '20.0', '1300.0'), ('0.3', '40.0', '100.0')]
    # Each cell is what the protocol gives for that robot and gait, to the last bit.
    for r in rows[::5]:
        mu_s, alpha = float(r['mu_s']), float(r['winding_angle_deg'])
        robot = BASE_ROBOT.replace(mu_s=mu_s, mu_k=float(r['mu_k']))
        gait = BASE_GAIT.replace(winding_angle=math.radians(alpha))
        cell = protocols.run_cell(robot, gait, 'rest', float(r['omega_deg']))
        assert float(r['slip_percent']) == cell.slip_percent
        assert float(r['com_speed_m_s']) == cell.com_speed_m_s
        assert float(r['mu_k']) == pytest.approx(0.8 * mu_s, abs=1e-15)
        assert r['protocol'] == 'rest' and r['cycles'] == '2' and r['converged'] == 'true'


def test_separation_and_best_follow_from_the_cells(tiny):
    rows = _rows(tiny / 'study.csv')
    seps = _rows(tiny / 'separation.csv')
    assert list(seps[0]) == ['mu_s', 'winding_angle_deg', 'mu_k', 'omega_sep_deg_s',
                             'celerity_sep_m_s', 'v1x_sep_m_s', 'com_speed_sep_m_s',
                             'protocol', 'unconverged_cells', 'unconverged_to_sep']
    assert len(seps) == 4
    from snake_ros.model.measures import find_separation
    for sep in seps:
        cells = [r for r in rows if (r['mu_s'], r['winding_angle_deg']) ==
                 (sep['mu_s'], sep['winding_angle_deg'])]
        index = find_separation([float(r['omega_deg']) for r in cells],
                                [float(r['slip_percent']) for r in cells])
        assert index is not None
        assert float(sep['omega_sep_deg_s']) == float(cells[index]['omega_deg'])
        assert float(sep['com_speed_sep_m_s']) == pytest.approx(
            float(cells[index]['com_speed_m_s']), rel=1e-11)
    best = _rows(tiny / 'best.csv')
    assert [b['mu_s'] for b in best] == ['0.3', '0.6']
    for b in best:
        mine = [s for s in seps if s['mu_s'] == b['mu_s']]
        top = max(mine, key=lambda s: float(s['com_speed_sep_m_s']))
        assert b['winding_angle_deg'] == top['winding_angle_deg']
        assert b['com_speed_sep_m_s'] == top['com_speed_sep_m_s']
        assert b['groups'] == '2' and b['groups_with_separation'] == '2'


def test_the_progress_bar_counts_cells_with_an_eta(tmp_path, capsys):
    args = [a for a in TINY if a != '--no-progress']
    assert study.main(args + ['--out', str(tmp_path), '--jobs', '2']) == 0
    err = capsys.readouterr().err
    assert 'study:' in err and '16/16' in err and 'cell/s' in err
    assert '<' in err                      # tqdm's [elapsed<remaining] ETA field


def test_results_do_not_depend_on_the_number_of_workers(tiny, tmp_path):
    for name, extra in (('one', ['--jobs', '1']), ('batched', ['--jobs', '2', '--batch', '5'])):
        assert study.main(TINY + ['--out', str(tmp_path / name)] + extra) == 0
        for csv_name in ('study.csv', 'separation.csv', 'best.csv'):
            assert (tmp_path / name / csv_name).read_bytes() == \
                (tiny / csv_name).read_bytes(), (name, csv_name)


def test_the_ramp_protocol_runs_one_task_per_group(tmp_path, capsys):
    out = tmp_path / 'ramp'
    assert study.main(['--grid', 'mu_s=0.4,0.8', '--grid', 'omega_deg=100:700:4',
                       '--protocol', 'ramp', '--out', str(out), '--no-progress',
                       '--jobs', '2']) == 0
    assert '8 cells in 2 tasks (ramp protocol)' in capsys.readouterr().out
    rows = _rows(out / 'study.csv')
    ramp = protocols.run_ramp(BASE_ROBOT.replace(mu_s=0.8, mu_k=0.64), BASE_GAIT,
                              [100.0, 300.0, 500.0, 700.0])
    assert [float(r['v1x_m_s']) for r in rows[4:]] == [c.v1x_m_s for c in ramp]


def test_module_mass_alone_changes_nothing(tmp_path):
    """Friction (μ m g) and inertia both scale with m, so the motion does not depend on it."""
    assert study.main(['--grid', 'module_mass=0.3,0.5,2.0', '--grid', 'omega_deg=100,600,1500',
                       '--protocol', 'rest', '--out', str(tmp_path), '--no-progress']) == 0
    rows = _rows(tmp_path / 'study.csv')
    for k in range(3):
        light, default, heavy = rows[k], rows[3 + k], rows[6 + k]
        for column in ('v1x_m_s', 'slip_percent', 'com_speed_m_s'):
            assert float(light[column]) == pytest.approx(float(default[column]), rel=1e-9)
            assert float(heavy[column]) == pytest.approx(float(default[column]), rel=1e-9)


def test_a_study_file_holds_the_same_settings(tmp_path, tiny):
    spec = tmp_path / 'tiny.yaml'
    spec.write_text('protocol: rest\ngrid:\n  mu_s: [0.3, 0.6]\n  winding_angle_deg: 20,40\n'
                    '  omega_deg: 100:1300:4\n')
    assert study.main(['--study', str(spec), '--out', str(tmp_path / 'o'), '--no-progress']) == 0
    assert (tmp_path / 'o' / 'study.csv').read_bytes() == (tiny / 'study.csv').read_bytes()
    spec.write_text('grid: {mu_s: 0.3}\nspeed: 3\n')
    with pytest.raises(SystemExit):
        study.main(['--study', str(spec), '--out', str(tmp_path / 'p')])


# --------------------------------------------------------------------------- resume


def test_resume_runs_only_the_missing_cells_and_ends_as_an_uninterrupted_run(tiny, tmp_path,
                                                                             capsys):
    out = tmp_path / 'cut'
    assert study.main(TINY + ['--out', str(out), '--jobs', '2']) == 0
    capsys.readouterr()
    journal = (out / 'journal.csv').read_text().splitlines(keepends=True)
    # Keep 6 whole rows and a row torn mid-write, as a kill during a write leaves it.
    (out / 'journal.csv').write_text(''.join(journal[:7]) + journal[7][:25])
    for name in ('study.csv', 'separation.csv', 'best.csv'):
        (out / name).unlink()
    with pytest.raises(SystemExit):          # a study is there: refuse to start over it
        study.main(TINY + ['--out', str(out)])
    assert '--resume' in capsys.readouterr().err
    assert study.main(TINY + ['--out', str(out), '--resume', '--jobs', '2']) == 0
    text = capsys.readouterr().out
    assert 'resuming, 6 of 16 cells already done' in text
    assert '10 cells in 10 tasks' in text
    for name in ('study.csv', 'separation.csv', 'best.csv'):
        assert (out / name).read_bytes() == (tiny / name).read_bytes(), name
    # A different study in the same directory is refused, naming what differs.
    with pytest.raises(SystemExit):
        study.main(TINY[:-3] + ['--protocol', 'steady', '--out', str(out), '--resume'])
    assert 'protocol' in capsys.readouterr().err


def test_sigterm_stops_cleanly_and_resume_finishes(tmp_path, tiny):
    """A real process: SIGTERM mid-study -> one line, exit 143, nothing lost."""
    out = tmp_path / 'term'
    slow = ['--grid', 'mu_s=0.3,0.6', '--grid', 'omega_deg=20:40:12', '--protocol', 'rest',
            '--settle-cycles', '6', '--no-progress', '--jobs', '2']
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
    process = subprocess.Popen([sys.executable, '-m', 'snake_ros.tools.study', *slow, '--out',
                                str(out)], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and process.poll() is None:
            journal = out / 'journal.csv'
            if journal.exists() and len(journal.read_text().splitlines()) >= 4:
                break
            time.sleep(0.02)
        assert process.poll() is None, 'the study ended before it could be stopped'
        process.send_signal(signal.SIGTERM)
        stdout, stderr = process.communicate(timeout=60.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10.0)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    lines = [line for line in stdout.splitlines() if 'stopped by' in line]
    assert len(lines) == 1 and 'stopped by SIGTERM' in lines[0] and 'of 24 cells done' in lines[0]
    done = int(lines[0].split('stopped by SIGTERM: ')[1].split(' of')[0])
    assert 3 <= done < 24
    assert len((out / 'journal.csv').read_text().splitlines()) == done + 1
    assert not (out / 'study.csv').exists()
    assert study.main(slow + ['--out', str(out), '--resume']) == 0
    reference = tmp_path / 'whole'
    assert study.main(slow + ['--out', str(reference)]) == 0
    assert (out / 'study.csv').read_bytes() == (reference / 'study.csv').read_bytes()


@pytest.mark.ros
def test_installed_executables_show_the_contract_options(snake_executable):
    for name in ('study', 'snake-study'):
        result = subprocess.run([str(snake_executable(name)), '--help'], capture_output=True,
                                text=True, timeout=120.0)
        assert result.returncode == 0, result.stderr
        for option in ('--grid', '--protocol', '--out', '--scheduler', '--local-cluster',
                       '--resume', '--no-progress', '--study'):
            assert option in result.stdout


# ------------------------------------------------- what a user meets on the command line


def test_a_repeated_grid_axis_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        study.main(['--grid', 'mu_s=0.2', '--grid', 'mu_s=0.4', '--out', str(tmp_path / 'o')])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--grid mu_s is given twice' in err[0] and 'mu_s=0.2,0.4' in err[0]
    assert not (tmp_path / 'o').exists()


@pytest.mark.parametrize('argv, words', [
    (['--grid', 'mu_s=x'], '--grid mu_s'),
    (['--bogus'], 'unrecognized arguments: --bogus'),
    (['--protocol', 'fast'], '--protocol'),
    (['--resolution', '5'], 'not allowed without --find'),
])
def test_errors_are_one_line_under_the_tool_name(tmp_path, capsys, argv, words):
    with pytest.raises(SystemExit) as exit_info:
        study.main(argv + ['--out', str(tmp_path / 'o')])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert err[0].startswith(('snake-study: error:', 'study: error:'))


def test_the_cost_is_said_before_the_start_and_dry_run_only_says_it(tmp_path, capsys):
    out = tmp_path / 'o'
    assert study.main(TINY + ['--out', str(out), '--dry-run']) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('study: 16 cells (rest protocol): about ')
    assert 'measured here on' in lines[0] and 'journal about' in lines[0]
    assert not out.exists()


def test_more_than_1e5_cells_asks_for_yes(tmp_path, capsys):
    big = ['--grid', 'mu_s=0.1:1.0:100', '--grid', 'omega_deg=20:5000:1001',
           '--protocol', 'rest', '--no-progress']
    with pytest.raises(SystemExit) as exit_info:
        study.main(big + ['--out', str(tmp_path / 'o')])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out.startswith('study: 100,100 cells')
    assert '--yes' in captured.err and len(captured.err.strip().splitlines()) == 1
    assert not (tmp_path / 'o' / 'journal.csv').exists()


def test_a_ramp_grid_too_coarse_to_resolve_separation_warns(tmp_path, capsys):
    argv = ['--grid', 'mu_s=0.2,1.0', '--grid', 'omega_deg=20:3000:60', '--no-progress',
            '--jobs', '1']
    assert study.main(argv + ['--out', str(tmp_path / 'o')]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'warning: 1 of 2 groups separate at the first omega' in err[0]
    assert (tmp_path / 'o' / 'separation.png').read_bytes()[:4] == b'\x89PNG'
