"""``snake-adapt``: the ground-adaptive gait in closed loop on a named scenario.

    snake-adapt --scenario constant|step|patches [--mu-s X] --engine model|ros --out DIR
                [--params FILE.yaml] [--cycles N] [--noise-pp SIGMA --seed S]
                [--strategy NAME] [--domain-id ID]

Scenarios are YAML files ``config/scenarios/NAME.yaml`` (or a path to such a file):

- ``constant``: uniform ground, μ_s from ``--mu-s`` (the documented cases 0.2, 0.6, 1.0;
  default 0.6), ω from 20°/s;
- ``step``: μ_s 0.8 → 0.3 → 0.9 at set sim times, changed through the simulator's
  ``mu_s``/``mu_k`` (``SnakeSimulation.set_robot`` on the model, a SetParameters call on
  ``snake_simulator`` as ``ros2 param set`` would on ROS);
- ``patches``: zones of μ_s 0.8 | 0.3 | 0.9 along world x (``friction_zones.*``).

μ_k = ``mu_k_ratio`` μ_s throughout (0.8, as the paper).  The robot starts at rest
with its nose at the origin, rotated so that it crawls toward +x: head-first motion
runs along −x_1 of F_1 and, for K_n = 1, along the chord from the tail to the nose,
so the start pose turns that chord onto +x (see ``crawl_pose``).

``--engine model`` runs the loop on ``SnakeSimulation`` + ``SerpenoidGait`` + the
gait's phase integral (``OmegaSchedule``) one undulation cycle at a time, as the nodes
do: a new ω is reached by the gait's smoothstep ramp of ``omega_ramp_time`` starting
``omega_lead_time`` after the command, and a cycle (2π of phase at the new ω) starts
when the ramp ends; the strategy sees every cycle
and judges the settle cycles itself.  ``--engine ros`` starts the installed
``simulator`` (paused until the others listen), ``gait`` and ``adaptation``
executables, with ``real_time_factor`` 5 (``--real-time-factor``), and records
``slip_factor``, ``gait/omega``, ``gait/omega_cmd``, ``odom`` and ``com``.

The summary and the dashed lines of the figure give the sweep's ω_sep by the ``steady``
protocol (``REFERENCE_PROTOCOL``) on a 2 % grid: the closed loop runs the gait cycle after
cycle, so the slip it meets is the steady one.  The ``rest`` protocol still has the start
from rest in its measured cycle, and its ω_sep comes out about 28 % lower.

Writes DIR/adapt.csv (one row per cycle, header ``CSV_COLUMNS``) and DIR/adapt.png.
Progress on stderr; a summary per ground segment on stdout.  No rclpy at import.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from dataclasses import dataclass, field, replace
from typing import Callable, Optional, Sequence

import numpy as np
import yaml

from ..model.dynamics import SnakeSimulation, module_frames
from ..model.gait import OmegaSchedule, SerpenoidGait
from ..model.measures import slip_factor
from ..model.params import (FrictionZones, GaitParams, RobotParams, check_range, gait_params_from,
                            load_param_file, robot_params_from)
from ..control.strategy import CycleMeasurement, Strategy, make_strategy

CSV_COLUMNS = ["time_s", "omega_rad_s", "celerity_m_s", "v1x_m_s", "slip_percent",
               "mu_s_head", "state"]
SCENARIOS = ("constant", "step", "patches")
DEFAULT_DT = 1.0e-3            # s, the simulator node's default step
DEFAULT_RAMP_TIME = 0.1        # s, the gait node's default omega_ramp_time
DEFAULT_LEAD_TIME = 0.2        # s, the gait node's default omega_lead_time
REFERENCE_PROTOCOL = "steady"   # sweep protocol of the reference ω_sep


# ------------------------------------------------------------------- scenarios


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run: ground, start, length and strategy."""

    name: str
    description: str = ""
    mu_s: float = 0.6                        # uniform μ_s at t = 0
    mu_k_ratio: float = 0.8                  # μ_k = ratio μ_s
    omega_start: float = math.radians(20.0)  # rad/s
    cycles: int = 40                         # most cycles to run
    duration: Optional[float] = None         # s of sim time; stop after the cycle past it
    stop_x: Optional[float] = None           # m; stop after the cycle the head passes it
    schedule: tuple = ()                     # ((time_s, mu_s), ...) set through the parameter
    zones: FrictionZones = field(default_factory=FrictionZones)
    strategy: str = "ground_adaptive"
    strategy_params: dict = field(default_factory=dict)
    mu_s_choices: tuple = ()                 # documented --mu-s values (constant)

    @property
    def uniform(self) -> bool:
        """No schedule and no zones: one μ for the whole run."""
        return not self.schedule and self.zones.is_uniform

    def mu_k(self, mu_s: float) -> float:
        return self.mu_k_ratio * mu_s

    def course_mu_s(self) -> list[float]:
        """Every μ_s the robot meets on the course."""
        if not self.zones.is_uniform:
            return list(self.zones.mu_s)
        return [self.mu_s] + [mu for _, mu in self.schedule]


def scenario_dirs() -> list[str]:
    """config/scenarios of the installed share directory (if any), then of the source tree."""
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(os.path.join(get_package_share_directory("snake_ros"), "config",
                                 "scenarios"))
    except (ImportError, LookupError, OSError):   # no ament index, or not installed
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    dirs.append(os.path.join(source_root, "config", "scenarios"))
    return dirs


def scenario_path(name: str) -> str:
    """Path of scenario ``name`` (a file path is returned as it is)."""
    if name.endswith((".yaml", ".yml")) or os.sep in name:
        return name
    candidates = [os.path.join(d, f"{name}.yaml") for d in scenario_dirs()]
    return next((path for path in candidates if os.path.isfile(path)), candidates[-1])


