"""
What a study writes and prints: study.csv, separation.csv, best.csv and the summary.

Functions of a ``study.Study`` whose cells are all done: ``write_results`` writes the three
tables (each atomically, through ``output``), ``separations`` and ``best`` compute them, and
``run_summary`` and ``best_lines`` are the lines the CLI prints.  No rclpy.
"""

from __future__ import annotations

import os

from .output import atomic_open, write_csv_atomic
from .study_grid import format_value
from .sweep_report import SEPARATION_COLUMNS
from ..model.measures import find_separation

GROUND_AXES = ('mu_s', 'mu_k_ratio')


def write_study_csv(study) -> str:
    """study.csv: every cell in grid order (atomically)."""
    if not study.done.all():
        raise RuntimeError(f'{int((~study.done).sum())} cells are not done')
    path = os.path.join(study.out_dir, 'study.csv')
    with atomic_open(path, 'w', encoding='utf-8') as stream:
        stream.write(','.join(study.columns) + '\n')
        for cell in range(study.grid.num_cells):
            stream.write(study.lines[cell])
    return path


def separations(study, groups=None) -> list[dict]:
    """One row per group (all, or those of ``groups``): ω_sep and the measures there."""
    rows = []
    omegas = list(study.grid.omega_deg)
    for group in (study.grid.groups if groups is None else groups):
        cells = study.grid.group_cells(group.index)
        block = study.floats[cells.start:cells.stop]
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
        unconverged = ~study.converged[cells.start:cells.stop]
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
    """study.csv, separation.csv and best.csv (each atomically); returns the tables."""
    write_study_csv(study)
    seps = separations(study)
    write_csv_atomic(os.path.join(study.out_dir, 'separation.csv'),
                     separation_columns(study), seps)
    best_columns, best_rows = best(study, seps)
    write_csv_atomic(os.path.join(study.out_dir, 'best.csv'), best_columns, best_rows)
    return {'separation': seps, 'best': best_rows, 'best_columns': best_columns}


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
