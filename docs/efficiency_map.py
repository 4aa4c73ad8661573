#!/usr/bin/env python3
"""
Draw the efficiency map figure from a finished study and print a summary table.

The study runs over (mu_s, winding_angle_deg, wave_number); the figure goes to
docs/figures/efficiency_map.png, the summary table to stdout.

    snake-study --study config/studies/efficiency_map.yaml --out study_out/efficiency_map
    .venv/bin/python docs/efficiency_map.py study_out/efficiency_map [--out FILE.png]

Top row: ω_sep (deg/s); bottom row: the CoM speed at separation (m/s); one column per
K_n.  White dots mark the fastest α_o for each μ_s, the dashed line the paper's α_o = 30°.
"""

import argparse
import csv
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from snake_ros.tools.output import savefig_atomic  # noqa: E402

DEFAULT_ALPHA_DEG = 30.0


def read_separation(path):
    with open(path, newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    for name in ('mu_s', 'winding_angle_deg', 'wave_number'):
        if not rows or name not in rows[0]:
            raise SystemExit(f'{path}: needs a study over mu_s, winding_angle_deg and '
                             f'wave_number ({name} missing)')
    return rows


def tables(rows):
    """{K_n: (mu values, alpha values, ω_sep grid, speed grid)}, NaN where no separation."""
    out = {}
    for k in sorted({float(r['wave_number']) for r in rows}):
        mine = [r for r in rows if float(r['wave_number']) == k]
        mus = sorted({float(r['mu_s']) for r in mine})
        alphas = sorted({float(r['winding_angle_deg']) for r in mine})
        omega = np.full((len(alphas), len(mus)), np.nan)
        speed = np.full_like(omega, np.nan)
        for r in mine:
            i, j = alphas.index(float(r['winding_angle_deg'])), mus.index(float(r['mu_s']))
            if r['omega_sep_deg_s']:
                omega[i, j] = float(r['omega_sep_deg_s'])
                speed[i, j] = float(r['com_speed_sep_m_s'])
        out[k] = (np.array(mus), np.array(alphas), omega, speed)
    return out


def summary(maps):
    """Lines: for each K_n and μ_s, the fastest α_o and how α_o = 30° compares."""
    lines = ['K_n  mu_s  fastest alpha_o  omega_sep  CoM speed | alpha_o=30: omega_sep  '
             'CoM speed  (of fastest)']
    for k, (mus, alphas, omega, speed) in maps.items():
        for j, mu in enumerate(mus):
            column = speed[:, j]
            if np.all(np.isnan(column)):
                lines.append(f'{k:3g}  {mu:4.2f}  no separation on the grid')
                continue
            best = int(np.nanargmax(column))
            text = (f'{k:3g}  {mu:4.2f}  {alphas[best]:13g}°  {omega[best, j]:7.0f}  '
                    f'{speed[best, j]:9.3f}')
            if DEFAULT_ALPHA_DEG in alphas:
                i = list(alphas).index(DEFAULT_ALPHA_DEG)
                text += (f' | {omega[i, j]:19.0f}  {speed[i, j]:9.3f}  '
                         f'({100 * speed[i, j] / speed[best, j]:.0f} %)')
            lines.append(text)
    return lines


def plot(maps, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ks = list(maps)
    fig, axes = plt.subplots(2, len(ks), figsize=(5.2 * len(ks), 8.4), dpi=110,
                             squeeze=False)
    for col, k in enumerate(ks):
        mus, alphas, omega, speed = maps[k]
        for row, (grid, label, cmap) in enumerate(
                ((omega, '$\\omega_{sep}$ (deg/s)', 'magma'),
                 (speed, 'CoM speed at separation (m/s)', 'viridis'))):
            ax = axes[row][col]
            mesh = ax.pcolormesh(_edges(mus), _edges(alphas), grid, cmap=cmap,
                                 shading='flat')
            fig.colorbar(mesh, ax=ax, label=label)
            best = [np.nanargmax(speed[:, j]) if not np.all(np.isnan(speed[:, j])) else None
                    for j in range(len(mus))]
            xs = [mu for mu, b in zip(mus, best) if b is not None]
            ys = [alphas[b] for b in best if b is not None]
            ax.plot(xs, ys, 'o', color='white', markeredgecolor='black', markersize=7,
                    label='fastest $\\alpha_o$ for each $\\mu_s$')
            ax.axhline(DEFAULT_ALPHA_DEG, color='white', ls='--', lw=1.2,
                       label="paper's $\\alpha_o$ = 30°")
            ax.set_xlabel('static friction $\\mu_s$ ($\\mu_k = 0.8\\,\\mu_s$)')
            ax.set_ylabel('winding angle $\\alpha_o$ (deg)')
            ax.set_title(f"$K_n$ = {k:g}: {label.split(' (')[0]}")
            if row == 0 and col == 0:
                ax.legend(fontsize=8, loc='upper right', framealpha=0.7)
    fig.suptitle('Efficiency map, steady protocol: point of separation over '
                 '($\\mu_s$, $\\alpha_o$)')
    fig.tight_layout()
    savefig_atomic(fig, path)
    plt.close(fig)


def _edges(values):
    values = np.asarray(values, dtype=float)
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    middle = (values[1:] + values[:-1]) / 2
    return np.concatenate(([2 * values[0] - middle[0]], middle, [2 * values[-1] - middle[-1]]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('study_dir', help='--out directory of a finished study')
    parser.add_argument('--out', default=os.path.join(ROOT, 'docs', 'figures',
                                                      'efficiency_map.png'))
    args = parser.parse_args(argv)
    maps = tables(read_separation(os.path.join(args.study_dir, 'separation.csv')))
    plot(maps, args.out)
    print('\n'.join(summary(maps)))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