def load_scenario(name: str, mu_s: Optional[float] = None) -> Scenario:
    """Read and check a scenario; ``mu_s`` replaces the uniform μ_s (constant only)."""
    path = scenario_path(name)
    try:
        with open(path, encoding="utf-8") as stream:
            doc = yaml.safe_load(stream) or {}
    except OSError as error:
        raise ValueError(f"scenario {name!r}: {path} cannot be read ({error.strerror}); "
                         f"known scenarios: {', '.join(SCENARIOS)}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"scenario {name!r}: {path} is not valid YAML: {error}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"scenario {name!r}: {path} must be a mapping")
    known = {"name", "description", "mu_s", "mu_k_ratio", "omega_start_deg_s", "cycles",
             "duration_s", "stop_x", "schedule", "zones", "strategy", "strategy_params",
             "mu_s_choices"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise ValueError(f"scenario {name!r}: unknown keys {unknown}; allowed: {sorted(known)}")
    ratio = check_range("mu_k_ratio", doc.get("mu_k_ratio", 0.8), 0.0, 1.0)
    schedule = []
    for i, item in enumerate(doc.get("schedule") or ()):
        if not isinstance(item, dict) or set(item) != {"time_s", "mu_s"}:
            raise ValueError(f"scenario {name!r}: schedule[{i}] = {item!r} must be "
                             "{time_s: s, mu_s: value}")
        time_s = check_range(f"schedule[{i}].time_s", item["time_s"], 0.0, low_open=True,
                             units="s")
        if schedule and time_s <= schedule[-1][0]:
            raise ValueError(f"scenario {name!r}: schedule times must increase "
                             f"(schedule[{i}].time_s = {time_s})")
        schedule.append((time_s, check_range(f"schedule[{i}].mu_s", item["mu_s"], 0.0)))
    zones_doc = doc.get("zones") or {}
    zones = FrictionZones()
    if zones_doc:
        if set(zones_doc) - {"x_bounds", "mu_s"}:
            raise ValueError(f"scenario {name!r}: zones takes x_bounds and mu_s "
                             "(mu_k = mu_k_ratio mu_s)")
        zone_mu = [float(v) for v in zones_doc.get("mu_s", ())]
        zones = FrictionZones(tuple(zones_doc.get("x_bounds", ())), tuple(zone_mu),
                              tuple(ratio * v for v in zone_mu))
    scenario = Scenario(
        name=str(doc.get("name", name)),
        description=str(doc.get("description", "")),
        mu_s=check_range("mu_s", doc.get("mu_s", 0.6), 0.0),
        mu_k_ratio=ratio,
        omega_start=math.radians(check_range("omega_start_deg_s",
                                             doc.get("omega_start_deg_s", 20.0), 0.0,
                                             low_open=True, units="deg/s")),
        cycles=_positive_int("cycles", doc.get("cycles", 40)),
        duration=(None if doc.get("duration_s") is None else
                  check_range("duration_s", doc["duration_s"], 0.0, low_open=True, units="s")),
        stop_x=(None if doc.get("stop_x") is None else check_range("stop_x", doc["stop_x"],
                                                                   units="m")),
        schedule=tuple(schedule),
        zones=zones,
        strategy=str(doc.get("strategy", "ground_adaptive")),
        strategy_params=dict(doc.get("strategy_params") or {}),
        mu_s_choices=tuple(float(v) for v in doc.get("mu_s_choices") or ()),
    )
    make_strategy(scenario.strategy, **_strategy_kwargs(scenario))   # fail early
    if mu_s is not None:
        if not scenario.uniform:
            raise ValueError(f"--mu-s applies to a uniform ground; scenario "
                             f"{scenario.name!r} sets its own friction")
        scenario = replace(scenario, mu_s=check_range("--mu-s", mu_s, 0.0))
    return scenario


def _positive_int(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} = {value!r} is not allowed: must be an integer >= 1")
    return value


def _strategy_kwargs(scenario: Scenario) -> dict:
    kwargs = dict(scenario.strategy_params)
    kwargs.setdefault("omega_start", scenario.omega_start)
    kwargs.setdefault("omega_min", min(math.radians(20.0), scenario.omega_start))
    return kwargs


def build_strategy(scenario: Scenario, **overrides) -> Strategy:
    """The scenario's strategy (``overrides`` replace its parameters)."""
    kwargs = _strategy_kwargs(scenario)
    kwargs.update(overrides)
    name = kwargs.pop("name", scenario.strategy)
    return make_strategy(name, **kwargs)


# -------------------------------------------------------------------- results


@dataclass(frozen=True)
class CycleRow:
    """One undulation cycle of a closed-loop run."""

    time_s: float          # end of the cycle, s
    omega_rad_s: float     # ω during the cycle
    celerity_m_s: float    # c = ω/k
    v1x_m_s: float         # cycle-mean forward head speed (+ = head-first), m/s
    slip_percent: float    # Eq. 21
    mu_s_head: float       # μ_s under the head wheel at the end of the cycle
    state: str             # strategy state in force during the cycle
    t_start: float = math.nan     # start of the cycle, s
    com_speed: float = math.nan   # D/T of the cycle (Eqs. 29-30), m/s
    head_x: float = math.nan      # world x of the head wheel at the end, m
    next_omega: float = math.nan  # the strategy's ω for the next cycle
    next_state: str = ""          # and its state


def crawl_pose(robot: RobotParams, gait: GaitParams, heading: float = 0.0):
    """Head pose (x, y, θ_1) at phase 0 that makes the robot crawl along ``heading``.

    Head-first, the robot moves along the chord from the tail end to the nose (one
    full wave on the body for K_n = 1), so θ_1 turns that chord onto ``heading``.
    """
    serpenoid = SerpenoidGait(robot, gait)
    q0, _, _ = serpenoid.joint_motion(0.0, gait.omega)
    origins, headings, _ = module_frames((0.0, 0.0, 0.0), q0, robot.module_length,
                                         robot.contact_offset)
    tail = origins[-1] + robot.module_length * np.array([math.cos(headings[-1]),
                                                         math.sin(headings[-1])])
    chord = origins[0] - tail
    theta = heading - math.atan2(chord[1], chord[0])
    return (0.0, 0.0, math.atan2(math.sin(theta), math.cos(theta)))


def run_model(scenario: Scenario, robot: RobotParams | None = None,
              gait: GaitParams | None = None, strategy: Strategy | None = None,
              dt: float = DEFAULT_DT, ramp_time: float = DEFAULT_RAMP_TIME,
              lead_time: float = DEFAULT_LEAD_TIME, cycles: Optional[int] = None,
              progress: bool = False,
              measurement_hook: Optional[Callable] = None,
              rows: Optional[list] = None, bag=None) -> list[CycleRow]:
    """Closed loop on the model, one cycle at a time.

    After each cycle the strategy's ω is commanded as the gait node does it: a
    smoothstep ramp of ``ramp_time`` starting ``lead_time`` after the command
    (``gait.OmegaSchedule``); the next cycle, 2π of phase at the new ω, starts when
    the ramp ends, as the adaptation node starts a fresh cycle at each change of the
    ω in use.  ``measurement_hook(measurement) -> measurement`` may alter what the
    strategy sees.  Each finished cycle is appended to ``rows`` (a new list by default)
    at once, so that a caller interrupted mid-run keeps the cycles that finished.
    ``bag`` (adapt_bag.ModelBagRecorder) records the run's topics.
    """
    robot = (robot or RobotParams()).replace(mu_s=scenario.mu_s,
                                             mu_k=scenario.mu_k(scenario.mu_s))
    gait = gait or GaitParams()
    strategy = strategy or build_strategy(scenario)
    serpenoid = SerpenoidGait(robot, gait)
    omega = strategy.reset(scenario.omega_start).omega
    sim = SnakeSimulation(robot, scenario.zones, dt)
    q0, qd0, _ = serpenoid.joint_motion(0.0, omega)
    sim.reset(q0, qd0, pose=crawl_pose(robot, gait))
    omegas = OmegaSchedule(omega, sim.t)
    schedule = list(scenario.schedule)
    state = strategy.state
    # steps from a command to the end of its ramp (not measured)
    change_steps = int(math.ceil((lead_time + ramp_time) / dt - 1e-9))
    total = cycles or scenario.cycles
    bar = _progress_bar(total, progress, scenario.name)
    rows = [] if rows is None else rows

    def advance(count):
        times = sim.t + dt * np.arange(1, count + 1)
        phase, omega_now, omega_dot = omegas.sample(times)
        q, qd, qdd = serpenoid.joint_motion(phase, omega_now, omega_dot)   # Eqs. 16-18
        speeds = []
        start = 0
        while start < count:
            stop = count
            if schedule:
                # step n of this call ends at sim.t + n dt; a change applies from its time on
                to_change = math.ceil((schedule[0][0] - sim.t) / dt - 1e-6)
                stop = min(count, start + max(to_change, 0))
            if stop > start:
                record = sim.advance(q[start:stop], qd[start:stop], qdd[start:stop])
                speeds.append(-record.eta[:, 0])
                if bag is not None:
                    bag.steps(record, q[start:stop], qd[start:stop], qdd[start:stop],
                              np.broadcast_to(omega_now, (count,))[start:stop], sim.robot)
            while schedule and sim.t >= schedule[0][0] - 1e-6 * dt:
                _, mu = schedule.pop(0)
                sim.set_robot(sim.robot.replace(mu_s=mu, mu_k=scenario.mu_k(mu)))
            start = stop
        return np.concatenate(speeds) if speeds else np.empty(0)

    for _ in range(total):
        if omega != omegas.target:
            omegas.command(sim.t, omega, ramp_time, lead_time)
            advance(max(change_steps, 1))
        steps = max(8, int(round(2.0 * math.pi / (omega * dt))))
        t_start = sim.t
        com_start = sim.com()
        v_start = -sim.eta[0]
        speeds = np.concatenate(([v_start], advance(steps)))
        mean_forward = float(np.sum(speeds[1:] + speeds[:-1]) / (2.0 * steps))
        period = steps * dt
        celerity = serpenoid.celerity(omega)
        measurement = CycleMeasurement(sim.t, omega, celerity, mean_forward)
        seen = measurement_hook(measurement) if measurement_hook else measurement
        decision = strategy.update(seen)
        head_x = float(sim.module_centres()[0, 0])
        mu_head = (sim.zones.lookup(head_x)[0] if not sim.zones.is_uniform
                   else sim.robot.mu_s)
        rows.append(CycleRow(
            time_s=sim.t, omega_rad_s=omega, celerity_m_s=celerity, v1x_m_s=mean_forward,
            slip_percent=slip_factor(celerity, mean_forward), mu_s_head=mu_head,
            state=state, t_start=t_start,
            com_speed=float(np.hypot(*(sim.com() - com_start))) / period,
            head_x=head_x, next_omega=decision.omega, next_state=decision.state))
        if bag is not None:
            bag.cycle(sim.t, rows[-1].slip_percent)
        bar.update(1)
        omega, state = decision.omega, decision.state
        if _finished(scenario, sim.t, head_x):
            break
    bar.close()
    return rows


def noise_hook(sigma_pp: float, seed: int = 0) -> Optional[Callable]:
    """A measurement_hook adding N(0, sigma_pp²) percentage points to the slip."""
    if not sigma_pp:
        return None
    rng = np.random.default_rng(seed)

    def hook(m: CycleMeasurement) -> CycleMeasurement:
        return replace(m, v1x=m.v1x - m.celerity * rng.normal(0.0, sigma_pp) / 100.0)
    return hook


def _finished(scenario: Scenario, t: float, head_x: float) -> bool:
    if scenario.duration is not None and t >= scenario.duration:
        return True
    return scenario.stop_x is not None and head_x >= scenario.stop_x


def _progress_bar(total: int, enabled: bool, name: str):
    if enabled:
        try:
            from tqdm import tqdm
            return tqdm(total=total, desc=f"adapt {name}", unit="cycle", file=sys.stderr,
                        dynamic_ncols=True)
        except ImportError:  # tqdm is a declared dependency; stay silent without it
            pass

    class _Silent:
        def update(self, n):
            pass

        def close(self):
            pass
    return _Silent()


# ---------------------------------------------------------------- ROS engine

ROS_NODES = ("simulator", "gait", "adaptation")
# Sim time per wall time of the ros engine.  At 0 (as fast as the simulator can) the
# Python gait and adaptation nodes fall behind it on a loaded 2-core machine: the
# adaptation node then drops odom samples and restarts cycles, and the measured
# slip is wrong.  At 5 nothing is lost and a scenario still runs in seconds.
ROS_REAL_TIME_FACTOR = 5.0
NODE_STOP_TIMEOUT = 15.0      # s wall for a node to exit after SIGINT


def installed_executable(name: str) -> str:
    """lib/snake_ros/<name> under the install prefix ament_index reports for snake_ros."""
    from ament_index_python.packages import get_package_prefix
    try:
        prefix = get_package_prefix("snake_ros")
    except (LookupError, OSError) as error:
        raise RuntimeError(f"--engine ros needs the installed package (colcon build, then "
                           f"source install/local_setup.bash): {error}") from None
    path = os.path.join(prefix, "lib", "snake_ros", name)
    if not os.access(path, os.X_OK):
        raise RuntimeError(f"{path} is not an installed executable of snake_ros")
    return path


def ros_parameters(scenario: Scenario, robot: RobotParams, gait: GaitParams,
                   real_time_factor: float = ROS_REAL_TIME_FACTOR,
                   horizon: float = 4.0) -> dict:
    """The scenario as a ROS 2 parameter file (on top of config/snake.yaml)."""
    robot = robot.replace(mu_s=scenario.mu_s, mu_k=scenario.mu_k(scenario.mu_s))
    x, y, theta = crawl_pose(robot, gait)
    yaw = theta + math.pi                   # head_link = F_1 turned by π about z
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    zones = scenario.zones
    kwargs = _strategy_kwargs(scenario)
    return {
        "snake_simulator": {"ros__parameters": {
            "mu_s": float(robot.mu_s), "mu_k": float(robot.mu_k),
            "friction_zones": {"x_bounds": [float(v) for v in zones.x_bounds],
                               "mu_s": [float(v) for v in zones.mu_s],
                               "mu_k": [float(v) for v in zones.mu_k]},
            "initial_x": float(x), "initial_y": float(y), "initial_yaw": float(yaw),
            "real_time_factor": float(real_time_factor), "publish_clock": True}},
        "snake_gait": {"ros__parameters": {
            "use_sim_time": True, "omega": float(scenario.omega_start),
            "horizon": float(horizon)}},
        "snake_adaptation": {"ros__parameters": {
            "use_sim_time": True, "enabled": True, "strategy": scenario.strategy,
            "omega_start": float(kwargs["omega_start"]),
            "omega_min": float(kwargs["omega_min"]),
            # sim seconds without gait/omega before it drops the cycle in progress; the
            # default 1 s is 0.2 s of wall time at real_time_factor 5, less than a
            # scheduling hiccup on a loaded machine
            "gait_timeout": 5.0,
            # the controller judges its settle cycles itself (strategy.handles_settling)
            "settle_cycles": 0 if getattr(build_strategy(scenario), "handles_settling",
                                          False) else 1}},
    }


class _NodeProcess:
    """One installed executable as a child process with its own log file."""

    def __init__(self, name: str, params_files: Sequence[str], env: dict, log_dir: str):
        import subprocess
        self.name = name
        self.log_path = os.path.join(log_dir, f"{name}.log")
        self._log = open(self.log_path, "wb")
        command = [installed_executable(name), "--ros-args"]
        for path in params_files:
            command += ["--params-file", path]
        self.process = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL,
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        start_new_session=True)

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> int:
        """SIGINT, then SIGTERM, then SIGKILL; the exit code."""
        import signal
        import subprocess
        for sig, wait in ((signal.SIGINT, NODE_STOP_TIMEOUT), (signal.SIGTERM, 5.0),
                          (signal.SIGKILL, 5.0)):
            if self.process.poll() is not None:
                break
            try:
                self.process.send_signal(sig)
                self.process.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
            except ProcessLookupError:
                break
        code = self.process.wait()
        self._log.close()
        return code

    def output(self, tail: int = 3000) -> str:
        try:
            with open(self.log_path, "r", errors="replace") as stream:
                return stream.read()[-tail:]
        except OSError:
            return ""


