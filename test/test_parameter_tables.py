"""
The nodes' parameter tables: docs, config, descriptors, reasons, parameter files, μ.

One table per node (snake_ros.nodes.parameters) gives the descriptors, the checks and
the docs; these tests hold each of them to the table, and the tools' reading of
parameter files (a misspelt key or section is one line and exit code 2).
"""

import math
import pathlib
import re

import pytest
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.params import FrictionZones, RobotParams
from snake_ros.nodes import parameters
from snake_ros.nodes.adaptation_node import AdaptationNode
from snake_ros.nodes.gait_node import GaitNode
from snake_ros.nodes.parameters import (ADAPTATION, GAIT, load_param_file, SIMULATOR,
                                        TABLES)
from snake_ros.nodes.simulator_node import SimulatorNode
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config' / 'snake.yaml'
NODES = {'snake_simulator': SimulatorNode, 'snake_gait': GaitNode,
         'snake_adaptation': AdaptationNode}
# Values of config/snake.yaml that differ from the tables' defaults on purpose.
OVERRIDES = {('snake_adaptation', 'strategy'): 'ground_adaptive'}
MU_RANGE = 'must be in [0, 10]'


def _config_sections():
    document = yaml.safe_load(CONFIG.read_text(encoding='utf-8'))
    common = parameters._flatten(document['/**']['ros__parameters'])
    for section in NODES:
        values = parameters._flatten(document[section]['ros__parameters'])
        # The `/**` section goes to every node; the geometry is a row of the two that use it.
        shared = {k: v for k, v in common.items() if TABLES[section].row(k) is not None}
        yield section, {**shared, **values}


# ----------------------------------------------------------------- docs and config


def test_docs_hold_the_generated_tables():
    text = (ROOT / 'docs' / 'ros.md').read_text(encoding='utf-8')
    assert '## Parameters' in text
    begin = text.index(parameters.DOCS_BEGIN) + len(parameters.DOCS_BEGIN)
    end = text.index(parameters.DOCS_END)
    assert text[begin:end].strip() == parameters.markdown().strip(), (
        'docs/ros.md: the parameter tables differ from the tables; paste the output of '
        'python -m snake_ros.nodes.parameters --markdown between the markers')


def test_the_generator_prints_one_table_per_node_with_every_row(capsys):
    assert parameters.main(['--markdown']) == 0
    out = capsys.readouterr().out
    for table in TABLES.values():
        assert f'### {table.node}' in out
        for row in table.rows:
            assert re.search(rf'^\| `{re.escape(row.name)}` \| {re.escape(row.kind)} \|', out,
                             re.MULTILINE), row.name


@pytest.mark.parametrize('section, values', list(_config_sections()), ids=lambda v: str(v)[:20])
def test_config_keys_and_values_pass_the_table(section, values):
    table = TABLES[section]
    assert table.reason(values) is None
    for key, value in values.items():
        if key in parameters.BUILT_IN:
            continue
        row = table.row(key)
        assert row is not None, f'{section}: config key {key} is not in the table'
        assert row.reason(value) is None, (section, key, value)
        # The config repeats the table's default unless it changes it on purpose.
        expected = OVERRIDES.get((section, key), row.default)
        normal = tuple(value) if isinstance(value, list) else value
        assert normal == pytest.approx(expected), (section, key, value, row.default)
    assert parameters.section_values(section, values, 'config') == values


def test_config_loads_through_the_tools_reader():
    values = load_param_file(str(CONFIG))
    assert values['strategy'] == 'ground_adaptive'
    assert values['num_modules'] == SIMULATOR.row('num_modules').default


@pytest.mark.parametrize('section, values', list(_config_sections()), ids=lambda v: str(v)[:20])
def test_nodes_start_with_the_config_values(make_node, section, values):
    overrides = {key: value for key, value in values.items()
                 if not (isinstance(value, list) and not value)}
    node = make_node(NODES[section], stop_timer=False, **overrides)
    for key, value in overrides.items():
        assert node.get_parameter(key).value == pytest.approx(value), (section, key)


# ----------------------------------------------------------------- descriptors


