"""
The scenarios of ``snake-adapt``: what a closed-loop run is, read from YAML.

A scenario file ``config/scenarios/NAME.yaml`` (or any path to such a file) gives the
ground (a uniform μ_s, a ``schedule`` of μ_s changes at sim times, or friction ``zones``
along world x), the start ω, how long to run and the strategy.  μ_k = ``mu_k_ratio`` μ_s
throughout.  ``load_scenario`` checks every key and value and names the one it refuses.
No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
import os
from typing import Optional

import yaml

from .sweep_grid import DEFAULT_MU_K_RATIO
from ..control.strategy import make_strategy, Strategy
from ..model.params import check_mu, FrictionZones, RobotParams
from ..model.validation import check_range
from ..nodes.parameters import ADAPTATION

SCENARIOS = ('constant', 'step', 'patches')
STRATEGY = 'ground_adaptive'     # the strategy of every scenario file that names none


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run: ground, start, length and strategy."""

    name: str
    description: str = ''
    mu_s: float = RobotParams.mu_s           # uniform μ_s at t = 0
    mu_k_ratio: float = DEFAULT_MU_K_RATIO   # μ_k = ratio μ_s
    omega_start: float = ADAPTATION.row('omega_start').default   # rad/s
    cycles: int = 40                         # most cycles to run
    duration: Optional[float] = None         # s of sim time; stop after the cycle past it
    stop_x: Optional[float] = None           # m; stop after the cycle the head passes it
    schedule: tuple = ()                     # ((time_s, mu_s), ...) set through the parameter
    zones: FrictionZones = field(default_factory=FrictionZones)
    strategy: str = STRATEGY
    strategy_params: dict = field(default_factory=dict)
    mu_s_choices: tuple = ()                 # documented --mu-s values (constant)

    @property
    def uniform(self) -> bool:
        """No schedule and no zones: one μ for the whole run."""
        return not self.schedule and self.zones.is_uniform

    def mu_k(self, mu_s: float) -> float:
        """μ_k of a ground of static friction ``mu_s``."""
        return self.mu_k_ratio * mu_s

    def course_mu_s(self) -> list[float]:
        """Every μ_s the robot meets on the course."""
        if not self.zones.is_uniform:
            return list(self.zones.mu_s)
        return [self.mu_s] + [mu for _, mu in self.schedule]

    def finished(self, t: float, head_x: float) -> bool:
        """
        Tell whether the run has run its course (``duration`` or ``stop_x``).

        ``t`` (s) is the sim time its last cycle ended at, ``head_x`` (m) the world x of
        the head then.
        """
        if self.duration is not None and t >= self.duration:
            return True
        return self.stop_x is not None and head_x >= self.stop_x


_DEFAULTS = {f.name: f.default for f in fields(Scenario)}


def scenario_dirs() -> list[str]:
    """config/scenarios of the installed share directory (if any), then of the source tree."""
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(os.path.join(get_package_share_directory('snake_ros'), 'config',
                                 'scenarios'))
    except (ImportError, LookupError, OSError):   # no ament index, or not installed
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    dirs.append(os.path.join(source_root, 'config', 'scenarios'))
    return dirs


def scenario_path(name: str) -> str:
    """Path of scenario ``name`` (a file path is returned as it is)."""
    if name.endswith(('.yaml', '.yml')) or os.sep in name:
        return name
    candidates = [os.path.join(d, f'{name}.yaml') for d in scenario_dirs()]
    return next((path for path in candidates if os.path.isfile(path)), candidates[-1])