def _pick_domain() -> tuple:
    """(domain id, context manager holding it) from domain_coordinator when it is there."""
    try:
        from domain_coordinator import domain_id
        holder = domain_id()
        return int(holder.__enter__()), holder
    except ImportError:
        return int(os.environ.get("ROS_DOMAIN_ID", "42")), None


def run_ros(scenario: Scenario, params_path: Optional[str] = None, cycles: Optional[int] = None,
            domain: Optional[int] = None, real_time_factor: float = ROS_REAL_TIME_FACTOR,
            progress: bool = False, timeout: float = 900.0,
            info: Optional[dict] = None, rows: Optional[list] = None,
            bag: Optional[str] = None,
            bag_custom_data: Optional[dict] = None) -> list[CycleRow]:
    """Closed loop through the installed simulator, gait and adaptation executables.

    The adaptation node runs the scenario's strategy; one row per ``slip_factor`` it
    publishes (one per cycle it judges, ``settle_cycles`` 0).  ω is the one in use
    (``gait/omega``), c = ω/k, v1x = c (1 − ε/100), time and head position from the
    latest ``odom`` (so the time is that of the cycle's end to within the latency of
    the recorder).  The state column comes from a twin of the node's strategy fed the
    same cycles; ``info['command_mismatches']`` counts the node's ``gait/omega_cmd``
    that differ from the twin's (0 when both run the same controller).  ``step``
    changes μ through SetParameters on ``snake_simulator`` (one parameter per call, as
    ``ros2 param set``, in the order that keeps μ_k ≤ μ_s).  Wall-clock ``timeout`` (s).
    Each cycle is appended to ``rows`` (a new list by default) as it is recorded, so an
    interrupted caller keeps what finished.  The three nodes are stopped whatever
    happens (an exception, a stop signal raised as ``stop_signals.Stopped``); they also
    get SIGTERM if this process dies (``stop_signals.child_environment``).
    ``bag``: a directory (must not exist) that the installed ``recorder`` fills with every
    topic, with ``bag_custom_data`` in its metadata.
    """
    import tempfile
    import time

    from ..model.params import default_config_path

    if scenario.strategy_params:
        raise ValueError("--engine ros: the adaptation node takes only omega_start, "
                         "omega_min and omega_max; the scenario's strategy_params "
                         f"{scenario.strategy_params} cannot reach it")
    params_path = params_path or default_config_path()
    values = load_param_file(params_path)
    robot, gait = robot_params_from(values), gait_params_from(values)
    serpenoid = SerpenoidGait(robot, gait)
    total = cycles or scenario.cycles
    holder = None
    if domain is None:
        domain, holder = _pick_domain()
    info = {} if info is None else info
    info.update(domain=domain, command_mismatches=0, param_sets=[])
    processes = []
    log_dir = tempfile.mkdtemp(prefix="snake_adapt_ros_")
    info["log_dir"] = log_dir
    overrides = os.path.join(log_dir, "scenario.yaml")
    with open(overrides, "w", encoding="utf-8") as stream:
        yaml.safe_dump(ros_parameters(scenario, robot, gait, real_time_factor), stream)
    from ..nodes.stop_signals import child_environment
    # the nodes get SIGTERM if this process dies, even by SIGKILL
    env = dict(child_environment(), ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)
    import rclpy
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from ..nodes.qos import STATE_QOS
    from ..nodes.ros_common import to_seconds

    # Every reading and command, none dropped while this process is busy.
    keep_all = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    # This recorder stays on loopback like the nodes it starts (set before rclpy.init).
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = None
    bar = _progress_bar(total, progress, f"{scenario.name} (ros)")
    rows = [] if rows is None else rows
    try:
        node = rclpy.create_node("snake_adapt_recorder", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        twin = build_strategy(scenario)
        twin.reset(scenario.omega_start)
        live = {"omega": None, "seen": set(), "t": None, "x": 0.0}
        robot_mu = {"mu": scenario.mu_s}
        com = []                       # (t, x, y) of the robot CoM
        commands = []                  # gait/omega_cmd data, in order

        def on_slip(msg):
            if live["omega"] is None or live["t"] is None or len(rows) >= total:
                return
            # The node judged the cycle at the ω the gait reported; that is the twin's
            # command once the gait has shown it (the gait ramps to it exactly).
            omega = twin.omega if twin.omega in live["seen"] else live["omega"]
            celerity = serpenoid.celerity(omega)                        # Eq. 13
            slip = float(msg.data)
            v1x = celerity * (1.0 - slip / 100.0)                       # Eq. 21 inverted
            state = twin.state
            decision = twin.update(CycleMeasurement(live["t"], omega, celerity, v1x))
            if decision.omega != omega:
                live["seen"] = set()
            head_x = live["x"]
            mu_head = (scenario.zones.lookup(head_x)[0] if not scenario.zones.is_uniform
                       else robot_mu["mu"])
            rows.append(CycleRow(
                time_s=live["t"], omega_rad_s=omega, celerity_m_s=celerity, v1x_m_s=v1x,
                slip_percent=slip, mu_s_head=mu_head, state=state,
                t_start=live["t"] - 2.0 * math.pi / omega, com_speed=math.nan,
                head_x=head_x, next_omega=decision.omega, next_state=decision.state))
            bar.update(1)

        def on_omega(msg):
            live["omega"] = msg.data
            live["seen"].add(msg.data)

        def on_odom(msg):
            pose = msg.pose.pose
            yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
            # head wheel G_1 = P_1 + L_c x_1; x_1 points backwards from head_link
            live["x"] = pose.position.x - robot.contact_offset * math.cos(yaw)
            live["t"] = to_seconds(msg.header.stamp)

        # slip_factor first: the executor serves it before a gait/omega that came later
        node.create_subscription(Float64, "slip_factor", on_slip, keep_all)
        node.create_subscription(Float64, "gait/omega", on_omega, keep_all)
        node.create_subscription(Float64, "gait/omega_cmd", lambda m: commands.append(m.data),
                                 keep_all)
        node.create_subscription(Odometry, "odom", on_odom, STATE_QOS)
        node.create_subscription(
            PointStamped, "com",
            lambda m: com.append((to_seconds(m.header.stamp), m.point.x, m.point.y)),
            keep_all)
        # The simulator first, paused; then the gait and the adaptation.  Physics starts
        # once everyone listens, so no cycle and no reading goes unrecorded.
        deadline = time.monotonic() + timeout
        recorders = 0
        if bag is not None:
            from .adapt_bag import KEY
            recorder_yaml = os.path.join(log_dir, "recorder.yaml")
            with open(recorder_yaml, "w", encoding="utf-8") as stream:
                yaml.safe_dump({"snake_recorder": {"ros__parameters": {
                    "use_sim_time": True, "output": os.path.abspath(bag),
                    "custom_data": [f"{KEY}{k}={v}" for k, v in
                                    (bag_custom_data or {}).items()] or [""]}}}, stream)
            processes.append(_NodeProcess("recorder", [recorder_yaml], env, log_dir))
            recorders = 1
        processes.append(_NodeProcess("simulator", [params_path, overrides], env, log_dir))
        _call_empty(node, executor, "pause_physics", deadline, processes)
        for name in ("gait", "adaptation"):
            processes.append(_NodeProcess(name, [params_path, overrides], env, log_dir))
        _spin_until(executor, lambda: node.count_subscribers("odom") >= 2 + recorders
                    and node.count_subscribers("gait/omega") >= 2 + recorders
                    and node.count_subscribers("joint_states") >= recorders
                    and node.count_publishers("gait/omega") >= 1
                    and node.count_subscribers("gait/omega_cmd") >= 2
                    and node.count_publishers("slip_factor") >= 1,
                    deadline, processes, "the gait and adaptation nodes")
        _call_empty(node, executor, "unpause_physics", deadline, processes)
        schedule = list(scenario.schedule)
        parameters = AsyncParameterClient(node, "snake_simulator")
        pending = None                 # [future, [(name, value), ...], mu_s]
        while len(rows) < total and not (rows and _finished(scenario, rows[-1].time_s,
                                                            rows[-1].head_x)):
            if time.monotonic() > deadline:
                raise RuntimeError(f"--engine ros: {len(rows)} of {total} cycles after "
                                   f"{timeout:.0f} s wall; logs in {log_dir}")
            _check_alive(processes)
            executor.spin_once(timeout_sec=0.05)
            now = live["t"]
            # μ changes at their sim times, through the simulator's parameters
            if pending is None and schedule and now is not None and now >= schedule[0][0]:
                _, mu = schedule.pop(0)
                order = [("mu_k", scenario.mu_k(mu)), ("mu_s", mu)] if mu < robot_mu["mu"] \
                    else [("mu_s", mu), ("mu_k", scenario.mu_k(mu))]
                pending = [None, order, mu]
            if pending is not None:
                future, order, mu = pending
                if future is None:
                    if not parameters.wait_for_services(timeout_sec=5.0):
                        raise RuntimeError("snake_simulator offers no parameter services")
                    name, value = order[0]
                    pending[0] = parameters.set_parameters(
                        [Parameter(name, value=float(value))])
                elif future.done():
                    result = future.result().results[0]
                    if not result.successful:
                        raise RuntimeError(f"snake_simulator refused {order[0]}: "
                                           f"{result.reason}")
                    order.pop(0)
                    pending[0] = None
                    if not order:
                        info["param_sets"].append((live["t"], mu))
                        robot_mu["mu"] = mu
                        pending = None
        # the node's commands against its twin's
        spin_end = time.monotonic() + 2.0
        while time.monotonic() < spin_end and len(_distinct(commands)) < len(
                _distinct([scenario.omega_start] + [r.next_omega for r in rows])):
            executor.spin_once(timeout_sec=0.05)
        distinct = _distinct(commands)
        wanted = _distinct([scenario.omega_start] + [r.next_omega for r in rows])
        info["command_mismatches"] = sum(1 for a, b in zip(distinct, wanted)
                                         if abs(a - b) > 1e-9 * b)
        info["commands"] = distinct
        rows[:] = [replace(r, com_speed=_com_speed(com, r.t_start, r.time_s)) for r in rows]
    finally:
        bar.close()
        # the simulator first: with its odom stream gone the others stop while idle
        # (the recorder last, so that it has everything the others sent)
        info["exit_codes"] = {proc.name: proc.stop() for proc in
                              sorted(processes, key=lambda proc: proc.name == "recorder")}
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        if holder is not None:
            holder.__exit__(None, None, None)
    return rows


def _check_alive(processes) -> None:
    for proc in processes:
        if not proc.alive():
            raise RuntimeError(f"--engine ros: {proc.name} exited with code "
                               f"{proc.process.returncode}:\n{proc.output()}")


def _spin_until(executor, predicate, deadline, processes, what: str) -> None:
    import time
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"--engine ros: timed out waiting for {what}")
        _check_alive(processes)
        executor.spin_once(timeout_sec=0.05)


