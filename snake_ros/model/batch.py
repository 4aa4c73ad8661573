"""
Steady cells of a sweep or a study, many at once: each cell's whole protocol in one kernel call.

``run_steady_cells(cells, max_cycles, workers)`` measures every (robot, gait, ω) cell
with the ``steady`` protocol of ``snake_ros.model.protocols`` (from rest, cycle after
cycle until two consecutive cycle means of V_1x agree within STEADY_TOLERANCE, at most
``max_cycles``) and returns the same ``CellResult`` as ``protocols.run_cell(robot, gait,
'steady', omega_deg, max_cycles=max_cycles)``, cell by cell, equal to the last bit.

The difference is where the loop runs: a cell's cycles, its joint motion, its cycle means
and its steady test run inside one numba call (``steady_cell``) that releases the GIL, so
``workers`` threads advance that many cells at once in one process, with no per-cycle
Python.  The kernel does the floating-point operations of the per-cycle path in the same
order: the same stepping kernel, the joint motion with libm's sin and cos (which numpy's
float64 sin and cos are on x86-64 Linux; test_batch.py checks the equality), and the
trapezoidal cycle mean summed pairwise as numpy sums.  The CoM speed is computed in
Python from the poses and joint angles at the ends of the measured cycle, as the
per-cycle path does.  No rclpy.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import math
from typing import Sequence

import numpy as np

from . import integrator
from .dynamics import _consts, module_frames, NonFiniteStep
from .gait import SerpenoidGait
from .integrator import S_ETA, S_X, STATE_SIZE
from .kernels import njit
from .params import GaitParams, RobotParams
from .protocols import (CellResult, DEFAULT_MAX_CYCLES, STEADY_TOLERANCE,
                        validate_protocol_options)
from .runner import GaitRunner
from .separation import slip_factor

BLOCK_STEPS = 4096          # steps of joint motion computed and integrated per kernel call
# steady_cell's status codes
DONE, NOT_FINITE = 0, 1


@njit(cache=True)
def block_sum(values, start, count):
    """Sum at most 128 contiguous float64 values as numpy does (8 accumulators)."""
    if count < 8:
        total = -0.0
        for i in range(count):
            total += values[start + i]
        return total
    r0, r1, r2, r3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    r4, r5, r6, r7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    i = 8
    while i < count - count % 8:
        r0 += values[start + i]
        r1 += values[start + i + 1]
        r2 += values[start + i + 2]
        r3 += values[start + i + 3]
        r4 += values[start + i + 4]
        r5 += values[start + i + 5]
        r6 += values[start + i + 6]
        r7 += values[start + i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += values[start + i]
        i += 1
    return total


@njit(cache=True)
def pairwise_sum(values, start, count):
    """
    Sum of values[start:start + count] in numpy's order for a contiguous float64 array.

    numpy halves a run longer than 128 (the first half a multiple of 8) and adds the sums
    of the halves; this walks the same tree with a stack (numba's cache cannot hold a
    recursive function).
    """
    if count <= 128:
        return block_sum(values, start, count)
    starts = np.empty(64, dtype=np.int64)
    counts = np.empty(64, dtype=np.int64)
    visits = np.zeros(64, dtype=np.int64)
    left = np.empty(64)
    starts[0], counts[0] = start, count
    top = 0
    result = 0.0
    while top >= 0:
        if counts[top] <= 128:
            result = block_sum(values, starts[top], counts[top])
            top -= 1
            continue
        half = counts[top] // 2
        half -= half % 8
        if visits[top] == 0:             # descend into the first half
            visits[top] = 1
            starts[top + 1], counts[top + 1], visits[top + 1] = starts[top], half, 0
            top += 1
        elif visits[top] == 1:           # first half done: descend into the second
            visits[top] = 2
            left[top] = result
            starts[top + 1] = starts[top] + half
            counts[top + 1], visits[top + 1] = counts[top] - half, 0
            top += 1
        else:                            # both halves done
            result = left[top] + result
            top -= 1
    return result


@njit(cache=True, nogil=True)
def steady_cell(q0, qd0, omega, dt, steps, amplitude, offsets, consts, max_cycles, tolerance,
                ends):
    """
    One ``steady`` cell from rest: cycles of ``steps`` steps until the cycle mean is steady.

    The joint motion is the serpenoid q = a sin(φ + offset), q̇ = a ω cos(φ + offset) at
    φ = ω dt k for the k-th step.  Fills ``ends`` with the head pose and the joint angles
    at the start and at the end of the measured cycle (pose, q, pose, q) and returns
    (status, mean V_1x of the measured cycle, cycles, converged).
    """
    joints = q0.shape[0]
    state = np.zeros(STATE_SIZE)
    regime = np.zeros(joints + 1, dtype=np.int64)
    integrator.sync_momentum(q0, qd0, consts, state)
    empty = np.empty(0)
    block = min(steps, BLOCK_STEPS)
    Q = np.empty((block, joints))
    QD = np.empty((block, joints))
    out_eta = np.empty((block, 3))
    out_pose = np.empty((block, 3))
    samples = np.empty(steps + 1)
    twice = np.empty(steps)
    q_now = q0.copy()
    start_pose = np.empty(3)
    start_q = np.empty(joints)
    step_phase = omega * dt
    rate = amplitude * omega
    done = 0                       # steps since rest
    previous = 0.0
    for cycle in range(1, max_cycles + 1):
        for i in range(3):
            start_pose[i] = state[S_X + i]
        start_q[:] = q_now
        samples[0] = state[S_ETA]
        for begin in range(0, steps, block):
            count = min(block, steps - begin)
            for i in range(count):
                phase = 0.0 + step_phase * (done + begin + i + 1)
                for j in range(joints):
                    argument = phase + offsets[j]
                    Q[i, j] = amplitude * math.sin(argument)
                    QD[i, j] = rate * math.cos(argument)
            integrator.advance(Q[:count], QD[:count], q_now, dt, state, regime, consts,
                               empty, empty, empty, out_eta[:count], out_pose[:count])
            for i in range(count):
                samples[begin + i + 1] = out_eta[i, 0]
            q_now[:] = Q[count - 1]
            for i in range(STATE_SIZE):
                if not math.isfinite(state[i]):
                    return NOT_FINITE, math.nan, cycle, False
        done += steps
        for i in range(steps):
            twice[i] = samples[i + 1] + samples[i]
        mean = pairwise_sum(twice, 0, steps) / (2.0 * steps)
        if not math.isfinite(mean):
            return NOT_FINITE, mean, cycle, False
        ends[0:3] = start_pose
        ends[3:3 + joints] = start_q
        for i in range(3):
            ends[3 + joints + i] = state[S_X + i]
        ends[6 + joints:] = q_now
        if cycle > 1 and abs(mean - previous) <= tolerance * max(abs(mean), abs(previous)):
            return DONE, mean, cycle, True
        previous = mean
    return DONE, previous, max_cycles, False


def _one_cell(robot: RobotParams, gait: GaitParams, omega_deg: float, max_cycles: int):
    serpenoid = SerpenoidGait(robot, gait)
    omega = math.radians(omega_deg)
    steps, dt = GaitRunner(robot, gait).step_for(omega)
    q0, qd0, _ = serpenoid.joint_motion(0.0, omega)
    joints = robot.num_joints
    ends = np.empty(2 * (3 + joints))
    try:
        status, mean, cycles, converged = steady_cell(
            np.ascontiguousarray(q0), np.ascontiguousarray(qd0), omega, dt, steps,
            serpenoid.amplitude, np.ascontiguousarray(serpenoid.joint_offsets, dtype=float),
            _consts(robot), max_cycles, STEADY_TOLERANCE, ends)
    except (ZeroDivisionError, OverflowError, FloatingPointError) as error:
        raise NonFiniteStep(f'steady cell omega = {omega_deg!r} deg/s, mu_s = {robot.mu_s!r}: '
                            f'{type(error).__name__} in the step ({error})') from None
    if status != DONE:
        raise NonFiniteStep(f'steady cell omega = {omega_deg!r} deg/s, mu_s = {robot.mu_s!r}: '
                            f'the state became non-finite in cycle {cycles}')
    centres = [module_frames(ends[k:k + 3], ends[k + 3:k + 3 + joints], robot.module_length,
                             robot.contact_offset)[2].mean(axis=0)
               for k in (0, 3 + joints)]
    v1x = abs(mean)
    celerity = serpenoid.celerity(omega)
    com_speed = float(np.hypot(*(centres[1] - centres[0]))) / serpenoid.period(omega)
    return CellResult(float(omega_deg), omega, celerity, v1x, slip_factor(celerity, v1x),
                      com_speed, int(cycles), bool(converged))


def run_steady_cells(cells: Sequence[tuple[RobotParams, GaitParams, float]],
                     max_cycles: int | None = None, workers: int = 1) -> list[CellResult]:
    """
    Measure (robot, gait, ω in deg/s) cells with the ``steady`` protocol, ``workers`` at once.

    Returns one ``CellResult`` per cell, in the order of ``cells``, equal to
    ``protocols.run_cell(robot, gait, 'steady', omega_deg, max_cycles=max_cycles)``.
    ``robot`` carries μ_s and μ_k.  ``workers`` threads in this process each run whole
    cells (the kernel releases the GIL), taking the next cell as they finish one.
    Raises ValueError as ``protocols.validate_protocol_options`` (before any cell runs),
    or for ``workers`` below 1, and NonFiniteStep if a cell's state becomes non-finite.
    """
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f'workers = {workers!r} is not allowed: must be an integer >= 1')
    cells = [(robot, gait, float(omega_deg)) for robot, gait, omega_deg in cells]
    for _, _, omega_deg in cells:
        validate_protocol_options('steady', [omega_deg], None, max_cycles)
    limit = DEFAULT_MAX_CYCLES if max_cycles is None else int(max_cycles)
    if workers == 1 or len(cells) < 2:
        return [_one_cell(robot, gait, omega_deg, limit) for robot, gait, omega_deg in cells]
    with ThreadPoolExecutor(max_workers=min(int(workers), len(cells))) as pool:
        return list(pool.map(lambda cell: _one_cell(*cell, limit), cells))
