"""The colcon install layout that ``ros2 run snake_ros <exe>`` and the launch file rely on."""

import importlib
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ElementTree

from conftest import EXECUTABLES, PACKAGE, REPO_ROOT
import pytest
import yaml

# executable -> 'module:function' it must run (setup.py EXECUTABLES).
ENTRY_POINTS = {
    'simulator': 'snake_ros.nodes.simulator_node:main',
    'gait': 'snake_ros.nodes.gait_node:main',
    'adaptation': 'snake_ros.nodes.adaptation_node:main',
    'bringup': 'snake_ros.nodes.bringup:main',
    'sweep': 'snake_ros.tools.sweep:main',
    'snake-sweep': 'snake_ros.tools.sweep:main',
    'adapt': 'snake_ros.tools.adapt:main',
    'snake-adapt': 'snake_ros.tools.adapt:main',
    'recorder': 'snake_ros.nodes.recorder_node:main',
    'snake-urdf': 'snake_ros.model.urdf:main',
    'study': 'snake_ros.tools.study:main',
    'snake-study': 'snake_ros.tools.study:main',
}

# the sweep's CLI (README) options of the sweep, and the adaptive gait's of the adaptation run.
SWEEP_OPTIONS = ('--mu-s', '--mu-k-ratio', '--omega-deg', '--settle-cycles', '--out',
                 '--params', '--jobs')
ADAPT_OPTIONS = ('--scenario', '--mu-s', '--engine', '--out')

HELP_TIMEOUT = 120.0  # s; the first import may compile numba kernels on 2 shared cores


def test_ament_index_finds_this_checkouts_install(install_prefix, share_dir):
    from ament_index_python.packages import get_packages_with_prefixes, get_resource

    assert get_packages_with_prefixes()[PACKAGE] == str(install_prefix)
    assert share_dir == install_prefix / 'share' / PACKAGE
    assert share_dir.is_dir()
    content, resource_prefix = get_resource('packages', PACKAGE)
    assert pathlib.Path(resource_prefix) == install_prefix
    # The tests must exercise what this checkout built, not some other workspace's install.
    assert install_prefix.resolve() == (REPO_ROOT / 'install' / PACKAGE).resolve(), (
        f'AMENT_PREFIX_PATH leads to {install_prefix}, not to this checkout; '
        'source install/local_setup.bash of this checkout (scripts/test.sh does)')


def test_console_scripts_go_to_lib_not_bin(install_prefix):
    for name in EXECUTABLES:
        assert not (install_prefix / 'bin' / name).exists(), (
            f'{name} was installed to bin/; setup.cfg must route scripts to lib/{PACKAGE}')


@pytest.mark.parametrize('name', EXECUTABLES)
def test_executable_is_installed_in_lib(install_prefix, name):
    path = install_prefix / 'lib' / PACKAGE / name
    assert path.is_file(), f'{path} missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    # The wrapper setup.py wrote starts the right function.
    module, function = ENTRY_POINTS[name].split(':')
    text = path.read_text(encoding='utf-8')
    assert f'from {module} import {function} as main' in text, text


@pytest.mark.parametrize('name', EXECUTABLES)
def test_entry_point_target_exists(name):
    module_name, function_name = ENTRY_POINTS[name].split(':')
    module = importlib.import_module(module_name)
    assert callable(getattr(module, function_name, None)), (
        f'{ENTRY_POINTS[name]} (executable {name}) is not a function')


def test_executables_are_written_as_listed():
    import ast
    tree = ast.parse((REPO_ROOT / 'setup.py').read_text(encoding='utf-8'))
    listed = next(ast.literal_eval(node.value) for node in tree.body
                  if isinstance(node, ast.Assign) and node.targets[0].id == 'EXECUTABLES')
    assert listed == ENTRY_POINTS


def test_package_xml_is_installed(share_dir):
    installed = share_dir / 'package.xml'
    assert installed.is_file()
    root = ElementTree.parse(installed).getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'
    assert installed.read_bytes() == (REPO_ROOT / 'package.xml').read_bytes()


def test_default_config_is_installed_as_ros_parameter_file(share_dir):
    installed = share_dir / 'config' / 'snake.yaml'
    assert installed.is_file(), f'{installed} missing'
    assert installed.read_bytes() == (REPO_ROOT / 'config' / 'snake.yaml').read_bytes()
    document = yaml.safe_load(installed.read_text(encoding='utf-8'))
    assert isinstance(document, dict) and document
    for node_name, section in document.items():
        assert isinstance(section, dict) and 'ros__parameters' in section, (
            f'section {node_name!r} of snake.yaml has no ros__parameters')


@pytest.mark.parametrize('pattern, destination', [
    ('config/*.yaml', 'config'),
    ('config/scenarios/*.yaml', 'config/scenarios'),
    ('launch/*.py', 'launch'),
])
def test_every_data_file_of_the_source_tree_is_installed(share_dir, pattern, destination):
    sources = sorted(REPO_ROOT.glob(pattern))
    installed = sorted(p.name for p in (share_dir / destination).glob('*')
                       if p.suffix == pathlib.Path(pattern).suffix)
    assert [p.name for p in sources] == installed, (
        f'{pattern} of the source tree and share/{PACKAGE}/{destination} differ; '
        'rebuild (scripts/build.sh) after adding a file')
    for source in sources:
        assert (share_dir / destination / source.name).read_bytes() == source.read_bytes()


def test_ament_index_marker_is_installed(install_prefix):
    marker = install_prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()


def _run_help(executable, env):
    result = subprocess.run([str(executable), '--help'], env=env, stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=HELP_TIMEOUT)
    assert result.returncode == 0, (
        f'{executable} --help exited {result.returncode}\nstdout:\n{result.stdout}\n'
        f'stderr:\n{result.stderr}')
    return result.stdout


@pytest.mark.parametrize('name', ['sweep', 'snake-sweep'])
def test_sweep_help_runs_and_shows_the_spec_options(snake_executable, ros_env, name):
    text = _run_help(snake_executable(name), ros_env)
    for option in SWEEP_OPTIONS:
        assert option in text, f'{name} --help does not mention {option}:\n{text}'


@pytest.mark.parametrize('name', ['adapt', 'snake-adapt'])
def test_adapt_help_runs_and_shows_its_options(snake_executable, ros_env, name):
    text = _run_help(snake_executable(name), ros_env)
    for option in ADAPT_OPTIONS:
        assert option in text, f'{name} --help does not mention {option}:\n{text}'