def _call_empty(node, executor, service: str, deadline, processes) -> None:
    """Call a std_srvs/Empty service of the simulator and wait for the answer."""
    from std_srvs.srv import Empty
    client = node.create_client(Empty, service)
    try:
        _spin_until(executor, client.service_is_ready, deadline, processes, service)
        future = client.call_async(Empty.Request())
        _spin_until(executor, future.done, deadline, processes, f"{service} to answer")
    finally:
        node.destroy_client(client)


def _distinct(values):
    """``values`` without immediate repeats."""
    return [v for i, v in enumerate(values) if i == 0 or v != values[i - 1]]


def _com_speed(samples, t0: float, t1: float) -> float:
    """|CoM(t1) − CoM(t0)| / (t1 − t0) from stamped samples (nan if they do not cover it)."""
    if len(samples) < 2 or samples[0][0] > t0 or samples[-1][0] < t1 - 0.02:
        return math.nan
    times = np.array([s[0] for s in samples])
    xs = np.array([s[1] for s in samples])
    ys = np.array([s[2] for s in samples])
    x0, y0 = np.interp(t0, times, xs), np.interp(t0, times, ys)
    x1, y1 = np.interp(t1, times, xs), np.interp(t1, times, ys)
    return float(math.hypot(x1 - x0, y1 - y0) / (t1 - t0))


