"""
One declarative parameter table per node, and everything that comes from it.

Each row (``param_table.Param``) gives a parameter's name, type, default, unit, range,
whether it is live (settable while the node runs) or read-only, and its description.
From the tables come:

- the ``declare_parameter`` descriptors: FloatingPointRange or IntegerRange,
  read-only, the range and the node's own constraints in words;
- the check of every change (``param_table.NodeParameters``, an on-set callback) with a
  reason naming the parameter, the value and what is allowed, and one info line for
  every accepted change;
- the reading of ROS 2 parameter files by the tools (``load_param_file``): a key or a
  section that no node has is refused in one line naming the nearest valid name;
- the parameter tables of docs/ros.md: ``python -m snake_ros.nodes.parameters
  --markdown`` prints them.

Ranges shared by two nodes (the geometry in the ``/**`` section) are one row, used by
both tables. Adding a parameter is adding a row (and, for a live one, what the node
does with a new value). No rclpy at import time: the tools read parameter files with
this module.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import sys
from typing import Mapping, Optional

import yaml

from .param_table import Param
from .param_table import Table
from ..control.strategy import STRATEGIES
from ..model.params import default_module_inertia
from ..model.params import DT_MAX
from ..model.params import DT_MIN
from ..model.params import FRICTION_EPS_MAX
from ..model.params import FRICTION_EPS_MIN
from ..model.params import GaitParams
from ..model.params import MU_MAX
from ..model.params import OMEGA_MAX
from ..model.params import OMEGA_START
from ..model.params import RobotParams
from ..model.trajectory import DEFAULT_ACCELERATION_LIMIT
from ..model.trajectory import DEFAULT_JOINT_LIMIT
from ..model.trajectory import DEFAULT_VELOCITY_LIMIT
from ..model.validation import range_reason

# ----------------------------------------------------------------- shared ranges

# Smallest and largest ω a node accepts (rad/s). Below OMEGA_LOW a cycle takes over
# ten minutes: the robot is as good as stopped, and a cycle would never end.
OMEGA_LOW = 0.01
OMEGA_HIGH = 1000.0
# 0, or at least this: the simulator's timer period (publish period / factor) stays
# finite and representable (1e-300 gave a period of 1e298 s that rclpy cannot take).
REAL_TIME_FACTOR_MIN = 1.0e-3
REAL_TIME_FACTOR_MAX = 1000.0

ROBOT = RobotParams()
FRAME_PREFIX_ALLOWED = ("letters, digits and _ . / - only, not starting with '/' "
                        "(e.g. 'a/'), or '' for none")
SERPENOID = GaitParams()

# The geometry the simulator and the gait both read from the `/**` section.
NUM_MODULES = Param(
    'num_modules', 'integer', ROBOT.num_modules,
    'number of modules p (joints joint_2..joint_p)', 'modules', 2, 200)
MODULE_LENGTH = Param(
    'module_length', 'double', ROBOT.module_length,
    'length L of one module, joint to joint (the gait: k = 2 pi K_n / (p L))', 'm',
    1e-4, 10.0)


def _omega_row(name, default, description, live):
    return Param(name, 'double', default, description, 'rad/s', OMEGA_LOW, OMEGA_HIGH,
                 live=live)


# ----------------------------------------------------------------- snake_simulator

SIMULATOR = Table('snake_simulator', (
    NUM_MODULES,
    Param('module_mass', 'double', ROBOT.module_mass, 'mass m of one module', 'kg',
          1e-6, 1e3),
    MODULE_LENGTH,
    Param('contact_offset', 'double', ROBOT.contact_offset,
          'offset L_c of the module CoM and wheel contact along x_j', 'm', 0.0, 10.0,
          note='<= module_length'),
    Param('module_inertia', 'double', ROBOT.module_inertia,
          'module inertia I_z about its frame origin (Eq. 25); default m L^2 / 3 of the '
          'mass and length given', 'kg m^2', 0.0, 1e3, low_open=True,
          note='> module_mass * contact_offset^2'),
    Param('gravity', 'double', ROBOT.gravity,
          'gravitational acceleration g (normal load m g per wheel)', 'm/s^2', 1e-3, 100.0),
    Param('mu_s', 'double', ROBOT.mu_s,
          'static lateral friction coefficient (Eq. 1); set alone below mu_k, mu_k is '
          'scaled with it (mu_k/mu_s kept)', '', 0.0, MU_MAX, live=True, note='>= mu_k'),
    Param('mu_k', 'double', ROBOT.mu_k, 'kinetic lateral friction coefficient (Eq. 1)', '',
          0.0, MU_MAX, live=True, note='<= mu_s'),
    Param('friction_velocity_eps', 'double', ROBOT.friction_velocity_eps,
          'lateral speed below which a wheel sticks (epsilon of Eq. 1)', 'm/s',
          FRICTION_EPS_MIN, FRICTION_EPS_MAX, live=True),
    Param('friction_zones.x_bounds', 'double[]', (),
          'world-x boundaries of the friction zones, strictly increasing; empty = uniform '
          'mu_s/mu_k; zone i covers x_bounds[i-1] <= x < x_bounds[i] (wheel contact x)',
          'm', live=True),
    Param('friction_zones.mu_s', 'double[]', (),
          'static friction of each zone, one more entry than x_bounds', '', live=True,
          note=f'each in [0, {MU_MAX:g}]'),
    Param('friction_zones.mu_k', 'double[]', (),
          'kinetic friction of each zone, one more entry than x_bounds', '', live=True,
          note='each <= its friction_zones.mu_s'),
    Param('dt', 'double', 1.0e-3, 'integration step of the dynamics', 's', DT_MIN, DT_MAX),
    Param('publish_rate', 'double', 100.0,
          'rate of joint_states, odom, com, module_poses, markers and /clock, in sim time; '
          'rounded to a whole number of dt', 'Hz', 1.0, 1000.0),
    Param('visualization_rate', 'double', 20.0,
          'rate of module_poses and markers, in sim time (joint_states, odom, com and '
          '/clock go out at publish_rate)', 'Hz', 0.1, 1000.0, live=True,
          note='the publish rate divided by a whole number'),
    Param('real_time_factor', 'double', 1.0,
          'sim time per wall time; 0 = as fast as the machine allows', '',
          REAL_TIME_FACTOR_MIN, REAL_TIME_FACTOR_MAX, zero_ok=True, live=True),
    Param('publish_clock', 'bool', True,
          'publish the sim time on /clock (rosgraph_msgs/Clock)', live=True),
    Param('trajectory_wait', 'double', 1.0,
          'when the joint_trajectory in force is about to run out, wait this long (wall '
          'time) for a new one before the joints hold; 0 = never wait', 's', 0.0, 60.0,
          live=True),
    Param('joint_limit', 'double', DEFAULT_JOINT_LIMIT,
          'largest |position| a joint_trajectory may command; larger ones are rejected',
          'rad', 1e-3, math.pi, live=True),
    Param('max_joint_velocity', 'double', DEFAULT_VELOCITY_LIMIT,
          'largest |velocity| a joint_trajectory point may command (and 1.5 times it '
          'between points); larger ones are rejected', 'rad/s', 1e-3, 1e3, live=True),
    Param('max_joint_acceleration', 'double', DEFAULT_ACCELERATION_LIMIT,
          'largest |acceleration| a joint_trajectory point may command (and 1.5 times it '
          'between points); larger ones are rejected', 'rad/s^2', 1e-3, 1e6, live=True),
    Param('initial_x', 'double', 0.0,
          'nose (head_link) x in odom after start and reset_simulation', 'm', -1e6, 1e6,
          live=True),
    Param('initial_y', 'double', 0.0,
          'nose (head_link) y in odom after start and reset_simulation', 'm', -1e6, 1e6,
          live=True),
    Param('initial_yaw', 'double', math.pi,
          'head_link yaw in odom after start and reset_simulation (pi = frame F_1 at '
          'theta 0, as the model tools start)', 'rad', -2.0 * math.pi, 2.0 * math.pi,
          live=True),
    Param('start_paused', 'bool', False,
          'start with the physics paused (PAUSED: nothing moves until play, '
          'unpause_physics or a step)'),
    Param('frame_prefix', 'string', '',
          'prepended to the frame ids odom and head_link (odom, com, module_poses, markers, '
          '/tf, entity states) and to the link names of robot_description, as '
          "robot_state_publisher's frame_prefix; e.g. a/ for two robots in one RViz",
          note=FRAME_PREFIX_ALLOWED),
))

# The simulator's module_inertia defaults to m L^2 / 3 of the mass and length in force.
SIMULATOR_DEFAULTS = {'module_inertia': lambda values: default_module_inertia(
    values['module_mass'], values['module_length'])}


# ----------------------------------------------------------------- snake_gait

def _omega_bounds_reason(values) -> Optional[str]:
    return range_reason('omega_min', values['omega_min'], OMEGA_LOW, values['omega_max'],
                        units='rad/s, at most omega_max')


def _gait_reason(values) -> Optional[str]:
    return (_omega_bounds_reason(values)
            or range_reason('omega', values['omega'], values['omega_min'],
                            values['omega_max'], units='rad/s, from omega_min to omega_max')
            or range_reason('horizon', values['horizon'], values['publish_period'],
                            low_open=True, units='s, above publish_period'))


GAIT = Table('snake_gait', (
    _omega_row('omega_max', OMEGA_MAX,
               'largest omega accepted by parameter or gait/omega_cmd', False),
    _omega_row('omega_min', OMEGA_LOW,
               'smallest omega accepted by parameter or gait/omega_cmd (one cycle then '
               'takes 2 pi / omega_min of time)', False),
    Param('omega', 'double', SERPENOID.omega,
          'temporal frequency of the serpenoid wave; read back: the omega the gait is at '
          'or ramping to', 'rad/s', OMEGA_LOW, OMEGA_HIGH, live=True,
          note='from omega_min to omega_max'),
    Param('omega_ramp_time', 'double', 0.1,
          'time of the smoothstep ramp to a new omega; 0 steps omega', 's', 0.0, 10.0,
          live=True),
    Param('omega_lead_time', 'double', 0.2,
          'delay from an omega command to the start of its ramp: the trajectory already '
          'published stays valid until then', 's', 0.0, 10.0, live=True),
    Param('winding_angle', 'double', SERPENOID.winding_angle,
          'winding angle alpha_o of the serpenoid (also gait/winding_angle_cmd); read back: '
          'the angle the gait is at or ramping to', 'rad', 0.0, math.pi / 2, low_open=True,
          live=True, note="below pi/2 and within the simulator's joint limits"),
    Param('amplitude_ramp_time', 'double', 0.5,
          'time of the smootherstep ramp to a new winding angle; 0 steps it', 's', 0.0,
          10.0, live=True),
    Param('wave_number', 'double', SERPENOID.wave_number,
          'number of waves K_n along the body', '',
          0.0, 100.0, low_open=True),
    Param('direction', 'integer', SERPENOID.direction,
          '+1: wave head to tail, robot head-first; -1: literal Eq. 16', '',
          choices=(-1, 1)),
    NUM_MODULES,
    MODULE_LENGTH,
    Param('horizon', 'double', 3.0, 'time span covered by each joint_trajectory message',
          's', 0.0, 60.0, low_open=True, live=True, note='> publish_period'),
    Param('num_points', 'integer', 11,
          'least number of points per joint_trajectory message', '', 2, 1000, live=True),
    # Below 1e-3 rad the cap on points per message caps any horizon anyway (60 s at
    # 1000 rad/s needs 12 rad per point), and 5e-324 made the point count overflow.
    Param('max_phase_step', 'double', 0.5,
          'largest phase advance between two trajectory points', 'rad', 1e-3, math.pi,
          live=True),
    Param('time_grid', 'bool', False,
          'points on a fixed grid of clock times and the phase origin at clock time 0, so '
          'that every trajectory agrees with every other where they overlap (the '
          'simulated motion does not depend on when a trajectory arrives)'),
    Param('publish_period', 'double', 0.1,
          'period of joint_trajectory, gait/omega and gait/celerity, in the node clock',
          's', 0.0, 10.0, low_open=True),
), checks=(_gait_reason,), bounds={
    # omega_min and omega_max are declared first, and read-only.
    'omega': lambda values: (min(values['omega_min'], values['omega_max']),
                             values['omega_max'])})


# ----------------------------------------------------------------- snake_adaptation

def _adaptation_reason(values) -> Optional[str]:
    return (_omega_bounds_reason(values)
            or range_reason('omega_start', values['omega_start'], values['omega_min'],
                            values['omega_max'], units='rad/s, from omega_min to omega_max'))


ADAPTATION = Table('snake_adaptation', (
    Param('enabled', 'bool', False,
          "true: send the strategy's omega on gait/omega_cmd; false: only measure",
          live=True),
    Param('strategy', 'string', 'ramp_and_hold',
          'adaptation strategy; a change restarts it from omega_start', live=True,
          choices=tuple(STRATEGIES)),
    _omega_row('omega_max', OMEGA_MAX, 'largest omega the strategy may command', True),
    _omega_row('omega_start', OMEGA_START, 'omega the strategy starts from when enabled',
               True),
    # The ramp starts at the bottom of its range.
    _omega_row('omega_min', OMEGA_START, 'smallest omega the strategy may command', True),
    # At real_time_factor 0 one simulator tick covers up to 1 s of sim time and the
    # gait answers each tick's /clock, so two gait/omega can be more than 1 s of sim
    # time apart; 0.5 s dropped ~70 % of the cycles in some runs.
    Param('gait_timeout', 'double', 5.0,
          'without gait/omega for this long (node clock), the cycle in progress is dropped '
          'and measuring pauses; keep it above the sim time between two gait/omega: the '
          "gait's publish_period, and at real_time_factor 0 one simulator tick (up to 1 s) "
          "plus the gait's reaction", 's', 0.0, 60.0, low_open=True, live=True),
), checks=(_adaptation_reason,))


# ----------------------------------------------------------------- snake_recorder

RECORDER = Table('snake_recorder', (
    Param('output', 'string', '', 'bag directory to create (must not exist)'),
    Param('topics', 'string[]', (),
          'topics to record, relative to the namespace; empty: all of the package'),
    Param('custom_data', 'string[]', (),
          'KEY=VALUE entries for custom_data of metadata.yaml'),
))

TABLES = {table.node: table for table in (SIMULATOR, GAIT, ADAPTATION, RECORDER)}
# Parameters every rclpy node has.
BUILT_IN = ('use_sim_time',)
# Node names whose parameter sections the tools merge, in this order (later ones win).
NODE_SECTIONS = ('snake_simulator', 'snake_gait', 'snake_adaptation')


# ----------------------------------------------------------------- parameter files

def read_yaml(path: str, what: str):
    """
    Return the YAML document in ``path`` (None when empty).

    Raises ValueError naming ``what`` (e.g. "params file") and the path when the file
    cannot be read or is not valid YAML.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as error:
        raise ValueError(f'{what} {path!r} cannot be read: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ValueError(f'{what} {path!r} is not valid YAML: '
                         f'{str(error).splitlines()[0]}') from None


