"""
Command line of the node executables, checked before rclpy starts; no rclpy at import.

The executables are ``simulator``, ``gait``, ``adaptation`` and ``bringup``.

Every mistake ends in one line naming what is wrong (:class:`StartupError`, exit code 1;
:class:`UsageError`, exit code 2), never a traceback, and settings that would be
silently ignored are reported:

- arguments outside ``--ros-args``: ``--help`` prints the usage; anything else is
  refused, ``-p``/``--params-file`` with a hint to put them after ``--ros-args``;
- ``-p NAME:=VALUE`` must have ``:=`` and a YAML value (as rcl parses it);
- ``--params-file FILE`` must be readable YAML of ROS 2 parameter-file form;
  a section that applies to no snake_ros node (``snake_simulatr:``) is reported
  with the nearest node name;
- after the node is built, :func:`unknown_parameter_warnings` names every parameter
  given for it that it does not declare, with the nearest declared name (difflib).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import difflib
import os
import re
import sys
from typing import Iterable, Optional, Sequence

import yaml

# Names of the snake_ros nodes (a params file section for another name applies to none).
KNOWN_NODES = ('snake_simulator', 'snake_gait', 'snake_adaptation')

# rcl's ROS arguments: those followed by a value, and flags.
_ROS_VALUE_ARGS = {'-p', '--param', '-r', '--remap', '--params-file', '-e', '--enclave',
                   '--log-level', '--log-config-file', '--log-file-name'}
_ROS_FLAGS = {'--enable-rosout-logs', '--disable-rosout-logs', '--enable-stdout-logs',
              '--disable-stdout-logs', '--enable-external-lib-logs',
              '--disable-external-lib-logs'}
_ROS_LIKE = {'-p', '--param', '--params-file', '-r', '--remap', '--log-level'}


class StartupError(ValueError):
    """A start-up setting that cannot be used; the message is one line (exit code 1)."""


class UsageError(StartupError):
    """A command line that cannot be parsed; the message is one line (exit code 2)."""


@dataclass(frozen=True)
class Assignment:
    """One parameter value from the command line or a parameter file."""

    target: Optional[str]     # node-name pattern ('snake_gait', '/**', ...); None: every node
    name: str
    value: object             # as YAML reads it (int, float, str, bool, list)
    source: str               # '-p mu_s:=0.3' or 'FILE (section KEY)'

    @property
    def is_global(self) -> bool:
        return self.target is None or _pattern_matches_every_node(self.target)

    def applies_to(self, node_name: str, namespace: str = '/') -> bool:
        return self.target is None or node_pattern_matches(self.target, node_name, namespace)


@dataclass
class CommandLine:
    """A node executable's command line, split and checked."""

    prog: str
    user_args: list = field(default_factory=list)     # outside --ros-args (argv[1:] part)
    assignments: list = field(default_factory=list)   # Assignment, in the order rcl applies
    params_files: list = field(default_factory=list)
    node_name_remap: Optional[str] = None
    namespace: str = '/'
    warnings: list = field(default_factory=list)      # one line each

    def user_assignments(self, exclude_files: Sequence[str] = ()) -> list:
        return [a for a in self.assignments
                if not any(a.source.startswith(f'{path} ') for path in exclude_files)]


def split_ros_args(argv: Sequence[str]):
    """
    Split ``argv[1:]`` into (user arguments, ROS arguments).

    ``--ros-args`` opens a ROS section, ``--`` closes it, as rcl reads them.
    """
    user, ros, inside = [], [], False
    for token in list(argv)[1:]:
        if token == '--ros-args':
            inside = True
        elif token == '--' and inside:
            inside = False
        elif inside:
            ros.append(token)
        else:
            user.append(token)
    return user, ros