@pytest.mark.parametrize('section', list(NODES))
def test_each_node_declares_its_table(make_node, section):
    node = make_node(NODES[section], stop_timer=False)
    table = TABLES[section]
    for row in table.rows:
        assert node.has_parameter(row.name), row.name
        descriptor = node.describe_parameter(row.name)
        assert descriptor.read_only == (not row.live), row.name
        assert row.description in descriptor.description, row.name
        if row.unit:
            assert descriptor.description.endswith(f'[{row.unit}]'), row.name
        if row.kind == 'double' and row.low is not None:
            (bounds,) = descriptor.floating_point_range
            assert bounds.to_value >= min(row.high, node.get_parameter(row.name).value)
            assert bounds.from_value <= node.get_parameter(row.name).value
            assert row.allowed() in descriptor.additional_constraints
        if row.kind == 'integer' and row.low is not None:
            (bounds,) = descriptor.integer_range
            assert (bounds.from_value, bounds.to_value) == (row.low, row.high), row.name
        value = node.get_parameter(row.name).value
        if row.kind != 'double[]' and row.name != 'module_inertia':
            expected = list(row.default) if row.kind == 'string[]' else row.default
            assert value == expected or (value is None and not row.default), row.name


def test_ranges_shared_by_two_nodes_are_one_row():
    for name in ('num_modules', 'module_length'):
        assert SIMULATOR.row(name) is GAIT.row(name)
    assert SIMULATOR.row('num_modules').high == 200
    # The gait and the adaptation bound omega alike.
    for name in ('omega_min', 'omega_max'):
        assert (GAIT.row(name).low, GAIT.row(name).high) == \
            (ADAPTATION.row(name).low, ADAPTATION.row(name).high)


def test_dt_has_one_range_in_the_node_and_the_model(make_node):
    row = SIMULATOR.row('dt')
    assert row.high == 0.01
    with pytest.raises(ValueError, match=re.escape('dt = 0.02 is not allowed: must be in '
                                                   '[1e-06, 0.01] (s)')):
        SnakeSimulation(RobotParams(), dt=0.02)
    assert SnakeSimulation(RobotParams(), dt=0.01).dt == 0.01
    assert row.reason(0.02) == 'dt = 0.02 is not allowed: must be in [1e-06, 0.01] (s)'
    with pytest.raises(Exception, match='dt'):
        make_node(SimulatorNode, dt=0.02)


def test_every_live_double_has_a_finite_range():
    for table in (SIMULATOR, GAIT, ADAPTATION):
        for row in table.rows:
            if row.live and row.kind == 'double':
                assert row.low is not None and math.isfinite(row.low) and \
                    math.isfinite(row.high), (table.node, row.name)


# ----------------------------------------------------------------- reasons


@pytest.mark.parametrize('table, changes, reason', [
    (GAIT, {'omega_min': 0.0},
     'omega_min = 0.0 is not allowed: must be in [0.01, 1000] (rad/s)'),
    (GAIT, {'horizon': 0.1}, 'horizon = 0.1 is not allowed: must be in (0.1, inf) '
     '(s, above publish_period)'),
    (GAIT, {'omega': 60.0}, 'omega = 60.0 is not allowed: must be in [0.01, 52.3599] '
     '(rad/s, from omega_min to omega_max)'),
    (GAIT, {'direction': 0}, 'direction = 0 is not allowed: must be one of -1, 1'),
    (ADAPTATION, {'omega_start': 0.1}, 'omega_start = 0.1 is not allowed: must be in '
     '[0.349066, 52.3599] (rad/s, from omega_min to omega_max)'),
    (ADAPTATION, {'gait_timeout': math.nan}, 'gait_timeout = nan is not allowed: must be a '
     'finite number in (0, 60] (s)'),
    (ADAPTATION, {'strategy': 'fast'}, "strategy = 'fast' is not allowed: must be one of "),
    (SIMULATOR, {'real_time_factor': 1e-300}, 'real_time_factor = 1e-300 is not allowed: '
     'must be 0 or [0.001, 1000]'),
    (SIMULATOR, {'mu_s': 20.0}, f'mu_s = 20.0 is not allowed: {MU_RANGE}'),
    (SIMULATOR, {'num_modules': 2.5}, 'num_modules = 2.5 is not allowed: must be an integer '
     'in [2, 200]'),
    (SIMULATOR, {'publish_clock': 1}, 'publish_clock = 1 is not allowed: must be true or '
     'false'),
])
def test_reasons_name_parameter_value_and_what_is_allowed(table, changes, reason):
    assert table.reason(changes).startswith(reason)


