"""
The package's layers import only downwards: runtime <- model <- control <- nodes <- tools.

An ast walk over every module of snake_ros/, so an import inside a function counts as
much as one at the top. ``runtime`` (stop flag, command line, bags) needs no other layer
and no rclpy: the tools and the nodes both use it.
"""

import ast
import pathlib

import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parent.parent / 'snake_ros'
LAYERS = ('runtime', 'model', 'control', 'nodes', 'tools')  # bottom to top
# Third-party packages a layer must not load.
FORBIDDEN_PACKAGES = {'runtime': ('rclpy', 'numba'), 'model': ('rclpy',),
                      'control': ('rclpy', 'numba')}
# Model modules the control layer may use: none of them loads the dynamics.
CONTROL_MAY_USE = ('snake_ros.model.params', 'snake_ros.model.separation',
                   'snake_ros.model.validation')


def _module_name(path):
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def _imports(path):
    """Every module ``path`` imports (absolute names; ``from P import m`` gives P and P.m)."""
    name = _module_name(path)
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            found.add(target)
            found.update(f'{target}.{alias.name}' for alias in node.names)
    return name, found


def _layer(module):
    parts = module.split('.')
    if len(parts) >= 2 and parts[0] == 'snake_ros' and parts[1] in LAYERS:
        return parts[1]
    return None


MODULES = sorted(PACKAGE_DIR.rglob('*.py'))


def test_every_module_lives_in_a_layer():
    top_level = sorted(_module_name(p) for p in MODULES if _layer(_module_name(p)) is None)
    assert top_level == ['snake_ros'], top_level
    for layer in LAYERS:
        assert (PACKAGE_DIR / layer / '__init__.py').is_file(), layer


@pytest.mark.parametrize('path', MODULES, ids=lambda p: _module_name(p))
def test_module_imports_only_its_own_layer_and_those_below(path):
    name, imports = _imports(path)
    layer = _layer(name)
    if layer is None:
        return  # snake_ros/__init__.py
    allowed = set(LAYERS[:LAYERS.index(layer) + 1])
    upward = sorted(m for m in imports if _layer(m) not in (None, *allowed))
    assert not upward, f'{name} ({layer}) imports from a higher layer: {upward}'
    forbidden = sorted(m for m in imports
                       if m.split('.')[0] in FORBIDDEN_PACKAGES.get(layer, ()))
    assert not forbidden, f'{name} ({layer}) imports {forbidden}'
    if layer == 'control':
        model = sorted(m for m in imports if _layer(m) == 'model' and m != 'snake_ros.model'
                       and not any(m == ok or m.startswith(ok + '.') for ok in CONTROL_MAY_USE))
        assert not model, f'{name} imports model modules that load the dynamics: {model}'


def test_layer_packages_import_nothing_on_their_own():
    # `import snake_ros.model.separation` runs snake_ros/model/__init__.py first: if that
    # imported the dynamics, the control layer would load numba after all.
    for layer in LAYERS:
        _, imports = _imports(PACKAGE_DIR / layer / '__init__.py')
        assert not imports, f'snake_ros/{layer}/__init__.py imports {sorted(imports)}'


def test_the_walk_sees_imports_inside_functions():
    # The check would pass vacuously if the walk missed function-level imports.
    _, imports = _imports(PACKAGE_DIR / 'tools' / 'ros_engine.py')
    assert 'snake_ros.nodes.messages' in imports  # imported inside RosEngine._subscribe
    assert 'snake_ros.model.params' in imports
