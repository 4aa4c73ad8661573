"""
Cycle mean, slip factor (Eq. 21) and the point-of-separation rule, without the physics.

What the controller needs to judge a measured cycle: the trapezoidal cycle mean of a
speed (the one implementation, for the model's ``runner.GaitRunner`` and the adaptation
node's ``CycleMonitor``), ε from the celerity and the cycle-mean forward speed, and the
thresholds that mark separation.  Imports numpy and the range
checks only (no dynamics, no numba, no rclpy), so the adaptation node can use it without
loading the simulator.  ``snake_ros.model.measures`` re-exports every name here.
"""

from __future__ import annotations

import math

import numpy as np

from .validation import check_range

SEPARATION_THRESHOLD_PP = 1.0   # slip above plateau + this (percentage points) marks separation
NO_PLATEAU_SLIP = 50.0          # a lowest-ω slip above this (%) means no grip at all


def cycle_mean(samples, intervals=None) -> float:
    """
    Trapezoidal mean of one cycle's samples v_0 .. v_n (any unit).

    ``intervals`` are the n durations between them (s); None means equal intervals, where
    the mean is Σ(v_i + v_{i+1}) / 2n.
    """
    samples = np.asarray(samples, dtype=float)
    if intervals is None:
        return float(np.sum(samples[1:] + samples[:-1]) / (2.0 * (samples.size - 1)))
    intervals = np.asarray(intervals, dtype=float)
    return float(np.sum((samples[1:] + samples[:-1]) * intervals) / (2.0 * np.sum(intervals)))


def slip_factor(celerity: float, v1x: float) -> float:
    """ε = (c - |V_1x|) / c · 100 (Eq. 21), percent; celerity c and V_1x in m/s."""
    check_range('celerity', celerity, 0.0, low_open=True, units='m/s')
    return (celerity - abs(v1x)) / celerity * 100.0


def find_separation(omegas, slips, threshold_pp: float = SEPARATION_THRESHOLD_PP):
    """
    Index of ω_sep on an increasing ω grid, or None.

    The plateau is the slip at the lowest ω; ω_sep is the last grid point before slip
    first exceeds plateau + ``threshold_pp``.  None when there is no plateau (the robot
    does not grip: lowest-ω slip above NO_PLATEAU_SLIP %, as with μ = 0), when even the
    lowest ω is past separation, or when slip never leaves the plateau on the grid.
    """
    omegas = np.asarray(omegas, dtype=float)
    slips = np.asarray(slips, dtype=float)
    if omegas.shape != slips.shape or omegas.ndim != 1 or omegas.size < 2:
        raise ValueError('omegas and slips must be 1-D arrays of the same length >= 2')
    if np.any(np.diff(omegas) <= 0):
        raise ValueError('omegas must be strictly increasing')
    plateau = slips[0]
    if not math.isfinite(plateau) or plateau > NO_PLATEAU_SLIP:
        return None
    above = np.nonzero(slips > plateau + threshold_pp)[0]
    if above.size == 0:
        return None
    first = int(above[0])
    return first - 1 if first > 0 else None