# ----------------------------------------------------------------- analysis


def reference_separations(robot: RobotParams, gait: GaitParams, mu_s_values,
                          mu_k_ratio: float, protocol: str = REFERENCE_PROTOCOL,
                          omega_deg: Optional[Sequence[float]] = None) -> dict:
    """ω_sep (rad/s) per μ_s by the sweep ``protocol`` on a fine grid (None: no plateau).

    The default grid is 20°/s (the plateau) and 2 % steps from 60 to 2000°/s.
    """
    from .sweep import run_sweep, separations
    grid = omega_deg if omega_deg is not None else default_reference_grid()
    points = run_sweep(robot, gait, sorted(set(mu_s_values)), mu_k_ratio, grid,
                       jobs=1, progress=False, protocol=protocol)
    return {sep.mu_s: (None if sep.omega_sep_deg_s is None else
                       math.radians(sep.omega_sep_deg_s)) for sep in separations(points)}


def default_reference_grid() -> list[float]:
    """20°/s, then 2 % steps from 60 to 2000°/s (deg/s)."""
    count = int(math.ceil(math.log(2000.0 / 60.0) / math.log(1.02))) + 1
    return [20.0] + list(np.geomspace(60.0, 2000.0, count))


def first_hold_index(rows: Sequence[CycleRow]) -> Optional[int]:
    """Index of the first cycle run in state 'holding' (None if never)."""
    return next((i for i, r in enumerate(rows) if r.state == "holding"), None)


