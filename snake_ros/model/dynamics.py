"""
Direct locomotion dynamics of the planar wheeled snake (paper Eqs. 1, 2, 22-28).

Conventions (docs/model.md §1): frame F_1 sits at the nose with x_1 pointing toward the tail;
F_j is at +L along x_{j-1}; module j has its CoM and wheel contact at +L_c along x_j.
The free motion is the head twist η_1 = (V_1x, V_1y, Ω_1z) in F_1 and the head pose
(x_1, y_1, θ_1) of F_1 in the world; joint motion (q, q̇, q̈) of joints 2..p is imposed.

This module is the Python API: checked arrays in, the numba kernels of
``snake_ros.model.kernels`` (chain recursions, friction) and ``snake_ros.model.integrator``
(the implicit BDF2 step of Eq. 22) underneath.  ``SnakeSimulation`` holds the state of one
robot and steps it; the functions evaluate Eq. 26 and the frames at a given state.

Units: SI throughout (kg, m, s, rad, N, Nm).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from . import integrator, kernels
from .integrator import S_ETA, S_HAS_PREV, S_T, S_UNCONVERGED, S_X, STATE_SIZE
from .params import DT_MAX, DT_MIN, FrictionZones, RobotParams
from .validation import check_range


def _consts(robot: RobotParams) -> np.ndarray:
    return np.array([robot.module_mass, robot.module_length, robot.contact_offset,
                     robot.module_inertia, robot.gravity, robot.friction_velocity_eps,
                     robot.mu_s, robot.mu_k], dtype=float)


def _joint_array(name: str, values, count: int) -> np.ndarray:
    array = np.ascontiguousarray(values, dtype=float)
    if array.shape != (count,):
        raise ValueError(f'{name} has shape {array.shape}: must be ({count},), one value '
                         'per joint joint_2..joint_p')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} = {array.tolist()} is not allowed: must be finite')
    return array


def module_frames(pose, q, module_length: float, contact_offset: float):
    """World frame origins P_j (p, 2), headings θ_j (p,) and module centres G_j (p, 2)."""
    q = np.ascontiguousarray(q, dtype=float)
    p = q.shape[0] + 1
    origins, headings, centres = np.empty((p, 2)), np.empty(p), np.empty((p, 2))
    kernels.frames(np.asarray(pose, dtype=float), q, float(module_length),
                   float(contact_offset), origins, headings, centres)
    return origins, headings, centres


def _explicit_eval(robot, eta, q, qd, qdd, wheel_s=None, wheel_k=None):
    p = robot.num_modules
    q = _joint_array('q', q, p - 1)
    qd = _joint_array('qd', qd, p - 1)
    qdd = _joint_array('qdd', qdd, p - 1)
    wheel_s = np.full(p, robot.mu_s) if wheel_s is None else np.asarray(wheel_s, float)
    wheel_k = np.full(p, robot.mu_k) if wheel_k is None else np.asarray(wheel_k, float)
    eta_dot, forces, torques = np.empty(3), np.empty(p), np.empty(p - 1)
    kernels.explicit(np.asarray(eta, dtype=float), q, qd, qdd, _consts(robot), wheel_s,
                     wheel_k, eta_dot, forces, torques)
    return eta_dot, forces, torques


def head_acceleration(robot: RobotParams, eta, q, qd, qdd) -> np.ndarray:
    """η̇_1 = (V̇_1x, V̇_1y, Ω̇_1z) in F_1 (Eq. 26), friction of Eq. 1 at ``eta``."""
    return _explicit_eval(robot, eta, q, qd, qdd)[0]


def joint_torques(robot: RobotParams, eta, q, qd, qdd) -> np.ndarray:
    """Torques τ_2..τ_p (Nm) the joints apply to impose q̈ at head twist ``eta``."""
    return _explicit_eval(robot, eta, q, qd, qdd)[2]


def body_velocities(eta, q, qd, module_length: float) -> np.ndarray:
    """Body twists V_j = (V_jx, V_jy, Ω_jz) in F_j, shape (p, 3) (V = T_1 η_1 + T Z q̇)."""
    q = np.asarray(q, float)
    velocities = np.empty((q.shape[0] + 1, 3))
    velocities[0] = eta
    for j in range(1, q.shape[0] + 1):
        c, s = math.cos(q[j - 1]), math.sin(q[j - 1])
        vx, vy, om = velocities[j - 1]
        velocities[j] = (c * vx + s * (vy + module_length * om),
                         -s * vx + c * (vy + module_length * om), om + qd[j - 1])
    return velocities


def zero_momentum_head_velocity(robot: RobotParams, q, qd) -> np.ndarray:
    """η_1 for which the composite momentum M+ η_1 + M^T q̇ (Eq. 23) is zero."""
    p = robot.num_modules
    q = _joint_array('q', q, p - 1)
    qd = _joint_array('qd', qd, p - 1)
    A, w, Mplus, Mq = np.empty((p, 3, 3)), np.empty((p, 3)), np.empty((3, 3)), np.empty(3)
    kernels.momentum_chain(q, qd, robot.module_mass, robot.module_length,
                           robot.contact_offset, robot.module_inertia, A, w, Mplus, Mq)
    return -np.linalg.solve(Mplus, Mq)


def default_dt(omega: float, dt_max: float = 2.0e-3, steps_per_cycle: int = 400) -> float:
    """
    Return the integration step (s) for a gait of frequency ω (rad/s).

    That is dt_max, or finer so that a cycle has at least ``steps_per_cycle`` steps.
    """
    return min(dt_max, 2.0 * math.pi / omega / steps_per_cycle)


class NonFiniteStep(ValueError):
    """
    A call of SnakeSimulation.advance would have made the state non-finite.

    Also raised when its kernel divided by zero; the simulation was left in its state
    before the call.
    """


@dataclass
class Record:
    """States after each step of one ``advance`` call."""

    t: np.ndarray      # (N,) s
    eta: np.ndarray    # (N, 3) head twist in F_1
    pose: np.ndarray   # (N, 3) x, y (m), θ (rad) of F_1


class SnakeSimulation:
    """State and time stepping of one robot on the ground (rclpy-free)."""

    def __init__(self, robot: RobotParams, zones: FrictionZones | None = None,
                 dt: float = 1.0e-3):
        self.dt = check_range('dt', dt, DT_MIN, DT_MAX, units='s')
        self.set_robot(robot)
        self.set_zones(zones or FrictionZones())
        self.reset(np.zeros(robot.num_joints), np.zeros(robot.num_joints))
        self.refused_steps = 0        # steps of advance calls refused as non-finite

    # -- configuration
    def set_robot(self, robot: RobotParams) -> None:
        """Change the physical parameters (e.g. μ) of the running simulation."""
        if hasattr(self, 'robot') and robot.num_modules != self.robot.num_modules:
            raise ValueError(f'num_modules = {robot.num_modules} is not allowed: the running '
                             f'simulation has {self.robot.num_modules} modules')
        inertia_changed = hasattr(self, 'robot') and _consts(robot)[:4].tolist() != \
            self._consts[:4].tolist()
        self.robot = robot
        self._consts = _consts(robot)
        if inertia_changed:      # momenta follow the new masses; restart the BDF history
            integrator.sync_momentum(self.q, self.qd, self._consts, self._state)

    def set_zones(self, zones: FrictionZones) -> None:
        """Friction zones along world x (empty = uniform robot μ)."""
        self.zones = zones
        self._zone_bounds = np.array(zones.x_bounds, dtype=float)
        self._zone_mu_s = np.array(zones.mu_s, dtype=float)
        self._zone_mu_k = np.array(zones.mu_k, dtype=float)

    def set_dt(self, dt: float) -> None:
        """
        Use the step ``dt`` (s) from now on, keeping the state and the clock.

        A new step restarts the BDF2 history (the next step is implicit Euler), since
        the two-step formula assumes equal steps; the same step changes nothing.
        """
        dt = check_range('dt', dt, DT_MIN, DT_MAX, units='s')
        if dt == self.dt:
            return
        self._t_reset = self.t
        self._steps = 0
        self.dt = dt
        self._state[S_HAS_PREV] = 0.0

    def reset(self, q, qd, pose=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0), t: float = 0.0) -> None:
        """Put the robot at ``pose`` with head twist ``eta`` and joints at (q, q̇)."""
        n = self.robot.num_joints
        self.q = _joint_array('q', q, n).copy()
        self.qd = _joint_array('qd', qd, n).copy()
        self.qdd = np.zeros(n)
        pose = np.asarray(pose, dtype=float)
        eta = np.asarray(eta, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f'pose = {pose.tolist()} is not allowed: must be 3 finite values')
        if eta.shape != (3,) or not np.all(np.isfinite(eta)):
            raise ValueError(f'eta = {eta.tolist()} is not allowed: must be 3 finite values')
        self._state = np.zeros(STATE_SIZE)
        self._state[S_T] = t
        self._t_reset = float(t)      # time is t_reset + steps * dt, never accumulated
        self._steps = 0
        self._state[S_X:S_X + 3] = pose
        self._state[S_ETA:S_ETA + 3] = eta
        integrator.sync_momentum(self.q, self.qd, self._consts, self._state)
        self._regime = np.zeros(self.robot.num_modules, dtype=np.int64)

    # -- state
    @property
    def t(self) -> float:
        return float(self._state[S_T])

    @property
    def pose(self) -> np.ndarray:
        return self._state[S_X:S_X + 3].copy()

    @property
    def eta(self) -> np.ndarray:
        return self._state[S_ETA:S_ETA + 3].copy()

    @property
    def unconverged_steps(self) -> int:
        """Count the steps whose stick/slip active set did not settle (diagnostic, expected 0)."""
        return int(self._state[S_UNCONVERGED])

    # -- stepping
    def advance(self, q, qd, qdd) -> Record:
        """
        Step once per row of q, q̇, q̈ (N, p-1), sampled at t+dt, ..., t+N dt.

        Last line of defence: if any of the N steps would give a non-finite state
        (or the kernel divides by zero), none is taken: the state stays that before
        the call, ``refused_steps`` grows by N and NonFiniteStep is raised.
        """
        n = self.robot.num_joints
        arrays = [np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd)]
        for name, array in zip(('q', 'qd', 'qdd'), arrays):
            if array.ndim != 2 or array.shape[1] != n or array.shape[0] != arrays[0].shape[0]:
                raise ValueError(f'{name} has shape {array.shape}: must be (N, {n}) with the '
                                 'same N for q, qd and qdd')
            if not np.all(np.isfinite(array)):
                raise ValueError(f'{name} is not allowed: contains non-finite values')
        steps = arrays[0].shape[0]
        out_eta, out_pose = np.empty((steps, 3)), np.empty((steps, 3))
        first = self._steps + 1
        saved_state, saved_regime = self._state.copy(), self._regime.copy()
        failure = None
        try:
            integrator.advance(arrays[0], arrays[1], self.q, self.dt, self._state,
                               self._regime, self._consts, self._zone_bounds,
                               self._zone_mu_s, self._zone_mu_k, out_eta, out_pose)
        except (ZeroDivisionError, OverflowError, FloatingPointError) as error:
            failure = f'{type(error).__name__} in the step ({error})'
        if failure is None and not (np.isfinite(self._state).all()
                                    and np.isfinite(out_eta).all()
                                    and np.isfinite(out_pose).all()):
            failure = 'the state would become non-finite'
        if failure is not None:
            self._state[:] = saved_state
            self._regime[:] = saved_regime
            self.refused_steps += steps
            raise NonFiniteStep(f'{steps} steps from t = {self.t:.6f} s refused: {failure}; '
                                'the state before them is kept')
        if steps:
            self.q, self.qd, self.qdd = (a[-1].copy() for a in arrays)
        self._steps += steps
        self._state[S_T] = self._t_reset + self._steps * self.dt
        times = self._t_reset + self.dt * np.arange(first, self._steps + 1)
        return Record(times, out_eta, out_pose)

    # -- outputs at the current state
    def wheel_friction_coefficients(self):
        """(μ_s, μ_k) under each wheel at the current pose, arrays (p,)."""
        centres = self.module_centres()
        p = self.robot.num_modules
        wheel_s, wheel_k = np.empty(p), np.empty(p)
        kernels.wheel_mu(centres, self._zone_bounds, self._zone_mu_s, self._zone_mu_k,
                         self.robot.mu_s, self.robot.mu_k, wheel_s, wheel_k)
        return wheel_s, wheel_k

    def _explicit(self):
        wheel_s, wheel_k = self.wheel_friction_coefficients()
        return _explicit_eval(self.robot, self.eta, self.q, self.qd, self.qdd, wheel_s, wheel_k)

    def head_acceleration(self) -> np.ndarray:
        """η̇_1 at the current state (Eq. 26), m/s^2 and rad/s^2 in F_1."""
        return self._explicit()[0]

    def friction_forces(self) -> np.ndarray:
        """Lateral friction force at each wheel (Eq. 1), N, along y_j."""
        return self._explicit()[1]

    def joint_torques(self) -> np.ndarray:
        """Torques of joints 2..p (Nm) at the current state."""
        return self._explicit()[2]

    def module_frames(self):
        """World frame origins P_j (p, 2) and headings θ_j (p,)."""
        origins, headings, _ = module_frames(self.pose, self.q, self.robot.module_length,
                                             self.robot.contact_offset)
        return origins, headings

    def module_centres(self) -> np.ndarray:
        """World module centres G_j (p, 2)."""
        return module_frames(self.pose, self.q, self.robot.module_length,
                             self.robot.contact_offset)[2]

    def com(self) -> np.ndarray:
        """Robot CoM (Eq. 28), m."""
        return self.module_centres().mean(axis=0)

    def kinetic_energy(self) -> float:
        """½ Σ V_j^T M_j V_j (J)."""
        r = self.robot
        v = body_velocities(self.eta, self.q, self.qd, r.module_length)
        return float(0.5 * np.sum(r.module_mass * (v[:, 0] ** 2 + v[:, 1] ** 2)
                                  + 2 * r.module_mass * r.contact_offset * v[:, 1] * v[:, 2]
                                  + r.module_inertia * v[:, 2] ** 2))
