"""
What the ROS engine sends the nodes and how it reads their topics back as cycles.

``ros_parameters`` turns a scenario into a parameter file for the simulator, gait and
adaptation nodes; ``CycleLog`` keeps what the engine's node receives (``slip_factor``,
``gait/omega``, ``gait/omega_cmd``, ``odom``, ``com``) and makes one CycleRow per cycle
the adaptation node judges.  No rclpy import (the callbacks take the messages).
"""

from __future__ import annotations

from dataclasses import replace
import math
import os
from typing import Optional

from .closed_loop import com_speed_between, crawl_pose, CycleRow
from .scenario import build_strategy, Scenario, strategy_kwargs
from ..control.strategy import CycleMeasurement
from ..model.gait import SerpenoidGait
from ..model.params import GaitParams, RobotParams

# Sim time per wall time of the ros engine.  At 0 (as fast as the simulator can) the
# Python gait and adaptation nodes fall behind it on a loaded 2-core machine: the
# adaptation node then drops odom samples and restarts cycles, and the measured
# slip is wrong.  At 5 nothing is lost and a scenario still runs in seconds.
ROS_REAL_TIME_FACTOR = 5.0


def ros_parameters(scenario: Scenario, robot: RobotParams, gait: GaitParams,
                   real_time_factor: float = ROS_REAL_TIME_FACTOR,
                   horizon: float = 4.0) -> dict:
    """Write the scenario as a ROS 2 parameter file (on top of config/snake.yaml)."""
    robot = robot.replace(mu_s=scenario.mu_s, mu_k=scenario.mu_k(scenario.mu_s))
    x, y, theta = crawl_pose(robot, gait)
    yaw = theta + math.pi                   # head_link = F_1 turned by π about z
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    zones = scenario.zones
    kwargs = strategy_kwargs(scenario)
    return {
        'snake_simulator': {'ros__parameters': {
            'mu_s': float(robot.mu_s), 'mu_k': float(robot.mu_k),
            'friction_zones': {'x_bounds': [float(v) for v in zones.x_bounds],
                               'mu_s': [float(v) for v in zones.mu_s],
                               'mu_k': [float(v) for v in zones.mu_k]},
            'initial_x': float(x), 'initial_y': float(y), 'initial_yaw': float(yaw),
            'real_time_factor': float(real_time_factor), 'publish_clock': True}},
        'snake_gait': {'ros__parameters': {
            'use_sim_time': True, 'omega': float(scenario.omega_start),
            'horizon': float(horizon)}},
        'snake_adaptation': {'ros__parameters': {
            'use_sim_time': True, 'enabled': True, 'strategy': scenario.strategy,
            'omega_start': float(kwargs['omega_start']),
            'omega_min': float(kwargs['omega_min']),
            # sim seconds without gait/omega before it drops the cycle in progress; the
            # default 1 s is 0.2 s of wall time at real_time_factor 5, less than a
            # scheduling hiccup on a loaded machine
            'gait_timeout': 5.0,
            # the controller judges its settle cycles itself (strategy.handles_settling)
            'settle_cycles': 0 if getattr(build_strategy(scenario), 'handles_settling',
                                          False) else 1}},
    }


def recorder_parameters(bag: str, custom_data: Optional[dict]) -> dict:
    """Parameter file of the ``recorder`` executable that writes the run to ``bag``."""
    from .adapt_bag import KEY
    return {'snake_recorder': {'ros__parameters': {
        'use_sim_time': True, 'output': os.path.abspath(bag),
        'custom_data': [f'{KEY}{k}={v}' for k, v in (custom_data or {}).items()] or ['']}}}


def distinct(values):
    """``values`` without immediate repeats."""
    return [v for i, v in enumerate(values) if i == 0 or v != values[i - 1]]