def parse_command_line(argv: Sequence[str], prog: Optional[str] = None) -> CommandLine:
    """Split and check ``argv``; raises UsageError/StartupError with one line."""
    argv = list(argv)
    prog = prog or os.path.basename(argv[0] if argv else 'node')
    user, ros = split_ros_args(argv)
    line = CommandLine(prog=prog, user_args=user)
    index = 0
    while index < len(ros):
        token = ros[index]
        if token in _ROS_FLAGS:
            index += 1
            continue
        if token not in _ROS_VALUE_ARGS:
            raise UsageError(f'unknown ROS argument {token!r} after --ros-args (allowed: '
                             '-p NAME:=VALUE, --params-file FILE, -r FROM:=TO, --log-level '
                             'LEVEL, ...)')
        if index + 1 >= len(ros):
            raise UsageError(f'{token} after --ros-args needs a value')
        value = ros[index + 1]
        index += 2
        if token in ('-p', '--param'):
            line.assignments.append(parse_param_rule(value))
        elif token == '--params-file':
            line.params_files.append(value)
            sections = load_params_file(value)
            line.warnings += unmatched_section_warnings(value, sections)
            for key, values in sections:
                for name, item in values.items():
                    line.assignments.append(Assignment(key, name, item,
                                                       f'{value} (section {key})'))
        elif token in ('-r', '--remap'):
            left, sep, right = value.partition(':=')
            if not sep:
                raise UsageError(f'{token} {value!r} is not allowed: write FROM:=TO')
            if left.split(':')[-1] == '__node':
                line.node_name_remap = right
            elif left.split(':')[-1] == '__ns':
                line.namespace = right if right.startswith('/') else '/' + right
    return line


def parse_param_rule(rule: str) -> Assignment:
    """``[node:]name:=value`` of ``-p``, the value read as YAML as rcl does."""
    left, sep, text = rule.partition(':=')
    if not sep or not left:
        raise UsageError(f'-p {rule!r} is not allowed: write -p NAME:=VALUE '
                         '(or -p NODE:NAME:=VALUE)')
    target, _, name = left.rpartition(':')
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError as error:
        raise UsageError(f'-p {rule!r}: the value is not valid YAML '
                         f'({_yaml_problem(error)})') from None
    if value is None or isinstance(value, dict):
        raise UsageError(f'-p {rule!r} is not allowed: give a number, true/false, a string '
                         'or a [list]')
    return Assignment(target or None, name, value, f'-p {rule}')