def _flatten(tree: Mapping, prefix: str = '') -> dict:
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _nearest(name, choices) -> str:
    return difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.0)[0]


def _known(section: str) -> tuple:
    if section == '/**':
        names = [n for table in TABLES.values() for n in table.names]
    else:
        names = list(TABLES[section].names)
    return tuple(dict.fromkeys(names + list(BUILT_IN)))


def section_values(section: str, values: Mapping, where: str) -> dict:
    """
    Check the flat ``values`` of ``section`` ('/**' or a node name); return them.

    A name no node of the section has, or a value its row refuses, raises ValueError
    naming ``where``, the section and the nearest valid name.
    """
    known = _known(section)
    for key, value in values.items():
        if key not in known:
            owner = 'any node' if section == '/**' else section
            raise ValueError(f'{where}: {section}: {key!r} is not a parameter of {owner}; '
                             f'did you mean {_nearest(key, known)!r}?')
        for table in (TABLES.values() if section == '/**' else (TABLES[section],)):
            row = table.row(key)
            reason = row.reason(value) if row is not None else None
            if reason:
                raise ValueError(f'{where}: {section}: {reason}')
    return dict(values)


def param_file_values(document, where: str) -> dict:
    """
    Merge the ``ros__parameters`` of a parameter-file document into one flat dict.

    The ``/**`` section first, then NODE_SECTIONS in order (with or without a leading
    ``/``); later sections win. Every section and key is checked (section_values).
    """
    if not isinstance(document, Mapping):
        raise ValueError(f'{where} must map node names to ros__parameters')
    sections = ('/**',) + tuple(TABLES)
    found = {}
    for key, node in document.items():
        section = str(key)[1:] if str(key).startswith('/') and key != '/**' else str(key)
        if section not in sections:
            raise ValueError(f'{where}: section {key!r} is not a node of snake_ros; did '
                             f'you mean {_nearest(section, sections)!r}?')
        if not isinstance(node, Mapping) or set(node) != {'ros__parameters'} \
                or not isinstance(node['ros__parameters'], Mapping):
            wrong = next((k for k in node if k != 'ros__parameters'), None) \
                if isinstance(node, Mapping) else None
            hint = f"; {wrong!r} is not allowed, did you mean 'ros__parameters'?" \
                if wrong is not None else ''
            raise ValueError(f'{where}: section {key!r} must hold only a mapping '
                             f'ros__parameters{hint}')
        found[section] = section_values(section, _flatten(node['ros__parameters']), where)
    merged = {}
    for section in ('/**',) + NODE_SECTIONS:
        merged.update(found.get(section, {}))
    return merged