class CycleLog:
    """
    What the engine's node receives, turned into CycleRows as the adaptation node judges.

    One row per ``slip_factor``: ω is the one in use (``gait/omega``), c = ω/k,
    v1x = c (1 − ε/100), time and head position from the latest ``odom``, the winding
    angle from the latest ``gait/winding_angle``.  The state column comes from a twin of
    the node's strategy fed the same cycles (its CoM speed over the period that ends at
    the latest odom, not the node's exact cycle, so a twin that tunes the winding angle
    can drift from the node; ``winding_mismatches`` counts the rows where it had).
    """

    def __init__(self, scenario: Scenario, robot: RobotParams, serpenoid: SerpenoidGait,
                 rows: list, total: int, bar):
        self.scenario = scenario
        self.contact_offset = robot.contact_offset
        self.serpenoid = serpenoid
        self.rows = rows
        self.total = total
        self.bar = bar
        self.twin = build_strategy(scenario)
        self.twin.reset(scenario.omega_start)
        self.omega = None              # latest gait/omega
        self.seen = set()              # gait/omega values since the twin's last change
        self.t = None                  # sim time of the latest odom
        self.head_x = 0.0              # world x of the head wheel at the latest odom
        self.mu_s = scenario.mu_s      # the simulator's uniform μ_s
        self.com = []                  # (t, x, y) of the robot CoM
        self.commands = []             # gait/omega_cmd data, in order
        self.winding = None            # latest gait/winding_angle (rad)
        self.winding_mismatches = 0    # rows whose twin's winding angle was not the gait's

    def on_slip(self, msg) -> None:
        """One judged cycle."""
        if self.omega is None or self.t is None or len(self.rows) >= self.total:
            return
        # The node judged the cycle at the ω the gait reported; that is the twin's
        # command once the gait has shown it (the gait ramps to it exactly).
        omega = self.twin.omega if self.twin.omega in self.seen else self.omega
        celerity = self.serpenoid.celerity(omega)                       # Eq. 13
        slip = float(msg.data)
        v1x = celerity * (1.0 - slip / 100.0)                           # Eq. 21 inverted
        state = self.twin.state
        alpha = self.twin.winding_angle
        if self.winding is not None:
            if alpha is not None and abs(alpha - self.winding) > 1e-9:
                self.winding_mismatches += 1
            alpha = self.winding
        t_start = self.t - 2.0 * math.pi / omega
        decision = self.twin.update(CycleMeasurement(
            self.t, omega, celerity, v1x, com_speed=com_speed_between(self.com, t_start, self.t),
            winding_angle=math.nan if alpha is None else alpha))
        if decision.omega != omega:
            self.seen = set()
        zones = self.scenario.zones
        mu_head = zones.lookup(self.head_x)[0] if not zones.is_uniform else self.mu_s
        self.rows.append(CycleRow(
            time_s=self.t, omega_rad_s=omega, celerity_m_s=celerity, v1x_m_s=v1x,
            slip_percent=slip, mu_s_head=mu_head, state=state,
            t_start=t_start, com_speed=math.nan,
            head_x=self.head_x, next_omega=decision.omega, next_state=decision.state,
            winding_angle_rad=math.nan if alpha is None else alpha))
        self.bar.update(1)

    def on_winding(self, msg) -> None:
        self.winding = msg.data

    def on_omega(self, msg) -> None:
        self.omega = msg.data
        self.seen.add(msg.data)

    def on_odom(self, msg, seconds) -> None:
        pose = msg.pose.pose
        yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
        # head wheel G_1 = P_1 + L_c x_1; x_1 points backwards from head_link
        self.head_x = pose.position.x - self.contact_offset * math.cos(yaw)
        self.t = seconds(msg.header.stamp)

    def done(self) -> bool:
        rows = self.rows
        return len(rows) >= self.total or bool(
            rows and self.scenario.finished(rows[-1].time_s, rows[-1].head_x))

    def wanted_commands(self) -> list:
        """Return the twin's commands: the start ω, then each decision, without repeats."""
        return distinct([self.scenario.omega_start] + [r.next_omega for r in self.rows])

    def finish(self) -> None:
        """Fill in each row's CoM speed from the recorded ``com`` samples."""
        self.rows[:] = [replace(r, com_speed=com_speed_between(self.com, r.t_start, r.time_s))
                        for r in self.rows]