def load_params_file(path: str) -> list:
    """
    [(section key, {parameter name: value})] of a ROS 2 parameter file.

    Nested mappings under ``ros__parameters`` become dotted names
    (``friction_zones.mu_s``); keys above it join into the node path
    (``ns: {node: {ros__parameters: ...}}`` -> ``ns/node``).
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise StartupError(f'--params-file {path!r} cannot be read '
                           f'({error.strerror or error})') from None
    except yaml.YAMLError as error:
        raise StartupError(f'--params-file {path!r} is not valid YAML '
                           f'({_yaml_problem(error)})') from None
    if document is None:
        return []
    if not isinstance(document, dict):
        raise StartupError(f'--params-file {path!r} is not a ROS 2 parameter file: it must '
                           'map node names to {ros__parameters: {NAME: VALUE}}')
    sections = []

    def walk(prefix, mapping):
        for key, value in mapping.items():
            key = str(key)
            if key == 'ros__parameters':
                if not isinstance(value, dict):
                    raise StartupError(f'--params-file {path!r}: {prefix or "/"}: '
                                       'ros__parameters must be a mapping NAME: VALUE')
                sections.append((prefix, _flatten(value)))
            elif isinstance(value, dict):
                walk(f'{prefix}/{key}' if prefix else key, value)
            else:
                raise StartupError(f'--params-file {path!r}: {key!r} under '
                                   f'{prefix or "the top level"} is not a node section '
                                   '(NODE: {ros__parameters: {NAME: VALUE}})')

    walk('', document)
    return sections


def _flatten(mapping, prefix=''):
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            flat.update(_flatten(value, name))
        else:
            flat[name] = value
    return flat


def _yaml_problem(error) -> str:
    problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
    mark = getattr(error, 'problem_mark', None)
    return f'{problem} at line {mark.line + 1}' if mark is not None else problem


def _pattern_regex(pattern: str):
    pattern = pattern if pattern.startswith('/') else '/' + pattern
    text = re.escape(pattern).replace(r'\*\*', '.*').replace(r'\*', '[^/]*')
    return re.compile(text)


def node_pattern_matches(pattern: str, node_name: str, namespace: str = '/') -> bool:
    """
    Tell whether a parameter-file section key or -p node prefix applies to a node.

    Matched as rcl does: ``/**`` any namespace and node, ``*`` one name.
    """
    fqn = (namespace.rstrip('/') + '/' + node_name)
    if _pattern_regex(pattern).fullmatch(fqn):
        return True
    # a relative key names the node itself, whatever its namespace
    return '/' not in pattern and _pattern_regex(pattern).fullmatch('/' + node_name) is not None


def _pattern_matches_every_node(pattern: str) -> bool:
    return pattern.strip('/') in ('**', '*')


def unmatched_section_warnings(path: str, sections) -> list:
    """One line per section of ``path`` that applies to none of KNOWN_NODES."""
    lines = []
    for key, _ in sections:
        if not key or _pattern_matches_every_node(key):
            continue
        if any(node_pattern_matches(key, node) for node in KNOWN_NODES):
            continue
        last = key.strip('/').split('/')[-1]
        lines.append(f'--params-file {path}: section {key!r} applies to no snake_ros node '
                     f'and is ignored{_did_you_mean(last, KNOWN_NODES)}')
    return lines


def _did_you_mean(name: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f'; did you mean {close[0]!r}?' if close else ''


def unknown_parameter_warnings(node_name: str, declared: Iterable[str], assignments,
                               namespace: str = '/',
                               declared_elsewhere: Iterable[str] = ()) -> list:
    """
    One line per parameter given for ``node_name`` that it does not declare.

    A global entry (``-p NAME:=VALUE`` without a node, a ``/**`` section) is meant for
    every node: it is reported only when it came from the command line and no node of
    this process declares it (``declared_elsewhere``: the other nodes' names), or when
    it is close to one of this node's names (a misspelling).
    """
    declared = set(declared)
    elsewhere = set(declared_elsewhere)
    lines, seen = [], set()
    for item in assignments:
        if not item.applies_to(node_name, namespace) or item.name in declared:
            continue
        if item.name in seen:
            continue
        suggestion = _did_you_mean(item.name, declared)
        if item.is_global:
            if item.name in elsewhere:
                continue
            from_file = not item.source.startswith('-p ')
            if from_file and not suggestion:
                continue          # a shared file's entry for another node
        seen.add(item.name)
        owner = ''
        if not suggestion and item.name in elsewhere:
            owner = ' (another node of this process declares it)'
        lines.append(f'parameter {item.name!r} ({item.source}) is not a parameter of '
                     f'{node_name} and is ignored{suggestion or owner}')
    return lines


def effective_settings(node_name: str, values: dict) -> str:
    """One line of the settings a user most needs to see in force (μ, ω, time)."""
    parts = []
    for name in ('mu_s', 'mu_k', 'friction_velocity_eps', 'real_time_factor', 'omega',
                 'omega_min', 'omega_max', 'enabled', 'strategy', 'omega_start',
                 'use_sim_time'):
        if name not in values:
            continue
        value = values[name]
        text = _short(value)
        if name in ('omega', 'omega_start') and isinstance(value, float):
            text += f' rad/s ({value * 180.0 / 3.141592653589793:.4g} deg/s)'
        parts.append(f'{name}={text}')
    zones = values.get('friction_zones.x_bounds')
    if 'friction_zones.x_bounds' in values:
        parts.append('friction_zones=' + ('none (uniform)' if not zones else
                                          f'x_bounds {_short(zones)} mu_s '
                                          f'{_short(values.get("friction_zones.mu_s"))} mu_k '
                                          f'{_short(values.get("friction_zones.mu_k"))}'))
    return f'{node_name} in force: ' + ', '.join(parts)


def _short(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        text = f'{value:.6g}'
        return text if any(c in text for c in '.en') else text + '.0'
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return '[' + ', '.join(_short(v) for v in list(value)) + ']'
    return str(value)


def check_user_args(line: CommandLine, usage: str) -> Optional[str]:
    """
    Check the user arguments of an executable that takes none of its own.

    Returns the usage text if --help was asked, None if there is nothing; raises
    UsageError for anything else.
    """
    if not line.user_args:
        return None
    first = line.user_args[0]
    if first in ('-h', '--help'):
        return usage
    if first in _ROS_LIKE or first.startswith('__') or ':=' in first:
        raise UsageError(f'{first!r} is a ROS argument: put it after --ros-args, e.g. '
                         f'{line.prog} --ros-args -p mu_s:=0.3')
    raise UsageError(f'unrecognized argument {first!r}; usage: {line.prog} [--help] '
                     '[--ros-args -p NAME:=VALUE --params-file FILE ...]')


def node_usage(prog: str, node_name: str, description: str) -> str:
    """Return the --help text of a single-node executable."""
    return (f'usage: {prog} [--help] [--ros-args [-p NAME:=VALUE] [--params-file FILE] ...]\n'
            f'\n{description}\n\n'
            f'Runs node {node_name}. Set its parameters after --ros-args, e.g.\n'
            f'    {prog} --ros-args -p NAME:=VALUE --params-file config/snake.yaml\n'
            f'List them with `ros2 param list /{node_name}` and their units and ranges '
            f'with `ros2 param describe /{node_name} NAME`.\n'
            'A bad value ends the node with one line naming it and exit code 1; a '
            'parameter the node does not declare is reported with the nearest name.\n')


class OneLineArgumentParser(argparse.ArgumentParser):
    """
    An argparse.ArgumentParser whose errors are one line.

    The line is ``prog: error: ... (see prog --help)``, exit code 2, instead of the usage
    block followed by the error.
    """

    def error(self, message):
        sys.stderr.write(f'{self.prog}: error: {message} (see {self.prog} --help)\n')
        raise SystemExit(2)


def refuse_ros_like_user_args(line: CommandLine) -> None:
    """Raise UsageError for a ROS argument written before ``--ros-args`` (``bringup -p``)."""
    for token in line.user_args:
        if token in _ROS_LIKE or (':=' in token and not token.startswith('-')):
            raise UsageError(f'{token!r} is a ROS argument: put it after --ros-args, e.g. '
                             f'{line.prog} --ros-args -p snake_simulator:mu_s:=0.3')


def global_overrides(assignments, node_name: str, namespace: str = '/') -> dict:
    """
    Return {name: value} of the assignments whose last word for ``node_name`` is global.

    Global means ``-p NAME:=VALUE`` without a node, or a ``/**`` section.

    rcl gives a node-specific entry precedence over a global one whatever their order,
    so in ``bringup`` (which loads config/snake.yaml's node sections first) a user's
    global value would lose to the file's; bringup passes these as the nodes' own
    overrides instead, so the user's last word wins.
    """
    last = {}
    for item in assignments:
        if item.applies_to(node_name, namespace):
            last[item.name] = item
    return {name: item.value for name, item in last.items() if item.is_global}


__all__ = ['KNOWN_NODES', 'OneLineArgumentParser', 'refuse_ros_like_user_args',
           'global_overrides', 'StartupError', 'UsageError', 'Assignment', 'CommandLine',
           'split_ros_args', 'parse_command_line', 'parse_param_rule', 'load_params_file',
           'node_pattern_matches', 'unmatched_section_warnings', 'unknown_parameter_warnings',
           'effective_settings', 'check_user_args', 'node_usage']