def load_scenario(name: str, mu_s: Optional[float] = None,
                  text: Optional[str] = None) -> Scenario:
    """
    Read and check a scenario; ``mu_s`` replaces the uniform μ_s (constant only).

    ``text``: the scenario file's YAML (a bag's copy), read instead of the file.
    Raises ValueError naming the scenario, the key and what is allowed.
    """
    path = scenario_path(name)
    try:
        if text is not None:
            doc = yaml.safe_load(text) or {}
        else:
            with open(path, encoding='utf-8') as stream:
                doc = yaml.safe_load(stream) or {}
    except OSError as error:
        raise ValueError(f'scenario {name!r}: {path} cannot be read ({error.strerror}); '
                         f"known scenarios: {', '.join(SCENARIOS)}") from None
    except yaml.YAMLError as error:
        raise ValueError(f'scenario {name!r}: {path} is not valid YAML: {error}') from None
    if not isinstance(doc, dict):
        raise ValueError(f'scenario {name!r}: {path} must be a mapping')
    known = {'name', 'description', 'mu_s', 'mu_k_ratio', 'omega_start_deg_s', 'cycles',
             'duration_s', 'stop_x', 'schedule', 'zones', 'strategy', 'strategy_params',
             'mu_s_choices'}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise ValueError(f'scenario {name!r}: unknown keys {unknown}; allowed: {sorted(known)}')
    ratio = check_range('mu_k_ratio', doc.get('mu_k_ratio', 0.8), 0.0, 1.0)
    schedule = []
    for i, item in enumerate(doc.get('schedule') or ()):
        if not isinstance(item, dict) or set(item) != {'time_s', 'mu_s'}:
            raise ValueError(f'scenario {name!r}: schedule[{i}] = {item!r} must be '
                             '{time_s: s, mu_s: value}')
        time_s = check_range(f'schedule[{i}].time_s', item['time_s'], 0.0, low_open=True,
                             units='s')
        if schedule and time_s <= schedule[-1][0]:
            raise ValueError(f'scenario {name!r}: schedule times must increase '
                             f'(schedule[{i}].time_s = {time_s})')
        schedule.append((time_s, check_mu(f'schedule[{i}].mu_s', item['mu_s'])))
    zones_doc = doc.get('zones') or {}
    zones = FrictionZones()
    if zones_doc:
        if set(zones_doc) - {'x_bounds', 'mu_s'}:
            raise ValueError(f'scenario {name!r}: zones takes x_bounds and mu_s '
                             '(mu_k = mu_k_ratio mu_s)')
        zone_mu = [float(v) for v in zones_doc.get('mu_s', ())]
        zones = FrictionZones(tuple(zones_doc.get('x_bounds', ())), tuple(zone_mu),
                              tuple(ratio * v for v in zone_mu))
    start_deg = doc.get('omega_start_deg_s')
    scenario = Scenario(
        name=str(doc.get('name', name)),
        description=str(doc.get('description', _DEFAULTS['description'])),
        mu_s=check_mu('mu_s', doc.get('mu_s', _DEFAULTS['mu_s'])),
        mu_k_ratio=ratio,
        omega_start=(_DEFAULTS['omega_start'] if start_deg is None else math.radians(
            check_range('omega_start_deg_s', start_deg, 0.0, low_open=True, units='deg/s'))),
        cycles=positive_int('cycles', doc.get('cycles', _DEFAULTS['cycles'])),
        duration=(None if doc.get('duration_s') is None else
                  check_range('duration_s', doc['duration_s'], 0.0, low_open=True, units='s')),
        stop_x=(None if doc.get('stop_x') is None else check_range('stop_x', doc['stop_x'],
                                                                   units='m')),
        schedule=tuple(schedule),
        zones=zones,
        strategy=str(doc.get('strategy', _DEFAULTS['strategy'])),
        strategy_params=dict(doc.get('strategy_params') or {}),
        mu_s_choices=tuple(check_mu(f'mu_s_choices[{i}]', v)
                           for i, v in enumerate(doc.get('mu_s_choices') or ())),
    )
    make_strategy(scenario.strategy, **strategy_kwargs(scenario))   # fail early
    if mu_s is not None:
        if not scenario.uniform:
            raise ValueError(f'--mu-s applies to a uniform ground; scenario '
                             f'{scenario.name!r} sets its own friction')
        scenario = replace(scenario, mu_s=check_mu('--mu-s', mu_s))
    return scenario


def positive_int(name: str, value) -> int:
    """``value`` if it is an integer >= 1; ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f'{name} = {value!r} is not allowed: must be an integer >= 1')
    return value


def strategy_kwargs(scenario: Scenario) -> dict:
    """Return the scenario's strategy parameters, its start ω and an ω floor filled in."""
    kwargs = dict(scenario.strategy_params)
    kwargs.setdefault('omega_start', scenario.omega_start)
    kwargs.setdefault('omega_min', min(ADAPTATION.row('omega_min').default,
                                       scenario.omega_start))
    return kwargs


def build_strategy(scenario: Scenario, **overrides) -> Strategy:
    """Make the scenario's strategy (``overrides`` replace its parameters)."""
    kwargs = strategy_kwargs(scenario)
    kwargs.update(overrides)
    name = kwargs.pop('name', scenario.strategy)
    return make_strategy(name, **kwargs)