def test_real_time_factor_zero_and_the_range_are_allowed():
    row = SIMULATOR.row('real_time_factor')
    for value in (0.0, -0.0, 1e-3, 1.0, 1000.0):
        assert row.reason(value) is None, value
    for value in (5e-324, 1e-300, 9.99e-4, 1000.5, -1.0, math.inf, math.nan):
        assert row.reason(value) is not None, value


# ----------------------------------------------------------------- parameter files


def _write(tmp_path, text, name='p.yaml'):
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


@pytest.mark.parametrize('text, words', [
    ('snake_gait:\n  ros__parameters:\n    winding_angl: 0.2\n',
     "snake_gait: 'winding_angl' is not a parameter of snake_gait; did you mean "
     "'winding_angle'?"),
    ('snake_giat:\n  ros__parameters:\n    winding_angle: 0.2\n',
     "section 'snake_giat' is not a node of snake_ros; did you mean 'snake_gait'?"),
    ('/snake_simulatr:\n  ros__parameters:\n    mu_s: 0.2\n',
     "section '/snake_simulatr' is not a node of snake_ros; did you mean 'snake_simulator'?"),
    ('/**:\n  ros__parameters:\n    num_module: 8\n',
     "/**: 'num_module' is not a parameter of any node; did you mean 'num_modules'?"),
    ('snake_gait:\n  ros_parameters:\n    omega: 1.0\n',
     "'ros_parameters' is not allowed, did you mean 'ros__parameters'?"),
    ('snake_simulator:\n  ros__parameters:\n    friction_zones:\n      x_bound: [1.0]\n',
     "'friction_zones.x_bound' is not a parameter of snake_simulator; did you mean "
     "'friction_zones.x_bounds'?"),
    ('snake_simulator:\n  ros__parameters:\n    mu_s: 20.0\n',
     f'snake_simulator: mu_s = 20.0 is not allowed: {MU_RANGE}'),
    ('snake_gait:\n  ros__parameters:\n    omega: 1.0\n    omega_min: 2.0\n', None),
])
def test_param_files_are_checked_against_the_tables(tmp_path, text, words):
    path = _write(tmp_path, text)
    if words is None:       # the tables' cross-checks are the node's business
        assert load_param_file(path)['omega'] == 1.0
        return
    with pytest.raises(ValueError) as error:
        load_param_file(path)
    message = str(error.value)
    assert '\n' not in message
    assert message.startswith(f'params file {path!r}: '), message
    assert words in message, message


def test_an_empty_param_file_warns_and_gives_the_defaults(tmp_path, capsys):
    assert load_param_file(_write(tmp_path, '')) == {}
    assert 'is empty: the defaults apply' in capsys.readouterr().err


def test_an_inline_mapping_is_read_as_parameters():
    assert load_param_file({'mu_s': 0.3, 'num_modules': 8}) == {'mu_s': 0.3, 'num_modules': 8}
    nested = {'snake_gait': {'ros__parameters': {'omega': 1.0}}}
    assert load_param_file(nested) == {'omega': 1.0}
    with pytest.raises(ValueError, match="'mu_ss' is not a parameter of any node; did you "
                                         "mean 'mu_s'"):
        load_param_file({'mu_ss': 0.3})


MISSPELT = 'snake_gait:\n  ros__parameters:\n    winding_angl: 0.2\n'


def _tool_refuses(main, argv, out, capsys):
    with pytest.raises(SystemExit) as error:
        main(argv)
    assert error.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if 'usage' not in line]
    message = lines[-1]
    assert "'winding_angl' is not a parameter of snake_gait; did you mean 'winding_angle'?" \
        in message, lines
    assert not out.exists()             # before any work
    return lines


