#!/usr/bin/env python3
"""
snake_ros against the same robot assembled by hand in MuJoCo: accuracy and speed.

The MuJoCo model (MJCF below) is the robot of docs/model.md §1, §5: p = 10 modules of 0.5 kg and
0.1 m, CoM and wheel contact 0.05 m along the module, I_z = m L^2/12 about the CoM
(m L^2/3 about the frame origin), a free planar head (slide x, slide y, hinge z) and
p - 1 hinge joints.  The joints follow the serpenoid of snake_ros.model.gait.SerpenoidGait
through stiff PD servos (position gain kp on a general actuator whose control is
q* + (kv/kp) q̇*, velocity gain kv as joint damping, so Euler and implicitfast treat it
implicitly).  Lateral Coulomb friction of Eq. 1 (μ_s, μ_k, stick band ε) acts at each
wheel; there are no contacts and no gravity, the normal load m g enters the friction only.
Friction variants:

  xfrc      Eq. 1 computed in Python from velocimeter sensors each step and applied
            with data.xfrc_applied (mj_step1 / mj_step2).  What a user would write first.
  callback  the same law for RK4, whose stages need a control callback (mjcb_control;
            sensors are not refreshed between RK4 stages, so the lateral velocity is
            read from a site actuator and the force applied through it).
  switched  Eq. 1 as site-transmission actuators: in the stick band a damper
            (bias -μ_s m g/ε · v, integrated implicitly by implicitfast), outside it a
            constant -μ_k m g sign(v); Python picks the branch each step.
  damper    no Python at all: a damper clamped at ±μ_s m g (forcerange), i.e. Eq. 1 with
            μ_k = μ_s, stepped by mujoco.rollout in C from a precomputed control sequence.

With the servo damping as joint damping and the friction outside MuJoCo's derivatives,
implicitfast has nothing more than Euler to treat implicitly for ``xfrc``: the two give
the same trajectory, at a different cost per step.

For each variant the largest time step is found on a grid (scanned upward from the
smallest; the answer is the last step before the first one outside the tolerance), the
tolerance being 0.5 % on v1x (|mean head forward speed| over the 2nd cycle from rest,
as snake_ros.model.measures.run_gait measures it) against snake_ros at its default dt.  Then
both are timed at that accuracy (best of --repeats), and both are run at a slipping
point (μ_s 0.2, μ_k 0.16, ω 600 deg/s) to report their agreement there.

Needs the `mujoco` wheel, which is not a dependency of snake_ros: run it from a separate
venv made from benchmarks/requirements-bench.txt, for example

    python3 -m venv /tmp/benchvenv
    /tmp/benchvenv/bin/pip install -r benchmarks/requirements-bench.txt
    nice -n 10 /tmp/benchvenv/bin/python benchmarks/bench_mujoco.py

Timings are wall clock on this machine; compare the ratios printed in one run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_ros.model.dynamics import default_dt  # noqa: E402
from snake_ros.model.gait import SerpenoidGait  # noqa: E402
from snake_ros.model.measures import run_gait  # noqa: E402
from snake_ros.model.params import GaitParams, RobotParams  # noqa: E402

try:
    import mujoco
    import mujoco.rollout
except ImportError:                      # pragma: no cover - depends on the venv
    sys.exit('bench_mujoco.py needs the mujoco wheel: install '
             'benchmarks/requirements-bench.txt into a separate venv (see the docstring)')

TOLERANCE = 0.005                        # relative v1x difference allowed (0.5 %)
CYCLES = 2                               # 1 settle + 1 measured cycle, as run_gait
# PD servo gains (kp Nm/rad, kv Nm s/rad) tried for each variant; the one allowing the
# largest dt is kept.  kv is joint damping: implicit in Euler and implicitfast, so the
# servo may be stiff and over-damped there.  RK4 is explicit and takes only a soft,
# lightly damped servo (kv = 10 diverges at dt = 1e-4, kv = 3 is marginal at 3e-4).
GAIN_SETS = {'Euler': ((1.0e3, 3.0), (1.0e3, 10.0), (1.0e4, 100.0), (1.0e5, 1.0e3)),
             'implicitfast': ((1.0e3, 3.0), (1.0e3, 10.0), (1.0e4, 100.0), (1.0e5, 1.0e3)),
             'RK4': ((1.0e3, 1.0),)}
CHECK_GAINS, CHECK_DT = (1.0e5, 1.0e3), (2e-4, 1e-4, 5e-5)   # the convergence check
# Time-step grids (s), scanned from the smallest upward.
GRID = (5e-4, 7.5e-4, 1e-3, 1.25e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 5e-3, 6e-3, 8e-3, 1e-2)
GRID_RK4 = (2.5e-4, 3e-4, 4e-4, 5e-4, 7.5e-4, 1e-3)
GRID_SNAKE = (2e-3, 3e-3, 4e-3, 6e-3, 9e-3, 1.2e-2, 1.8e-2, 2.4e-2, 3.6e-2, 5e-2, 7.2e-2, 0.1)


def snake_mjcf(robot: RobotParams, dt: float, integrator: str, kp: float, kv: float,
               friction: str) -> str:
    """MJCF of the planar snake with PD-driven joints and the chosen friction variant."""
    p, m, L, Lc = (robot.num_modules, robot.module_mass, robot.module_length,
                   robot.contact_offset)
    inertia_com = robot.module_inertia - m * Lc ** 2            # m L^2/12
    weight = m * robot.gravity
    bodies, closing = [], []
    for j in range(1, p + 1):
        if j == 1:
            joints = ('<joint name="x" type="slide" axis="1 0 0"/>'
                      '<joint name="y" type="slide" axis="0 1 0"/>'
                      '<joint name="theta" type="hinge" axis="0 0 1"/>')
            pos = '0 0 0'
        else:
            joints = f'<joint name="joint_{j}" type="hinge" axis="0 0 1" damping="{kv}"/>'
            pos = f'{L} 0 0'                                     # F_j at +L along x_{j-1}
        bodies.append(f'<body name="module_{j}" pos="{pos}">{joints}'
                      f'<inertial pos="{Lc} 0 0" mass="{m}" '
                      f'diaginertia="{inertia_com} {inertia_com} {inertia_com}"/>'
                      f'<site name="wheel_{j}" pos="{Lc} 0 0"/>')
        closing.append('</body>')
    actuators = [f'<general joint="joint_{j}" gainprm="{kp}" biastype="affine" '
                 f'biasprm="0 {-kp} 0"/>' for j in range(2, p + 1)]
    sensors = []
    if friction in ('callback', 'switched'):
        # Force along the wheel's lateral axis y_j; actuator_velocity is V_c,jy.
        actuators += [f'<general site="wheel_{j}" gear="0 1 0 0 0 0" gainprm="1" '
                      f'biastype="affine" biasprm="0 0 0"/>' for j in range(1, p + 1)]
    elif friction == 'damper':
        slope = robot.mu_s * weight / robot.friction_velocity_eps
        limit = robot.mu_s * weight
        actuators += [f'<general site="wheel_{j}" gear="0 1 0 0 0 0" gainprm="0" '
                      f'biastype="affine" biasprm="0 0 {-slope}" forcelimited="true" '
                      f'forcerange="{-limit} {limit}"/>' for j in range(1, p + 1)]
    elif friction == 'xfrc':
        sensors = [f'<velocimeter site="wheel_{j}"/>' for j in range(1, p + 1)]
    elif friction != 'none':
        raise ValueError(f'friction = {friction!r} is not allowed: must be one of '
                         'none, xfrc, callback, switched, damper')
    return (f'<mujoco model="snake"><option timestep="{dt!r}" integrator="{integrator}" '
            'gravity="0 0 0"><flag contact="disable" constraint="disable"/></option>'
            f'<worldbody>{"".join(bodies)}{"".join(closing)}</worldbody>'
            f'<actuator>{"".join(actuators)}</actuator><sensor>{"".join(sensors)}</sensor>'
            '</mujoco>')


def friction_eq1(v, mu_s, mu_k, weight, eps):
    """Lateral Coulomb friction of Eq. 1 (N) for lateral contact velocities v (m/s)."""
    return np.where(np.abs(v) <= eps, (-mu_s * weight / eps) * v, -mu_k * weight * np.sign(v))


class MujocoSnake:
    """One MuJoCo model of the snake for one (robot, ω, dt, integrator, friction)."""

    def __init__(self, robot: RobotParams, gait: GaitParams, omega: float, dt: float,
                 integrator: str, friction: str, kp: float, kv: float):
        if integrator == 'RK4' and friction in ('xfrc', 'switched'):
            raise ValueError(f'friction = {friction!r} needs mj_step1/mj_step2, which RK4 '
                             "does not allow: use 'callback'")
        self.robot, self.omega, self.integrator, self.friction = robot, omega, integrator, friction
        self.serpenoid = SerpenoidGait(robot, gait)
        self.period = self.serpenoid.period(omega)
        self.steps = max(int(round(self.period / dt)), 4)
        self.dt = self.period / self.steps             # a whole number of steps per cycle
        self.kp, self.kv = kp, kv
        self.model = mujoco.MjModel.from_xml_string(
            snake_mjcf(robot, self.dt, integrator, self.kp, self.kv, friction))
        self.data = mujoco.MjData(self.model)
        self.num_joints = robot.num_modules - 1
        self.max_tracking_error = float('nan')

    def _reset(self):
        """Rest state of docs/model.md §6–7: head at rest, joints on the gait at t = 0."""
        mujoco.mj_resetData(self.model, self.data)
        q0, qd0, _ = self.serpenoid.joint_motion(0.0, self.omega)
        self.data.qpos[3:] = q0
        self.data.qvel[3:] = qd0

    def _controls(self, count: int):
        """Servo controls q* + (kv/kp) q̇* at t + dt, ..., t + count dt, and q* there."""
        phase = self.omega * self.dt * np.arange(1, count + 1)
        q, qd, _ = self.serpenoid.joint_motion(phase, self.omega)
        return q + (self.kv / self.kp) * qd, q

    def _unstable(self) -> bool:
        return self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0

    def run(self) -> float:
        """v1x (m/s) over the 2nd cycle from rest; nan if the simulation diverged."""
        count = CYCLES * self.steps
        v1x = np.empty(count + 1)
        v1x[0] = 0.0
        if self.friction in ('damper', 'none'):
            self._rollout(count, v1x)
        else:
            self._python_loop(count, v1x)
        if self._unstable() or not np.all(np.isfinite(v1x)):
            return float('nan')
        cycle = v1x[-(self.steps + 1):]
        return abs(float(np.sum(cycle[1:] + cycle[:-1]) / (2.0 * self.steps)))

    def _rollout(self, count, v1x):
        """No Python per step: mujoco.rollout steps the whole run in C."""
        self._reset()
        controls, q_target = self._controls(count)
        control = np.zeros((count, self.model.nu))
        control[:, :self.num_joints] = controls
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state0, spec)
        state, _ = mujoco.rollout.rollout(self.model, self.data, state0, control[None])
        nq = self.model.nq
        qpos, qvel = state[0, :, 1:1 + nq], state[0, :, 1 + nq:1 + nq + self.model.nv]
        theta = qpos[:, 2]
        v1x[1:] = np.cos(theta) * qvel[:, 0] + np.sin(theta) * qvel[:, 1]   # V_1x in F_1
        self.max_tracking_error = float(np.max(np.abs(qpos[:, 3:] - q_target)))

    def _python_loop(self, count, v1x):
        model, data = self.model, self.data
        r = self.robot
        weight, eps, mu_s, mu_k = (r.module_mass * r.gravity, r.friction_velocity_eps,
                                   r.mu_s, r.mu_k)
        nj = self.num_joints
        self._reset()
        controls, _ = self._controls(count)
        qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
        cos, sin = math.cos, math.sin
        check = max(count // 16, 1)
        if self.friction == 'xfrc':
            lateral = data.sensordata.reshape(-1, 3)[:, 1]       # V_c,jy in wheel frame
            axes = data.site_xmat                                  # column 1 = y_j (world)
            force = data.xfrc_applied[1:]                          # at each module's CoM
            for n in range(count):
                mujoco.mj_step1(model, data)
                f = friction_eq1(lateral, mu_s, mu_k, weight, eps)
                force[:, 0] = f * axes[:, 1]
                force[:, 1] = f * axes[:, 4]
                ctrl[:] = controls[n]
                mujoco.mj_step2(model, data)
                v1x[n + 1] = cos(qpos[2]) * qvel[0] + sin(qpos[2]) * qvel[1]
                if n % check == 0 and self._unstable():
                    break
        elif self.friction == 'switched':
            lateral = data.actuator_velocity[nj:]
            damping = model.actuator_biasprm[nj:, 2]
            slope = mu_s * weight / eps
            for n in range(count):
                mujoco.mj_step1(model, data)
                stick = np.abs(lateral) <= eps
                damping[:] = np.where(stick, -slope, 0.0)
                ctrl[nj:] = np.where(stick, 0.0, -mu_k * weight * np.sign(lateral))
                ctrl[:nj] = controls[n]
                mujoco.mj_step2(model, data)
                v1x[n + 1] = cos(qpos[2]) * qvel[0] + sin(qpos[2]) * qvel[1]
                if n % check == 0 and self._unstable():
                    break
        elif self.friction == 'callback':
            lateral = data.actuator_velocity[nj:]
            offsets, amplitude = self.serpenoid.joint_offsets, self.serpenoid.amplitude
            omega, ratio = self.omega, self.kv / self.kp

            def control(m, d):                     # called at every RK4 stage
                argument = omega * d.time + offsets
                ctrl[:nj] = amplitude * (np.sin(argument) + ratio * omega * np.cos(argument))
                ctrl[nj:] = friction_eq1(lateral, mu_s, mu_k, weight, eps)

            mujoco.set_mjcb_control(control)
            try:
                for n in range(count):
                    mujoco.mj_step(model, data)
                    v1x[n + 1] = cos(qpos[2]) * qvel[0] + sin(qpos[2]) * qvel[1]
                    if n % check == 0 and self._unstable():
                        break
            finally:
                mujoco.set_mjcb_control(None)
        else:                                      # "none" through Python: the loop floor
            for n in range(count):
                ctrl[:] = controls[n]
                mujoco.mj_step(model, data)
                v1x[n + 1] = cos(qpos[2]) * qvel[0] + sin(qpos[2]) * qvel[1]

    def run_python_floor(self) -> None:
        """Run the Python stepping loop with the friction removed (controls + mj_step only)."""
        saved, self.friction = self.friction, 'python-none'
        try:
            self._python_loop(CYCLES * self.steps, np.empty(CYCLES * self.steps + 1))
        finally:
            self.friction = saved


def best_of(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def relative(value: float, reference: float) -> float:
    return value / reference - 1.0


def largest_mujoco_dt(robot, gait, omega, integrator, friction, kp, kv, reference, grid):
    """Largest grid dt such that every grid dt up to it is within TOLERANCE."""
    chosen, scanned = None, []
    for dt in grid:
        sim = MujocoSnake(robot, gait, omega, dt, integrator, friction, kp, kv)
        v1x = sim.run()
        scanned.append((sim.dt, v1x))
        if not (math.isfinite(v1x) and abs(relative(v1x, reference)) <= TOLERANCE):
            break
        chosen = sim
    return chosen, scanned


def best_gains(robot, gait, omega, integrator, friction, reference):
    """Scan each gain set of GAIN_SETS; keep the one allowing the largest dt."""
    grid = GRID_RK4 if integrator == 'RK4' else GRID
    results = [(gains,) + largest_mujoco_dt(robot, gait, omega, integrator, friction,
                                            *gains, reference, grid)
               for gains in GAIN_SETS[integrator]]
    return max(results, key=lambda r: r[1].dt if r[1] else 0.0), results


def largest_snake_dt(robot, gait, omega, reference):
    chosen, scanned = None, []
    for dt in GRID_SNAKE:
        v1x = run_gait(robot, gait, omega, dt=dt).v1x
        scanned.append((dt, v1x))
        if abs(relative(v1x, reference)) > TOLERANCE:
            break
        chosen = dt
    return chosen, scanned


def scan_text(scanned, reference) -> str:
    return ' '.join(f'{dt:.3g}:{relative(v, reference) * 100:+.3f}%' if math.isfinite(v)
                    else f'{dt:.3g}:diverged' for dt, v in scanned)


VARIANTS = (('Euler', 'xfrc'), ('implicitfast', 'xfrc'), ('RK4', 'callback'),
            ('implicitfast', 'switched'), ('implicitfast', 'damper'))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5, help='best of N timings (default 5)')
    parser.add_argument('--repeats-rk4', type=int, default=2,
                        help='best of N for the slow RK4 + callback variant (default 2)')
    args = parser.parse_args()
    started = time.perf_counter()
    robot, gait = RobotParams(), GaitParams()
    omega = math.radians(100.0)
    simulated = CYCLES * 2.0 * math.pi / omega
    print(f'mujoco {mujoco.__version__}, numpy {np.__version__}, python '
          f'{sys.version.split()[0]}, {os.cpu_count()} cores (shared; timings are noisy)')
    print(f'robot: p {robot.num_modules}, m {robot.module_mass} kg, L {robot.module_length} m, '
          f'mu_s {robot.mu_s}, mu_k {robot.mu_k}, eps {robot.friction_velocity_eps} m/s; '
          f'omega 100 deg/s; {CYCLES} cycles = {simulated:.2f} s simulated per run')

    # --- snake_ros: reference and its own dt scan -------------------------------------
    run_gait(robot, gait, omega)                               # numba compile / cache
    snake_dt = default_dt(omega)
    reference = run_gait(robot, gait, omega).v1x
    same_mu = run_gait(robot.replace(mu_k=robot.mu_s), gait, omega).v1x
    snake_big_dt, snake_scan = largest_snake_dt(robot, gait, omega, reference)
    kinetic = ('identical: the kinetic branch of Eq. 1 is never used here'
               if same_mu == reference else 'differs')
    print(f'\nsnake_ros run_gait v1x = {reference:.6f} m/s at its default dt {snake_dt:g} s '
          f'(with mu_k = mu_s: {same_mu:.6f}, {kinetic})')
    print(f'  own dt scan (SnakeSimulation accepts dt <= 0.1 s): '
          f'{scan_text(snake_scan, reference)}')

    # --- MuJoCo: largest dt within tolerance, per variant -----------------------------
    print(f'\nMuJoCo largest dt with |v1x/v1x_snake - 1| <= {TOLERANCE * 100:g} % '
          '(grid scanned upward, stop at first failure); kp, kv per integrator:')
    chosen = {}
    for integrator, friction in VARIANTS:
        ((kp, kv), sim, scanned), results = best_gains(robot, gait, omega, integrator,
                                                       friction, reference)
        chosen[(integrator, friction)] = sim
        picked = f'dt = {sim.dt:.3g} s' if sim else 'no grid dt passes'
        others = ', '.join(f'kp {g[0]:g}/kv {g[1]:g}: '
                           + (f'{r.dt:.3g}' if r else 'none') for g, r, _ in results
                           if g != (kp, kv))
        print(f'  {integrator:12s} {friction:8s} best kp {kp:g}, kv {kv:g}: {picked}'
              + (f'  (other gains: {others})' if others else '')
              + f'\n      {scan_text(scanned, reference)}')

    # --- timings at that accuracy ------------------------------------------------------
    print(f'\nwall time per simulated second at the dt found above (best of {args.repeats}, '
          f'RK4 best of {args.repeats_rk4}; candidates timed in turn, round-robin):')
    candidates = [('snake_ros run_gait, default dt', snake_dt,
                   lambda: run_gait(robot, gait, omega).v1x, args.repeats)]
    if snake_big_dt is not None:
        candidates.append(('snake_ros run_gait, largest dt in tol.', snake_big_dt,
                           lambda: run_gait(robot, gait, omega, dt=snake_big_dt).v1x,
                           args.repeats))
    for (integrator, friction), sim in chosen.items():
        if sim is not None:
            candidates.append((f'MuJoCo {integrator} + {friction}', sim.dt, sim.run,
                               args.repeats_rk4 if integrator == 'RK4' else args.repeats))
    best = chosen[('implicitfast', 'damper')] or chosen[('implicitfast', 'switched')]
    if best is not None:
        floor = MujocoSnake(robot, gait, omega, best.dt, best.integrator, 'none',
                            best.kp, best.kv)
        candidates.append(('MuJoCo floor: no friction, rollout (C)', floor.dt,
                           lambda: (floor.run(), float('nan'))[1], args.repeats))
        candidates.append(('MuJoCo floor: no friction, Python loop', floor.dt,
                           lambda: (floor.run_python_floor(), float('nan'))[1], args.repeats))
    walls = [math.inf] * len(candidates)
    values = [float('nan')] * len(candidates)
    for round_index in range(max(c[3] for c in candidates)):
        for index, (_, _, function, repeats) in enumerate(candidates):
            if round_index < repeats:
                start = time.perf_counter()
                values[index] = function()
                walls[index] = min(walls[index], time.perf_counter() - start)
    snake_default = walls[0] / simulated
    snake_fast = walls[1] / simulated if snake_big_dt is not None else float('nan')
    print(f"  {'':40s} {'dt (s)':>7s} {'v1x (m/s)':>9s} {'rel.diff':>9s} "
          f"{'ms/sim s':>9s} {'us/step':>8s} {'RTF':>7s} {'/snake':>7s} {'/snake':>7s}")
    print(f"  {'':40s} {'':>7s} {'':>9s} {'':>9s} {'':>9s} {'':>8s} {'':>7s} "
          f"{'default':>7s} {'big dt':>7s}")
    for (name, dt, _, _), wall, v1x in zip(candidates, walls, values):
        per_step = wall / round(simulated / dt)
        wall /= simulated
        diff = f'{relative(v1x, reference) * 100:+.4f}%' if math.isfinite(v1x) else '-'
        v1x_text = f'{v1x:.6f}' if math.isfinite(v1x) else '-'
        print(f'  {name:40s} {dt:7.3g} {v1x_text:>9s} {diff:>9s} {wall * 1e3:9.3f} '
              f'{per_step * 1e6:8.2f} {1.0 / wall:7.0f} {wall / snake_default:7.1f} '
              f'{wall / snake_fast:7.1f}')
    print("  (/snake = wall time over snake_ros's at its default dt, resp. at its largest dt "
          'in tolerance; > 1 means slower than snake_ros.  RTF = simulated / wall time.)')
    if best is not None:
        best.run()
        print(f'  joint tracking error of the PD servos ({best.integrator} + {best.friction}, '
              f'kp {best.kp:g}, kv {best.kv:g}, dt {best.dt:.3g}): max |q - q*| = '
              f'{best.max_tracking_error:.2e} rad (amplitude '
              f'{SerpenoidGait(robot, gait).amplitude:.3f} rad)')

    # --- slipping point ----------------------------------------------------------------
    slip_robot = robot.replace(mu_s=0.2, mu_k=0.16)
    slip_omega = math.radians(600.0)
    slip_ref = run_gait(slip_robot, gait, slip_omega).v1x
    slip_same_mu = run_gait(slip_robot.replace(mu_k=0.2), gait, slip_omega).v1x
    slip_fine = run_gait(slip_robot, gait, slip_omega, dt=2.5e-4).v1x
    print(f'\nslipping point mu_s 0.2, mu_k 0.16, omega 600 deg/s: snake_ros v1x = '
          f'{slip_ref:.6f} m/s at dt {default_dt(slip_omega):g} s '
          f'(dt 2.5e-4: {slip_fine:.6f}; with mu_k = mu_s = 0.2: {slip_same_mu:.6f})')
    for (integrator, friction), sim in chosen.items():
        if sim is None:
            continue
        target = slip_same_mu if friction == 'damper' else slip_ref
        note = ' vs snake_ros with mu_k = mu_s' if friction == 'damper' else ''
        parts = []
        fine_dt = 2.5e-4 if integrator != 'RK4' else None
        for dt in (sim.dt, fine_dt):
            if dt is None:
                continue
            v1x = MujocoSnake(slip_robot, gait, slip_omega, dt, integrator, friction,
                              sim.kp, sim.kv).run()
            text = (f'{relative(v1x, target) * 100:+.2f}%' if math.isfinite(v1x)
                    else 'diverged')
            parts.append(f'dt {dt:.3g}: v1x {v1x:.6f} ({text})')
        print(f"  MuJoCo {integrator:12s} {friction:8s}: {'; '.join(parts)}{note}")

    # --- same model? MuJoCo converging to snake_ros -----------------------------------
    kp, kv = CHECK_GAINS
    print(f'\nconvergence check (implicitfast + switched = exact Eq. 1, kp {kp:g}, kv {kv:g}) '
          'against snake_ros at dt 2.5e-4:')
    for label, check_robot, check_omega in (('defaults', robot, omega),
                                            ('slipping point', slip_robot, slip_omega)):
        target = run_gait(check_robot, gait, check_omega, dt=2.5e-4).v1x
        parts = []
        for dt in CHECK_DT:
            v1x = MujocoSnake(check_robot, gait, check_omega, dt, 'implicitfast', 'switched',
                              kp, kv).run()
            parts.append(f'dt {dt:g}: {relative(v1x, target) * 100:+.4f}%')
        print(f"  {label:15s} {'; '.join(parts)}")
    print(f'\ntotal benchmark time {time.perf_counter() - started:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