def mean_com_speed(rows: Sequence[CycleRow]) -> float:
    """Σ D / Σ T over ``rows`` (m/s): the time-mean CoM speed of Eqs. 29-30."""
    distance = sum(r.com_speed * (r.time_s - r.t_start) for r in rows)
    duration = sum(r.time_s - r.t_start for r in rows)
    return distance / duration


def change_indices(scenario: Scenario, rows: Sequence[CycleRow]) -> list[int]:
    """Index of the first cycle that ends after each change of ground (schedule time, or
    the head entering a new zone)."""
    indices = []
    if scenario.schedule:
        for time_s, _ in scenario.schedule:
            index = next((i for i, r in enumerate(rows) if r.time_s > time_s), None)
            if index is not None:
                indices.append(index)
    elif not scenario.zones.is_uniform:
        for i in range(1, len(rows)):
            if rows[i].mu_s_head != rows[i - 1].mu_s_head:
                indices.append(i)
    return indices


# -------------------------------------------------------------------- output


def write_csv(path: str, rows: Sequence[CycleRow]) -> None:
    """DIR/adapt.csv, header CSV_COLUMNS, written atomically (output.write_csv_atomic:
    whole or absent), floats without float noise."""
    from .output import write_csv_atomic
    write_csv_atomic(path, CSV_COLUMNS, rows)