def test_sweep_refuses_a_misspelt_key(tmp_path, capsys):
    from snake_ros.tools import sweep
    out = tmp_path / 'o'
    _tool_refuses(sweep.main, ['--mu-s', '0.6', '--omega-deg', '20:1000:50', '--params',
                               _write(tmp_path, MISSPELT), '--out', str(out)], out, capsys)


def test_study_refuses_a_misspelt_key_in_params_and_in_the_study_file(tmp_path, capsys):
    from snake_ros.tools import study
    out = tmp_path / 'o'
    path = _write(tmp_path, MISSPELT)
    _tool_refuses(study.main, ['--params', path, '--out', str(out)], out, capsys)
    spec = _write(tmp_path, 'params: g.yaml\n', 'study.yaml')
    _write(tmp_path, MISSPELT, 'g.yaml')
    _tool_refuses(study.main, ['--study', spec, '--out', str(out)], out, capsys)
    spec = _write(tmp_path, 'params: {mu_ss: 0.3}\n', 'inline.yaml')
    with pytest.raises(SystemExit) as error:
        study.main(['--study', spec, '--out', str(out)])
    assert error.value.code == 2
    assert "did you mean 'mu_s'?" in capsys.readouterr().err
    assert not out.exists()


def test_study_takes_an_inline_params_mapping(tmp_path):
    from snake_ros.tools import study
    spec = _write(tmp_path, 'params: {module_mass: 0.4}\n', 'inline.yaml')
    settings = study.load_study_file(spec)
    assert load_param_file(settings['params']) == {'module_mass': 0.4}


def test_adapt_refuses_a_misspelt_key(tmp_path, capsys):
    from snake_ros.tools import adapt
    out = tmp_path / 'o'
    _tool_refuses(adapt.main, ['--scenario', 'constant', '--params',
                               _write(tmp_path, MISSPELT), '--out', str(out)], out, capsys)


# ----------------------------------------------------------------- one μ check


def test_mu_is_checked_in_0_10_everywhere(tmp_path, capsys):
    from snake_ros.tools import adapt, study, sweep
    from snake_ros.tools.scenario import load_scenario
    with pytest.raises(ValueError, match=re.escape(f'mu_s = 20 is not allowed: {MU_RANGE}')):
        RobotParams(mu_s=20)
    with pytest.raises(ValueError, match=re.escape(MU_RANGE)):
        FrictionZones((1.0,), (0.5, 20.0), (0.4, 0.4))
    with pytest.raises(ValueError, match=re.escape(f'--mu-s = 20.0 is not allowed: {MU_RANGE}')):
        load_scenario('constant', mu_s=20.0)
    assert SIMULATOR.row('mu_s').high == 10.0
    runs = [
        (adapt.main, ['--scenario', 'constant', '--mu-s', '20']),
        (sweep.main, ['--mu-s', '0.6,20', '--omega-deg', '20:1000:50']),
        (study.main, ['--grid', 'mu_s=0.6,20']),
    ]
    for main, argv in runs:
        out = tmp_path / 'o'
        with pytest.raises(SystemExit) as error:
            main(argv + ['--out', str(out)])
        assert error.value.code == 2, argv
        err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert MU_RANGE in err[-1] and 'Traceback' not in '\n'.join(err), (argv, err)
        assert not out.exists()


# ----------------------------------------------------------------- change log


def test_an_accepted_change_is_logged_once_at_info(make_node, capfd):
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64
    node = make_node(SimulatorNode)
    capfd.readouterr()
    assert node.set_parameters([Parameter('mu_k', value=0.3)])[0].successful
    assert not node.set_parameters([Parameter('mu_k', value=30.0)])[0].successful
    err = capfd.readouterr().err
    assert err.count('parameter mu_k') == 1, err
    assert re.search(r'\[INFO\].*\[snake_simulator\]: parameter mu_k = 0\.3$', err, re.M), err
    gait = make_node(GaitNode)
    capfd.readouterr()
    gait._on_omega_cmd(Float64(data=1.0))          # a command, not a parameter change
    assert gait.get_parameter('omega').value == 1.0
    assert gait.set_parameters([Parameter('omega_ramp_time', value=0.5)])[0].successful
    err = capfd.readouterr().err
    assert 'parameter omega ' not in err, err
    assert err.count('parameter omega_ramp_time = 0.5 s') == 1, err