def load_param_file(source, what: str = 'params file') -> dict:
    """
    Return the flat parameters of a ROS 2 parameter file, checked against the tables.

    ``source`` is a path or, from a study file's ``params:`` entry, a mapping: in the
    parameter-file form (node names to ``ros__parameters``) or flat (parameter names
    to values, as the ``/**`` section). An empty file warns on stderr and gives {}.
    Raises ValueError with one line naming the unknown section or key and the nearest
    valid name, or the refused value.
    """
    from ..model.params import zones_from
    if isinstance(source, Mapping):
        where = f'{what} {dict(source)!r}'
        if any(isinstance(v, Mapping) and 'ros__parameters' in v for v in source.values()):
            merged = param_file_values(source, where)
        else:
            merged = section_values('/**', _flatten(source), where)
    else:
        where = f'{what} {source!r}'
        document = read_yaml(source, what)
        if document is None:
            print(f'warning: {where} is empty: the defaults apply', file=sys.stderr)
            return {}
        merged = param_file_values(document, where)
    if any(key.startswith('friction_zones.') for key in merged):
        try:   # the simulator's own check, so a file it would refuse is refused here too
            zones_from(merged)
        except ValueError as error:
            raise ValueError(f'{where}: {error}') from None
    return merged


def default_config_path() -> str:
    """config/snake.yaml: the installed share directory if the package is installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('snake_ros'), 'config', 'snake.yaml')
        if os.path.exists(path):
            return path
    except (ImportError, LookupError, OSError):  # no ament index, or package not installed
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(source_root, 'config', 'snake.yaml')


# ----------------------------------------------------------------- docs

DOCS_BEGIN = '<!-- parameter tables: generated by python -m snake_ros.nodes.parameters ' \
    '--markdown; do not edit -->'
DOCS_END = '<!-- end of the generated parameter tables -->'


def markdown() -> str:
    """Return the parameter tables of every node, as docs/ros.md holds them."""
    return '\n'.join(table.markdown() for table in TABLES.values())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m snake_ros.nodes.parameters',
        description="Print the nodes' parameter tables.")
    parser.add_argument('--markdown', action='store_true', required=True,
                        help='as the Markdown tables of docs/ros.md')
    parser.parse_args(argv)
    sys.stdout.write(markdown())
    return 0


if __name__ == '__main__':
    sys.exit(main())
