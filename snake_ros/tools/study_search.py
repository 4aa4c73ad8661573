"""
``--find separation``: search ω_sep per group instead of scanning every ω of the grid.

For ``steady`` and ``rest`` (independent cells) each group is searched on its ω grid:

1. a coarse pass: the first ω (it sets the plateau), then every ``stride``-th ω up to the
   last (about COARSE_POINTS of them), ROUND at a time in ascending order, until one is
   above plateau + SEPARATION_THRESHOLD_PP;
2. then bisection inside that first coarse bracket (the last coarse ω at or below the
   threshold and the first above it), down to two neighbouring grid ω.

The groups advance side by side, so the workers stay busy while each group waits for its
previous round.

ω_sep is then the lower end of that bracket: the full scan's wherever slip crosses the
threshold once (and, in general, wherever it crosses once inside the first coarse
bracket).  A group whose searched cells show slip back at or below the threshold above
the first crossing is flagged (``non_monotone``).  No plateau (first slip above
NO_PLATEAU_SLIP) ends the group after the coarse pass, and so does a coarse pass that never
leaves the plateau, as in the full scan.

For ``ramp`` (one continuous run per group, each cell depending on those before it) the
run of a group stops at the first cell past the threshold: its cells are the full scan's
bit for bit up to there, so ω_sep is exactly the full scan's; what is saved is the part of
the ramp above separation.

The state of a search is the set of cells done, so a journal resumes it.  No rclpy.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.separation import NO_PLATEAU_SLIP, SEPARATION_THRESHOLD_PP

FINDS = ('separation',)
COARSE_POINTS = 16               # ω of the coarse pass per group, about
ROUND = 2                        # coarse ω submitted at a time per group


def add_arguments(parser, per: str, axis: str) -> None:
    """Add --find and --resolution to a tool's ``parser`` (``per``: the group, ``axis``: ω's)."""
    parser.add_argument('--find', default=None, choices=FINDS,
                        help=f'search omega_sep per {per} (bracket and bisect omega) instead '
                        'of running every cell; the output files keep their columns')
    parser.add_argument('--resolution', type=float, default=None, metavar='DEG',
                        help=f'with --find: search omega in steps of DEG deg/s over the '
                        f'range of {axis} instead of on its values')


def coarse_indices(n: int) -> list[int]:
    """Return the coarse pass on a grid of ``n`` ω: indices 0, every stride-th, n - 1."""
    stride = max(1, math.ceil((n - 1) / COARSE_POINTS))
    indices = list(range(0, n, stride))
    if indices[-1] != n - 1:
        indices.append(n - 1)
    return indices


def threshold(slips: dict) -> float | None:
    """Return plateau + SEPARATION_THRESHOLD_PP (the first ω's slip, %), None if no plateau."""
    plateau = slips.get(0)
    if plateau is None or not math.isfinite(plateau) or plateau > NO_PLATEAU_SLIP:
        return None
    return plateau + SEPARATION_THRESHOLD_PP


def coarse_rounds(n: int) -> list[list[int]]:
    """Split the coarse pass in rounds: the first ω and ROUND coarse ω, then ROUND each."""
    coarse = coarse_indices(n)
    return [coarse[:1 + ROUND]] + [coarse[i:i + ROUND]
                                   for i in range(1 + ROUND, len(coarse), ROUND)]


def next_indices(slips: dict, n: int) -> list[int]:
    """
    Grid indices a steady/rest search of one group needs next; [] when it is finished.

    ``slips`` maps the indices done so far to their slip (%).  A round is finished before
    the next is chosen, so the cells a search runs depend on the slip curve only, not on
    the order in which the cells finished (a resumed search runs the same cells).
    """
    limit = None
    for members in coarse_rounds(n):
        missing = [i for i in members if i not in slips]
        if missing:
            return missing
        if limit is None:
            limit = threshold(slips)
            if limit is None:
                return []                # no plateau: no separation, as in the full scan
        if any(slips[i] > limit for i in members):
            break
    else:
        return []                        # never left the plateau on the coarse pass
    known = sorted(slips)
    high = next(i for i in known if slips[i] > limit)
    low = max(i for i in known if i < high)
    return [] if high - low == 1 else [(low + high) // 2]


def ramp_finished(slips: dict, n: int) -> bool:
    """Tell whether a ramp group's cells 0, 1, ... reach past the threshold or the end."""
    if 0 not in slips:
        return False
    limit = threshold(slips)
    for i in range(n):
        if i not in slips:
            return False
        if limit is None or slips[i] > limit:
            return True
    return True


def ramp_should_stop(slips: list) -> bool:
    """Tell a running ramp to stop after this cell (its slips so far, in grid order)."""
    limit = threshold({0: slips[0]})
    return limit is None or slips[-1] > limit


def non_monotone(slips: dict) -> bool:
    """Tell whether searched cells above the first crossing are back below the threshold."""
    limit = threshold(slips)
    if limit is None:
        return False
    known = sorted(slips)
    high = next((i for i in known if slips[i] > limit), None)
    return high is not None and any(slips[i] <= limit for i in known if i > high)


def search_grid(omega_deg, resolution: float | None) -> tuple:
    """
    Return the ω grid the search walks: the axis, or its range at ``resolution`` deg/s.

    With a resolution the grid runs from the first ω of the axis in steps of
    ``resolution`` up to its last (inclusive when it falls on a step).
    """
    if resolution is None:
        return tuple(omega_deg)
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution)
            and resolution > 0):
        raise ValueError(f'--resolution = {resolution!r} is not allowed: give a step > 0 '
                         'in deg/s')
    start, stop = float(omega_deg[0]), float(omega_deg[-1])
    count = int(math.floor((stop - start) / resolution + 1e-9)) + 1
    from .sweep_grid import MAX_GRID_POINTS
    if count < 2 or count > MAX_GRID_POINTS:
        raise ValueError(f'--resolution = {resolution:g} is not allowed: it makes {count} ω '
                         f'between {start:g} and {stop:g} deg/s; need 2 to {MAX_GRID_POINTS}')
    from .output import format_float
    return tuple(float(format_float(v)) for v in start + resolution * np.arange(count))


def estimated_cells(n: int, protocol: str) -> float:
    """Estimate the cells a search of one group runs: the coarse pass and the bisection."""
    if protocol == 'ramp':
        return n / 2.0
    stride = max(1, math.ceil((n - 1) / COARSE_POINTS))
    # a crossing half-way up: half the coarse pass and a round beyond, then the bisection
    coarse = len(coarse_indices(n))
    return min(n, coarse / 2.0 + ROUND + math.ceil(math.log2(stride)))
