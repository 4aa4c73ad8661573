"""
The simulator's joint motion, sampled from a trajectory a block of periods ahead (no rclpy).

One vectorised Trajectory.sample call for MOTION_BLOCK_PERIODS publish periods costs
about as much as one period's; the samples are the same as period by period, since
Trajectory.sample is pointwise in time.
"""

from typing import NamedTuple, Optional

import numpy as np

from snake_ros.model.trajectory import Trajectory

# The joint motion is sampled from the trajectory for this many publish periods at
# once (0.1 s of sim time at 100 Hz, the gait's default publish period).
MOTION_BLOCK_PERIODS = 10
# Tolerance (s) of the comparisons of sim time with a trajectory's end.
TIME_EPS = 1e-9


class MotionBlock(NamedTuple):
    """Joint motion sampled ahead from ``trajectory``: rows t0 + dt, t0 + 2 dt, ..."""

    trajectory: Trajectory
    t0: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class MotionSampler:
    """
    Joint motion (q, q̇, q̈) of the publish periods ahead, one row per ``dt`` substep.

    The block is kept until the trajectory changes, sim time leaves it, or ``clear``.
    """

    def __init__(self, dt: float, substeps: int, num_joints: int):
        self._substeps = substeps
        self._period = substeps * dt
        rows = MOTION_BLOCK_PERIODS * substeps
        self._offsets = dt * np.arange(1, rows + 1)
        self._zero_motion = np.zeros((rows, num_joints))
        self._block: Optional[MotionBlock] = None

    def clear(self) -> None:
        """Forget the sampled block (sim time or the state jumped)."""
        self._block = None

    def sample(self, trajectory: Optional[Trajectory], t: float, count: int):
        """
        (q, q̇, q̈), arrays (count * substeps, p-1), of the ``count`` periods after ``t``.

        ``trajectory`` None holds the joints straight at rest (zeros); ``count`` is at
        most periods_left(trajectory, t).
        """
        rows = count * self._substeps
        if trajectory is None:
            zeros = self._zero_motion[:rows]
            return zeros, zeros, zeros
        k = self._index(trajectory, t)
        if k is None or k + count > MOTION_BLOCK_PERIODS:
            times = t + self._offsets
            # A step that the pacer lets run up to the trajectory's end (TIME_EPS of
            # tolerance) samples its last point, not the hold after it (q̇ = 0).
            end = trajectory.end_time
            np.copyto(times, end, where=(times > end) & (times <= end + TIME_EPS))
            self._block = MotionBlock(trajectory, t, *trajectory.sample(times))
            k = 0
        block = self._block
        window = slice(k * self._substeps, k * self._substeps + rows)
        return block.q[window], block.qd[window], block.qdd[window]

    def periods_left(self, trajectory: Optional[Trajectory], t: float) -> int:
        """Periods of the sampled block still ahead of ``t`` (a whole block when there is none)."""
        k = self._index(trajectory, t)
        return MOTION_BLOCK_PERIODS if k is None else MOTION_BLOCK_PERIODS - k

    def _index(self, trajectory, t):
        """Period index of time ``t`` in the sampled block of ``trajectory``, or None."""
        block = self._block
        if block is None or block.trajectory is not trajectory:
            return None
        index = (t - block.t0) / self._period
        k = int(round(index))
        if abs(index - k) > 1e-6 or not 0 <= k < MOTION_BLOCK_PERIODS:
            return None
        return k
