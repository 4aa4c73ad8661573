"""
What ``snake-adapt`` reports: adapt.csv, adapt.png, the summary and its references.

``write_csv``/``read_csv`` are adapt.csv (one row per cycle, header ``CSV_COLUMNS``);
``plot`` draws ω, the speeds and the slip against time over the ground under the head;
``summary`` gives one line per ground segment, against the sweep's ω_sep by the ``steady``
protocol (``REFERENCE_PROTOCOL``, from ``reference_separations``).  The CSV and figure are
written through ``reporting``, as the sweep's.  No rclpy.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from .closed_loop import CSV_COLUMNS, CycleRow
from .output import write_csv_atomic
from .reporting import ground_line, read_rows, saved_figure
from .scenario import Scenario
from ..model.params import GaitParams, RobotParams

REFERENCE_PROTOCOL = 'steady'   # sweep protocol of the reference ω_sep


def reference_separations(robot: RobotParams, gait: GaitParams, mu_s_values,
                          mu_k_ratio: float, protocol: str = REFERENCE_PROTOCOL,
                          omega_deg: Optional[Sequence[float]] = None) -> dict:
    """
    ω_sep (rad/s) per μ_s by the sweep ``protocol`` on a fine grid (None: no plateau).

    The default grid is 20°/s (the plateau) and 2 % steps from 60 to 2000°/s.
    """
    from .sweep import execute, separations, sweep_study
    grid = omega_deg if omega_deg is not None else default_reference_grid()
    study = sweep_study(robot, gait, sorted(set(mu_s_values)), mu_k_ratio, grid,
                        protocol=protocol)
    execute(study, jobs=1, progress=False)
    return {sep.mu_s: (None if sep.omega_sep_deg_s is None else
                       math.radians(sep.omega_sep_deg_s)) for sep in separations(study)}


def default_reference_grid() -> list[float]:
    """20°/s, then 2 % steps from 60 to 2000°/s (deg/s)."""
    count = int(math.ceil(math.log(2000.0 / 60.0) / math.log(1.02))) + 1
    return [20.0] + list(np.geomspace(60.0, 2000.0, count))


def first_hold_index(rows: Sequence[CycleRow]) -> Optional[int]:
    """Index of the first cycle run in state 'holding' (None if never)."""
    return next((i for i, r in enumerate(rows) if r.state == 'holding'), None)


def mean_com_speed(rows: Sequence[CycleRow]) -> float:
    """Σ D / Σ T over ``rows`` (m/s): the time-mean CoM speed of Eqs. 29-30."""
    distance = sum(r.com_speed * (r.time_s - r.t_start) for r in rows)
    duration = sum(r.time_s - r.t_start for r in rows)
    return distance / duration


def change_indices(scenario: Scenario, rows: Sequence[CycleRow]) -> list[int]:
    """
    Find the first cycle that ends after each change of ground.

    A change is a schedule time, or the head entering a new zone; returns the indices.
    """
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


def write_csv(path: str, rows: Sequence[CycleRow]) -> None:
    """
    Write DIR/adapt.csv, header CSV_COLUMNS.

    Written atomically (whole or absent), floats without float noise.
    """
    write_csv_atomic(path, CSV_COLUMNS, rows)


def read_csv(path: str) -> list[CycleRow]:
    """Rows of an adapt.csv (the CSV columns only)."""
    def number(row, column):
        text = row.get(column)
        return float(text) if text not in (None, '') else math.nan
    return [CycleRow(*(float(row[c]) for c in CSV_COLUMNS[:6]), state=row['state'],
                     winding_angle_rad=number(row, 'winding_angle_rad'),
                     com_speed=number(row, 'com_speed_m_s'))
            for row in read_rows(path)]


def plot(rows: Sequence[CycleRow], scenario: Scenario, path: str,
         separations: Optional[dict] = None, title: str = '') -> str:
    """
    Draw ω (and c on the right-hand scale), speeds and slip against time to ``path``.

    A run whose winding angle is known (column ``winding_angle_rad``) gets a fourth
    panel with α_o.

    The friction under the head is shown as shaded bands; ``separations`` (μ_s -> ω_sep
    in rad/s) are drawn as dashed lines.  Returns ``path``.
    """
    from matplotlib.patches import Patch

    t = np.array([r.time_s for r in rows])
    t0 = np.array([r.t_start if math.isfinite(r.t_start) else r.time_s for r in rows])
    omega_deg = np.degrees([r.omega_rad_s for r in rows])
    wavenumber = rows[0].omega_rad_s / rows[0].celerity_m_s
    alphas = np.degrees([r.winding_angle_rad for r in rows])
    panels = 4 if np.any(np.isfinite(alphas)) else 3
    with saved_figure(path, panels, 1, figsize=(9, 2.8 * panels), dpi=110,
                      sharex=True) as (plt, fig, axes):
        mus = sorted({r.mu_s_head for r in rows})
        palette = plt.cm.YlOrBr(np.linspace(0.12, 0.62, max(len(mus), 2)))
        shade = {mu: palette[i] for i, mu in enumerate(mus)}
        bands = []   # contiguous runs of the same μ under the head: [start, end, μ]
        for i, r in enumerate(rows):
            if bands and bands[-1][2] == r.mu_s_head:
                bands[-1][1] = r.time_s
            else:
                bands.append([t0[i] if i == 0 else rows[i - 1].time_s, r.time_s,
                              r.mu_s_head])
        for ax in axes:
            for start, end, mu in bands:
                ax.axvspan(start, end, color=shade[mu], alpha=0.5, lw=0)
            ax.grid(True, alpha=0.3)
        ax = axes[0]
        ax.step(t, omega_deg, where='pre', color='tab:blue', lw=1.6, label='$\\omega$ in use')
        if separations:
            labelled = False
            for start, end, mu in bands:
                sep = separations.get(mu)
                if sep is not None:
                    ax.hlines(math.degrees(sep), start, end, colors='black', linestyles='--',
                              lw=1.0, label=None if labelled else
                              f'$\\omega_{{sep}}$ of that ground ({REFERENCE_PROTOCOL} sweep)')
                    labelled = True
        top = max(omega_deg) * 1.12
        ax.set_ylim(0.0, top)
        for start, end, mu in bands:
            ax.text(0.5 * (start + end), 0.97 * top, f'$\\mu_s$ = {mu:g}', ha='center',
                    va='top', fontsize=8)
        ax.set_ylabel('$\\omega$ (deg/s)')
        ax.secondary_yaxis('right', functions=(lambda w: np.radians(w) / wavenumber,
                                               lambda c: np.degrees(c * wavenumber))) \
            .set_ylabel('celerity $c = \\omega / k$ (m/s)')
        ax.legend(loc='center left', fontsize=8)
        ax = axes[1]
        ax.step(t, [r.celerity_m_s for r in rows], where='pre', color='tab:orange', lw=1.2,
                label='celerity $c$')
        ax.step(t, [r.v1x_m_s for r in rows], where='pre', color='tab:green', lw=1.6,
                label='speed of propulsion $V_{1x}$ (cycle mean)')
        if any(math.isfinite(r.com_speed) for r in rows):
            ax.plot(t, [r.com_speed for r in rows], '.', color='tab:purple', ms=3,
                    label='CoM speed $D/T$')
        ax.set_ylabel('speed (m/s)')
        ax.legend(loc='upper left', fontsize=8)
        ax = axes[2]
        slips = [r.slip_percent for r in rows]
        ax.step(t, slips, where='pre', color='tab:red', lw=1.4, label='slip factor (Eq. 21)')
        if len(rows) > 1:
            plateau = rows[1].slip_percent      # the second cycle at the start ω, as the sweep
            ax.axhline(plateau + 1.0, color='gray', lw=0.9, ls='--',
                       label=f'plateau + 1 pp ({plateau + 1.0:.2f} %)')
        ax.set_ylim(min(0.0, min(slips)) - 1.0, max(12.0, min(60.0, max(slips))) + 2.0)
        ax.set_ylabel('slip factor $\\varepsilon$ (%)')
        if panels == 4:
            axes[3].step(t, alphas, where='pre', color='tab:brown', lw=1.6,
                         label='winding angle $\\alpha_o$ in use')
            axes[3].set_ylim(0.0, np.nanmax(alphas) * 1.15)
            axes[3].set_ylabel('$\\alpha_o$ (deg)')
            axes[3].legend(loc='upper right', fontsize=8)
        axes[-1].set_xlabel('sim time (s)')
        handles, _ = ax.get_legend_handles_labels()
        handles += [Patch(color=shade[mu], alpha=0.5, label=f'ground $\\mu_s$ = {mu:g}')
                    for mu in mus]
        ax.legend(handles=handles, loc='upper right', fontsize=8)
        fig.suptitle(title or f'snake-adapt {scenario.name}: {scenario.description}',
                     fontsize=10)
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
        held = [r.omega_rad_s for r in segment if r.state == 'holding']
        first = next((i for i, r in enumerate(segment) if r.state == 'holding'), None)
        sep = separations.get(mu)
        text = f'cycles {start}..{stop - 1}'
        if held:
            omega = float(np.median(held))
            text += (f', first hold after {first} cycles, held omega = '
                     f'{math.degrees(omega):6.1f} deg/s')
            if sep:
                text += f' ({100.0 * (omega / sep - 1.0):+.1f} % of omega_sep ' \
                        f'({REFERENCE_PROTOCOL}) = ' \
                        f'{math.degrees(sep):.1f} deg/s)'
        else:
            text += f', no hold (last state {segment[-1].state})'
        lines.append(ground_line(mu, text))
    return lines