def read_csv(path: str) -> list[CycleRow]:
    """Rows of an adapt.csv (the CSV columns only)."""
    with open(path, newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        return [CycleRow(*(float(row[c]) for c in CSV_COLUMNS[:-1]), state=row["state"])
                for row in reader]


def plot(rows: Sequence[CycleRow], scenario: Scenario, path: str,
         separations: Optional[dict] = None, title: str = "") -> str:
    """ω (and c on the right-hand scale), speeds and slip against time, with the
    friction under the head as shaded bands."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    t = np.array([r.time_s for r in rows])
    t0 = np.array([r.t_start if math.isfinite(r.t_start) else r.time_s for r in rows])
    omega_deg = np.degrees([r.omega_rad_s for r in rows])
    wavenumber = rows[0].omega_rad_s / rows[0].celerity_m_s
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.4), dpi=110, sharex=True)
    mus = sorted(set(r.mu_s_head for r in rows))
    palette = plt.cm.YlOrBr(np.linspace(0.12, 0.62, max(len(mus), 2)))
    shade = {mu: palette[i] for i, mu in enumerate(mus)}
    bands = []   # contiguous runs of the same μ under the head: [start, end, μ]
    for i, r in enumerate(rows):
        if bands and bands[-1][2] == r.mu_s_head:
            bands[-1][1] = r.time_s
        else:
            bands.append([t0[i] if i == 0 else rows[i - 1].time_s, r.time_s, r.mu_s_head])
    for ax in axes:
        for start, end, mu in bands:
            ax.axvspan(start, end, color=shade[mu], alpha=0.5, lw=0)
        ax.grid(True, alpha=0.3)
    ax = axes[0]
    ax.step(t, omega_deg, where="pre", color="tab:blue", lw=1.6, label="$\\omega$ in use")
    if separations:
        labelled = False
        for start, end, mu in bands:
            sep = separations.get(mu)
            if sep is not None:
                ax.hlines(math.degrees(sep), start, end, colors="black", linestyles="--",
                          lw=1.0, label=None if labelled else
                          f"$\\omega_{{sep}}$ of that ground ({REFERENCE_PROTOCOL} sweep)")
                labelled = True
    top = max(omega_deg) * 1.12
    ax.set_ylim(0.0, top)
    for start, end, mu in bands:
        ax.text(0.5 * (start + end), 0.97 * top, f"$\\mu_s$ = {mu:g}", ha="center",
                va="top", fontsize=8)
    ax.set_ylabel("$\\omega$ (deg/s)")
    ax.secondary_yaxis("right", functions=(lambda w: np.radians(w) / wavenumber,
                                           lambda c: np.degrees(c * wavenumber))) \
        .set_ylabel("celerity $c = \\omega / k$ (m/s)")
    ax.legend(loc="center left", fontsize=8)
    ax = axes[1]
    ax.step(t, [r.celerity_m_s for r in rows], where="pre", color="tab:orange", lw=1.2,
            label="celerity $c$")
    ax.step(t, [r.v1x_m_s for r in rows], where="pre", color="tab:green", lw=1.6,
            label="speed of propulsion $V_{1x}$ (cycle mean)")
    if any(math.isfinite(r.com_speed) for r in rows):
        ax.plot(t, [r.com_speed for r in rows], ".", color="tab:purple", ms=3,
                label="CoM speed $D/T$")
    ax.set_ylabel("speed (m/s)")
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[2]
    slips = [r.slip_percent for r in rows]
    ax.step(t, slips, where="pre", color="tab:red", lw=1.4, label="slip factor (Eq. 21)")
    if len(rows) > 1:
        plateau = rows[1].slip_percent      # the second cycle at the start ω, as the sweep
        ax.axhline(plateau + 1.0, color="gray", lw=0.9, ls="--",
                   label=f"plateau + 1 pp ({plateau + 1.0:.2f} %)")
    ax.set_ylim(min(0.0, min(slips)) - 1.0, max(12.0, min(60.0, max(slips))) + 2.0)
    ax.set_ylabel("slip factor $\\varepsilon$ (%)")
    ax.set_xlabel("sim time (s)")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(color=shade[mu], alpha=0.5, label=f"ground $\\mu_s$ = {mu:g}")
                for mu in mus]
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.suptitle(title or f"snake-adapt {scenario.name}: {scenario.description}", fontsize=10)
    fig.tight_layout()
    from .output import savefig_atomic
    try:
        savefig_atomic(fig, path)
    finally:
        plt.close(fig)
    return path


def summary(scenario: Scenario, rows: Sequence[CycleRow], separations: dict) -> list[str]:
    """One line per ground segment: cycles to the first hold and the held ω."""
    lines = []
    bounds = [0] + change_indices(scenario, rows) + [len(rows)]
    for start, stop in zip(bounds[:-1], bounds[1:]):
        segment = rows[start:stop]
        if not segment:
            continue
        mu = segment[-1].mu_s_head
        held = [r.omega_rad_s for r in segment if r.state == "holding"]
        first = next((i for i, r in enumerate(segment) if r.state == "holding"), None)
        sep = separations.get(mu)
        text = f"mu_s = {mu:4.2f}: cycles {start}..{stop - 1}"
        if held:
            omega = float(np.median(held))
            text += (f", first hold after {first} cycles, held omega = "
                     f"{math.degrees(omega):6.1f} deg/s")
            if sep:
                text += f" ({100.0 * (omega / sep - 1.0):+.1f} % of omega_sep " \
                        f"({REFERENCE_PROTOCOL}) = " \
                        f"{math.degrees(sep):.1f} deg/s)"
        else:
            text += f", no hold (last state {segment[-1].state})"
        lines.append(text)
    return lines


# ----------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    from ..nodes.startup import OneLineArgumentParser
    parser = OneLineArgumentParser(
        prog="snake-adapt", description="Run the ground-adaptive gait in closed loop on a "
        "named scenario and write DIR/adapt.csv and DIR/adapt.png.")
    parser.add_argument("--scenario", default=None,
                        help=f"{', '.join(SCENARIOS)} (config/scenarios/NAME.yaml) or a path")
    parser.add_argument("--mu-s", type=float, default=None,
                        help="uniform static friction for 'constant' (documented: 0.2, 0.6, "
                        "1.0; default: the scenario's, 0.6)")
    parser.add_argument("--engine", choices=("model", "ros"), default="model",
                        help="model: the dynamics directly (fast); ros: the three installed "
                        "nodes (default model)")
    parser.add_argument("--out", default="adapt_out", help="output directory (default adapt_out)")
    parser.add_argument("--params", default=None,
                        help="ROS 2 parameter file for robot and gait (default: the package's "
                        "config/snake.yaml)")
    parser.add_argument("--cycles", type=int, default=None,
                        help="most cycles to run (default: the scenario's)")
    parser.add_argument("--noise-pp", type=float, default=0.0,
                        help="model engine: Gaussian noise (percentage points of slip) added "
                        "to what the strategy sees, to try its robustness (default 0)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of --noise-pp (default 0)")
    parser.add_argument("--real-time-factor", type=float, default=ROS_REAL_TIME_FACTOR,
                        help="ros engine: the simulator's real_time_factor (default "
                        f"{ROS_REAL_TIME_FACTOR:g}; 0 = as fast as it can, which on a loaded "
                        "machine outruns the gait and adaptation nodes)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ros engine: ROS_DOMAIN_ID (default: a free one from "
                        "domain_coordinator)")
    parser.add_argument("--strategy", default=None,
                        help="strategy name (default: the scenario's, ground_adaptive)")
    parser.add_argument("--no-reference", action="store_true",
                        help="skip the steady sweep that gives omega_sep for the figure and "
                        "summary")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--bag", metavar="DIR", default=None,
                        help="also record the run as a rosbag2 bag (MCAP) in DIR, which "
                        "must not exist")
    parser.add_argument("--from-bag", metavar="DIR", default=None,
                        help="no run: rebuild adapt.csv and adapt.png in --out from a bag "
                        "that snake-adapt --bag recorded (either engine)")
    return parser


def main(argv=None) -> int:
    """``snake-adapt``: check everything (``--out`` last of the checks), run, write
    DIR/adapt.csv and DIR/adapt.png atomically; or, with ``--from-bag``, rebuild them
    from a recorded bag.

    Every refusal is one line, exit code 2. A stop signal (``stop_signals.Stopped``,
    raised by the entry point's handlers) or Ctrl-C ends the run with one line: the
    cycles that finished are written (CSV and figure, without the reference sweep),
    the ROS engine's nodes are stopped, a bag being recorded is closed, and the exit
    code is 128 + the signal number (130 for Ctrl-C).
    """
    from ..nodes.stop_signals import Stopped

    rows: list[CycleRow] = []
    stage, scenario, out, title = "starting", None, None, ""
    try:
        from .output import OutputError, check_output_dir
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.from_bag is not None:
            from .adapt_bag import replay_main
            return replay_main(parser, args)
        if args.scenario is None:
            parser.error("--scenario is required (unless --from-bag)")
        try:
            scenario = load_scenario(args.scenario, args.mu_s)
            if args.strategy:
                scenario = replace(scenario, strategy=args.strategy)
                build_strategy(scenario)
            if args.cycles is not None:
                scenario = replace(scenario, cycles=_positive_int("--cycles", args.cycles))
            from ..model.params import default_config_path
            params = load_param_file(args.params or default_config_path())
            robot = robot_params_from(params)
            gait = gait_params_from(params)
            check_range("--noise-pp", args.noise_pp, 0.0, units="percentage points")
            dt = float(params.get("dt", DEFAULT_DT))
            ramp_time = float(params.get("omega_ramp_time", DEFAULT_RAMP_TIME))
            lead_time = float(params.get("omega_lead_time", DEFAULT_LEAD_TIME))
            if args.bag is not None:
                from ..nodes.bag import BagError, check_new_bag_dir
                try:
                    args.bag = check_new_bag_dir(args.bag, "--bag")
                except BagError as error:
                    raise ValueError(str(error)) from None
            # Last of the checks, so that refused input leaves no output directory behind.
            out = check_output_dir(args.out)
        except (OutputError, ValueError) as error:
            parser.error(str(error))
        title = (f"snake-adapt --scenario {scenario.name} --engine {args.engine}"
                 + (f" (mu_s = {scenario.mu_s:g})" if scenario.uniform else ""))
        stage = "running"
        if args.engine == "model":
            bag = None
            if args.bag is not None:
                from .adapt_bag import custom_data, ModelBagRecorder
                bag = ModelBagRecorder(args.bag, robot, SerpenoidGait(robot, gait),
                                       custom_data(args, "model"),
                                       publish_rate=float(params.get("publish_rate", 100.0)),
                                       gait_period=float(params.get("publish_period", 0.1)),
                                       dt=dt)
            try:
                run_model(scenario, robot, gait, dt=dt, ramp_time=ramp_time,
                          lead_time=lead_time, progress=not args.no_progress,
                          measurement_hook=noise_hook(args.noise_pp, args.seed), rows=rows,
                          bag=bag)
            finally:
                if bag is not None:
                    bag.close()
        else:
            try:
                custom = None
                if args.bag is not None:
                    from .adapt_bag import custom_data
                    custom = custom_data(args, "ros")
                run_ros(scenario, args.params, cycles=scenario.cycles, domain=args.domain_id,
                        real_time_factor=args.real_time_factor,
                        progress=not args.no_progress, rows=rows, bag=args.bag,
                        bag_custom_data=custom)
            except (RuntimeError, ValueError) as error:
                print(f"snake-adapt: {error}", file=sys.stderr)
                return 1
        if not rows:
            print("snake-adapt: no complete cycle was recorded", file=sys.stderr)
            return 1
        stage = "writing"
        write_csv(os.path.join(out, "adapt.csv"), rows)
        stage = "reference"
        seps = {} if args.no_reference else reference_separations(
            robot, gait, scenario.course_mu_s(), scenario.mu_k_ratio)
        stage = "writing"
        plot(rows, scenario, os.path.join(out, "adapt.png"), seps, title=title)
    except (Stopped, KeyboardInterrupt) as stop:
        return _stopped(stop, stage, rows, scenario, out, title)
    for line in summary(scenario, rows, seps):
        print(line)
    if len(rows) and first_hold_index(rows) is not None:
        tail = rows[first_hold_index(rows):]
        print(f"mean CoM speed from the first hold: {mean_com_speed(tail):.3f} m/s "
              f"over {len(tail)} cycles" if all(math.isfinite(r.com_speed) for r in tail)
              else f"{len(tail)} cycles from the first hold")
    print(f"wrote {len(rows)} cycles to {out}")
    return 0


def _stopped(stop, stage: str, rows, scenario, out, title: str) -> int:
    """After a stop signal or Ctrl-C: write the cycles that finished, say so in one line,
    return 128 + the signal number."""
    import signal as _signal
    signum = getattr(stop, "signum", int(_signal.SIGINT))
    name = _signal.Signals(signum).name
    written = ""
    if rows and out and scenario is not None and stage != "starting":
        try:
            write_csv(os.path.join(out, "adapt.csv"), rows)
            plot(rows, scenario, os.path.join(out, "adapt.png"), {},
                 title=f"{title} (stopped by {name} after {len(rows)} cycles)")
            written = f"; wrote the {len(rows)} cycles that finished to {out}"
        except (OSError, ValueError) as error:
            written = f"; could not write the {len(rows)} finished cycles ({error})"
    elif stage != "starting":
        written = "; no cycle had finished, nothing written"
    else:
        written = "; nothing was run or written"
    print(f"snake-adapt: stopped by {name} while {stage}{written}", file=sys.stderr)
    return 128 + signum


if __name__ == "__main__":
    sys.exit(main())
