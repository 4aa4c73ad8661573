"""
What a study writes and prints: study.csv, separation.csv, best.csv and the summary.

Functions of a ``study.Study`` whose cells are all done: ``write_results`` writes the three
tables (each atomically, through ``output``), ``separations`` and ``best`` compute them, and
``run_summary`` and ``best_lines`` are the lines the CLI prints.  No rclpy.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from . import study_search
from .output import atomic_open, write_csv_atomic
from .reporting import saved_figure
from .study_grid import format_value
from .sweep_report import SEPARATION_COLUMNS
from ..model.measures import find_separation

GROUND_AXES = ('mu_s', 'mu_k_ratio')
SEPARATION_FIGURE = 'separation.png'
ESTIMATE_BUDGET_S = 1.5          # wall time of the warm-up cells that measure this machine


def write_study_csv(study) -> str:
    """study.csv: every cell in grid order (a search: every cell it ran), atomically."""
    if study.find is None and not study.done.all():
        raise RuntimeError(f'{int((~study.done).sum())} cells are not done')
    path = os.path.join(study.out_dir, 'study.csv')
    with atomic_open(path, 'w', encoding='utf-8') as stream:
        stream.write(','.join(study.columns) + '\n')
        for cell in range(study.grid.num_cells):
            if study.done[cell]:
                stream.write(study.lines[cell])
    return path


def separations(study, groups=None) -> list[dict]:
    """
    One row per group (all, or those of ``groups``): ω_sep and the measures there.

    The rule applies to the cells done: every ω of the grid, or those a search ran.
    """
    rows = []
    grid_omegas = np.asarray(study.grid.omega_deg, dtype=float)
    for group in (study.grid.groups if groups is None else groups):
        cells = study.grid.group_cells(group.index)
        done = study.done[cells.start:cells.stop]
        block = study.floats[cells.start:cells.stop][done]
        omegas = grid_omegas[done]
        index = (find_separation(omegas, block[:, 4]) if len(omegas) >= 2 else None)
        row = dict(group.values)
        row.setdefault('mu_s', group.robot.mu_s)
        row['mu_k'] = group.robot.mu_k
        sep = None if index is None else block[index]
        row['omega_sep_deg_s'] = None if sep is None else float(sep[0])
        row['celerity_sep_m_s'] = None if sep is None else float(sep[2])
        row['v1x_sep_m_s'] = None if sep is None else float(sep[3])
        row['com_speed_sep_m_s'] = None if sep is None else float(sep[5])
        row['protocol'] = study.protocol
        unconverged = ~study.converged[cells.start:cells.stop][done]
        row['unconverged_cells'] = int(unconverged.sum())
        # Those that bear on ω_sep: at or below it (all of them when there is none).
        row['unconverged_to_sep'] = int(unconverged[:len(omegas) if index is None
                                                    else index + 1].sum())
        rows.append(row)
    return rows


def separation_columns(study) -> list[str]:
    """Columns of separation.csv: the group axes, the separation measures, the flags."""
    names = [a.name for a in study.grid.group_axes]
    return names + [c for c in SEPARATION_COLUMNS if c not in names] + \
        ['protocol', 'unconverged_cells', 'unconverged_to_sep']


def best(study, separations: list[dict]) -> tuple[list[str], list[dict]]:
    """
    Find, for each ground, the group with the highest CoM speed at separation.

    A ground is a μ_s, and μ_k/μ_s if it is on the grid; ties go to the first in grid
    order.
    """
    names = [a.name for a in study.grid.group_axes]
    ground = [n for n in names if n in GROUND_AXES] or ['mu_s']
    others = [n for n in names if n not in GROUND_AXES]
    columns = ground + [c for c in ('mu_k',) if c not in ground] + others + \
        ['omega_sep_deg_s', 'celerity_sep_m_s', 'v1x_sep_m_s', 'com_speed_sep_m_s',
         'protocol', 'groups', 'groups_with_separation']
    by_ground: dict[tuple, list[dict]] = {}
    for row in separations:
        by_ground.setdefault(tuple(row[n] for n in ground), []).append(row)
    table = []
    for key, rows in by_ground.items():
        found = [r for r in rows if r['com_speed_sep_m_s'] is not None]
        winner = max(found, key=lambda r: r['com_speed_sep_m_s']) if found else None
        out = dict(zip(ground, key))
        out['mu_k'] = rows[0]['mu_k']
        for column in columns[len(ground) + (0 if 'mu_k' in ground else 1):]:
            out[column] = None if winner is None else winner.get(column)
        out['protocol'] = study.protocol
        out['groups'] = len(rows)
        out['groups_with_separation'] = len(found)
        table.append(out)
    return columns, table


def write_results(study) -> dict:
    """study.csv, separation.csv, best.csv and separation.png (each atomically)."""
    write_study_csv(study)
    seps = separations(study)
    write_csv_atomic(os.path.join(study.out_dir, 'separation.csv'),
                     separation_columns(study), seps)
    best_columns, best_rows = best(study, seps)
    write_csv_atomic(os.path.join(study.out_dir, 'best.csv'), best_columns, best_rows)
    plot_separation(study, seps, os.path.join(study.out_dir, SEPARATION_FIGURE))
    return {'separation': seps, 'best': best_rows, 'best_columns': best_columns}


def plot_separation(study, seps: list[dict], path: str) -> str:
    """
    separation.csv against its axes: ω_sep over the first group axis with most values.

    One line per combination of the other group axes (the first 12, then a note);
    groups without a separation are gaps.
    """
    axes = list(study.grid.group_axes)
    x_axis = max(axes, key=len) if axes else None
    others = [a.name for a in axes if a is not x_axis]
    lines: dict[tuple, list] = {}
    for row in seps:
        key = tuple(row[n] for n in others)
        x = row[x_axis.name] if x_axis else 0.0
        y = row['omega_sep_deg_s']
        lines.setdefault(key, []).append((x, math.nan if y is None else y))
    with saved_figure(path, figsize=(8, 5.2), dpi=110) as (plt, fig, ax):
        colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(1, min(len(lines), 12))))
        for colour, (key, points) in zip(colours, list(lines.items())[:12]):
            xs, ys = zip(*sorted(points))
            label = ', '.join(f'{n} = {format_value(v)}' for n, v in zip(others, key))
            ax.plot(xs, ys, 'o-', color=colour, lw=1.4, markersize=4, label=label or None)
        if len(lines) > 12:
            ax.plot([], [], ' ', label=f'... {len(lines) - 12} more lines in separation.csv')
        ax.set_xlabel(x_axis.name if x_axis else '(one group)')
        ax.set_ylabel('point of separation $\\omega_{sep}$ (deg/s)')
        how = 'searched' if study.find else 'full scan'
        ax.set_title(f'Point of separation ({study.protocol} protocol, {how})', fontsize=11)
        ax.grid(True, alpha=0.3)
        if others:
            ax.legend(fontsize=7, loc='best')
    return path


def warnings(study, tables: dict) -> list[str]:
    """
    Return the warning lines about the results.

    A ramp whose ω_sep is the first ω of the grid (its steps of ω may be too coarse to
    resolve separation), and searched groups whose slip is not monotone.
    """
    lines = []
    omegas = study.grid.omega_deg
    if study.protocol == 'ramp' and len(omegas) >= 2:
        first = [r for r in tables['separation'] if r['omega_sep_deg_s'] == float(omegas[0])]
        if first:
            step = float(omegas[1]) - float(omegas[0])
            lines.append(f'study: warning: {len(first)} of {len(tables["separation"])} groups '
                         f'separate at the first omega of the grid ({omegas[0]:g} deg/s) '
                         f'under the ramp protocol: its first step of omega ({step:g} deg/s) '
                         'may be too coarse to resolve separation (each step adds slip); '
                         'use a finer omega_deg grid or the steady protocol')
    return lines + search_warnings(study, 'study')


def search_warnings(study, prog: str) -> list[str]:
    """One line if searched groups have slip back at the plateau above the first crossing."""
    if study.find is None or study.protocol == 'ramp':
        return []
    flagged = study.non_monotone_groups()
    if not flagged:
        return []
    where = '; '.join(', '.join(f'{k} = {format_value(v)}' for k, v in g.values.items())
                      for g in flagged[:3])
    return [f'{prog}: warning: {len(flagged)} searched groups have slip back at the plateau '
            f"above their first crossing ({where}{'; ...' if len(flagged) > 3 else ''}): their "
            'omega_sep is the first crossing that the coarse pass and the bisection found; a '
            'full scan checks it']


def estimate(study, budget_s: float = ESTIMATE_BUDGET_S) -> dict:
    """
    Estimate what the pending cells will cost on this machine, from a short warm-up.

    Compiles the kernels, then runs sample pending cells (steady/rest; for ramp one
    cycle each) for about ``budget_s`` to measure integration steps per second and, for
    steady, the cycles per cell.  Returns cells to run, steps, compute seconds and the
    journal bytes.
    """
    from .study_exec import simulate, warm_up
    warm_up()
    grid = study.grid
    n = len(grid.omega_deg)
    if study.find is None:
        cells = np.flatnonzero(~study.done)
    else:
        per_group = study_search.estimated_cells(n, study.protocol)
        searched = {g.index for g in study.searched_groups()}
        pending_groups = [g.index for g in grid.groups if g.index not in searched]
        cells = np.array([c for g in pending_groups for c in grid.group_cells(g)])
    count = float(len(cells)) if study.find is None else len(pending_groups) * per_group
    if len(cells) == 0:
        return {'cells': 0.0, 'steps': 0.0, 'compute_s': 0.0, 'journal_bytes': 0.0,
                'rate': math.nan, 'samples': 0}
    rng = np.random.default_rng(1)
    sample = cells[rng.permutation(len(cells))[:64]]
    protocol = 'rest' if study.protocol == 'ramp' else study.protocol
    settle = 0 if study.protocol == 'ramp' else study.settle_cycles
    steps_done = cycles = seconds = 0.0
    line_bytes = []
    taken = 0
    for cell in sample:
        group, omega_deg = grid.cell(int(cell))
        started = time.perf_counter()
        measures = simulate(group.robot, group.gait, protocol, (omega_deg,), settle,
                            study.max_cycles)[0]
        seconds += time.perf_counter() - started
        steps_done += measures[6] * _steps_per_cycle(group, omega_deg)
        cycles += measures[6]
        line_bytes.append(len(f'{int(cell)},') + len(study.row(int(cell), measures)))
        taken += 1
        if seconds > budget_s and taken >= 2:
            break
    rate = steps_done / seconds if seconds > 0 else math.nan
    if study.protocol == 'steady':
        cycles_per_cell = cycles / taken
    else:
        cycles_per_cell = (study.settle_cycles or 0) + 1
    per_cell = [_steps_per_cycle(*grid.cell(int(c))) for c in cells]
    steps = cycles_per_cell * float(np.mean(per_cell)) * count
    return {'cells': count, 'steps': steps, 'compute_s': steps / rate,
            'journal_bytes': float(np.mean(line_bytes)) * count, 'rate': rate,
            'samples': taken}


def _steps_per_cycle(group, omega_deg: float) -> int:
    """Integration steps of one cycle at ω (deg/s), as the protocols take them."""
    from ..model.runner import GaitRunner
    return GaitRunner(group.robot, group.gait).step_for(math.radians(omega_deg))[0]


def cost_line(study, cost: dict, workers) -> str:
    """Say what a study will cost before it starts: cells, time here, journal size."""
    what = (f"{cost['cells']:,.0f} cells" if study.find is None else
            f"about {cost['cells']:,.0f} of the {study.grid.num_cells:,} cells "
            f'(a search for separation)')
    if cost['cells'] == 0:
        return f'study: nothing to run ({study.protocol} protocol): every cell is done'
    compute = cost['compute_s']
    wall = (f'about {_duration(compute / workers)} on {workers} workers'
            if workers else f'{_duration(compute)} divided by the number of workers')
    return (f'study: {what} ({study.protocol} protocol): {wall} '
            f"({_duration(compute)} of compute at {cost['rate'] / 1e6:.2f} M steps/s, measured "
            f"here on {cost['samples']} cells); journal about "
            f"{cost['journal_bytes'] / 1e6:.1f} MB")


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return 'unknown time'
    if seconds < 120:
        return f'{seconds:.0f} s'
    if seconds < 7200:
        return f'{seconds / 60:.0f} min'
    return f'{seconds / 3600:.1f} h'


def run_summary(study, stats: dict, runner) -> list[str]:
    """Say what the run cost: cells, tasks, wall time and rate, worker processes, warm-ups."""
    lines = []
    n = stats['tasks']
    cells = sum(stats['processes'].values())
    rate = cells / stats['wall_s'] if stats['wall_s'] > 0 else float('nan')
    lines.append(f'study: {cells} cells in {n} tasks ({study.protocol} protocol) in '
                 f"{stats['wall_s']:.1f} s wall on {runner.address}: {rate:.1f} cells/s; "
                 f"{len(stats['processes'])} worker processes ran them")
    warm = dict(stats['warm_ups'])
    if runner.parent_warm_up_s > 0:
        lines.append(f'numba warm-up: {runner.parent_warm_up_s:.2f} s once in the study '
                     'process, inherited by the forked pool workers')
    elif warm:
        values = list(warm.values())
        lines.append(f'numba warm-up: {len(values)} worker processes, '
                     f'{sum(values) / len(values):.2f} s each on average (max '
                     f'{max(values):.2f} s), once per process, not per task')
    else:
        lines.append('numba warm-up: none needed (the workers were already warm)')
    return lines


def best_lines(study, tables: dict) -> list[str]:
    """One line per ground: the fastest gait at separation, or that none separates."""
    lines = []
    for row in tables['best']:
        ground = ', '.join(f'{k} = {format_value(row[k])}' for k in tables['best_columns']
                           if k in GROUND_AXES and k in row)
        if row['omega_sep_deg_s'] is None:
            lines.append(f'{ground}: no separation on the grid for any gait')
            continue
        gait = ', '.join(f'{a.name} = {format_value(row[a.name])}'
                         for a in study.grid.group_axes if a.name not in GROUND_AXES)
        lines.append(f"{ground}: fastest {gait or 'gait'}: omega_sep = "
                     f"{row['omega_sep_deg_s']:.1f} deg/s, CoM speed "
                     f"{row['com_speed_sep_m_s']:.4f} m/s ({study.protocol})")
    return lines
