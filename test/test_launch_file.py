"""
launch/snake.launch.py, without launch_ros (not installable here).

Two checks: the file's syntax tree names the installed executables, the package, the
config file and use_sim_time; and generate_launch_description(), run against stand-ins
for launch/launch_ros that record their arguments, builds the three nodes as intended.
"""

import ast
import pathlib
import sys
import types

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / 'launch' / 'snake.launch.py'
NODES = {'simulator': 'snake_simulator', 'gait': 'snake_gait', 'adaptation': 'snake_adaptation'}


def console_scripts():
    """Return the executable names of setup.py's console_scripts, from its syntax tree."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return {ast.literal_eval(item).split('=')[0].strip() for item in value.elts}
    raise AssertionError('setup.py has no console_scripts')


def keyword(call, name):
    for kw in call.keywords:
        if kw.arg == name:
            return kw.value
    return None


@pytest.fixture(scope='module')
def tree():
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


def node_calls(tree):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == 'Node']


def test_defines_generate_launch_description(tree):
    functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in functions
    imported = {alias.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for alias in n.names if n.module == 'launch_ros.actions'}
    assert 'Node' in imported


def test_names_the_three_installed_executables_of_snake_ros(tree):
    calls = node_calls(tree)
    found = {}
    for call in calls:
        assert ast.literal_eval(keyword(call, 'package')) == 'snake_ros'
        executable = ast.literal_eval(keyword(call, 'executable'))
        found[executable] = ast.literal_eval(keyword(call, 'name'))
    assert found == NODES
    assert set(NODES) <= console_scripts()


def test_config_file_comes_from_the_installed_share_dir(tree):
    joins = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'attr', None) == 'join']
    for join in joins:
        first = join.args[0]
        if (isinstance(first, ast.Call) and getattr(first.func, 'id', None)
                == 'get_package_share_directory'):
            assert ast.literal_eval(first.args[0]) == 'snake_ros'
            assert [ast.literal_eval(a) for a in join.args[1:]] == ['config', 'snake.yaml']
            return
    raise AssertionError('no os.path.join(get_package_share_directory(...), ...) found')


def test_gait_and_adaptation_get_use_sim_time(tree):
    for call in node_calls(tree):
        executable = ast.literal_eval(keyword(call, 'executable'))
        parameters = keyword(call, 'parameters')
        assert isinstance(parameters, ast.List) and parameters.elts, executable
        keys = {ast.literal_eval(k) for element in parameters.elts
                if isinstance(element, ast.Dict) for k in element.keys}
        if executable in ('gait', 'adaptation'):
            assert 'use_sim_time' in keys, executable
        else:
            assert 'publish_clock' in keys


# ------------------------------------------------------------- run with stand-ins


class Recorder:
    """Stand-in for a launch class: keeps its positional and keyword arguments."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs


@pytest.fixture
def stand_ins(monkeypatch, tmp_path):
    share = tmp_path / 'share' / 'snake_ros'
    classes = {}

    def make(module_name, *names):
        module = types.ModuleType(module_name)
        for name in names:
            cls = type(name, (Recorder,), {})
            classes[name] = cls
            setattr(module, name, cls)
        monkeypatch.setitem(sys.modules, module_name, module)
        return module

    launch = make('launch', 'LaunchDescription')
    launch.actions = make('launch.actions', 'DeclareLaunchArgument')
    launch.substitutions = make('launch.substitutions', 'LaunchConfiguration')
    launch_ros = make('launch_ros')
    launch_ros.actions = make('launch_ros.actions', 'Node')
    launch_ros.parameter_descriptions = make('launch_ros.parameter_descriptions',
                                             'ParameterValue')
    packages = types.ModuleType('ament_index_python.packages')

    def get_package_share_directory(name):
        assert name == 'snake_ros'
        return str(share)

    packages.get_package_share_directory = get_package_share_directory
    monkeypatch.setitem(sys.modules, 'ament_index_python.packages', packages)
    return classes, share


def test_generate_launch_description_builds_the_three_nodes(stand_ins):
    classes, share = stand_ins
    namespace = {'__name__': 'snake_launch', '__file__': str(LAUNCH_FILE)}
    exec(compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), 'exec'), namespace)
    description = namespace['generate_launch_description']()
    assert isinstance(description, classes['LaunchDescription'])
    entities = description.args[0]
    arguments = {e.args[0]: e.kwargs for e in entities
                 if isinstance(e, classes['DeclareLaunchArgument'])}
    assert arguments['params_file']['default_value'] == str(share / 'config' / 'snake.yaml')
    assert arguments['use_sim_time']['default_value'] == 'true'
    nodes = [e for e in entities if isinstance(e, classes['Node'])]
    assert {n.kwargs['executable']: n.kwargs['name'] for n in nodes} == NODES
    for node in nodes:
        params_file, overrides = node.kwargs['parameters']
        assert isinstance(params_file, classes['LaunchConfiguration'])
        assert params_file.args == ('params_file',)
        if node.kwargs['executable'] == 'simulator':
            assert overrides == {'publish_clock': True}
        else:
            sim_time = overrides['use_sim_time']
            assert isinstance(sim_time, classes['ParameterValue'])
            assert sim_time.args[0].args == ('use_sim_time',)
            assert sim_time.kwargs == {'value_type': bool}
