"""
The sweep's analysis and reports: ω_sep per μ, Figs. 3-5, the protocol comparison.

The ω_sep per μ_s comes from the study engine (``study_results.separations``, the rule
of ``measures.find_separation``); ``plot_figures`` draws the paper's Figs. 3-5 and
``plot_protocols`` the slip of each protocol at one μ_s, through ``reporting.saved_figure``;
``separation_table`` and ``separation_lines`` are the printed summaries.  No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import os

import numpy as np

from .reporting import ground_line, saved_figure

MEASURE_COLUMNS = ['mu_s', 'mu_k', 'omega_deg_s', 'omega_rad_s', 'celerity_m_s', 'v1x_m_s',
                   'slip_percent', 'com_speed_m_s']
SWEEP_COLUMNS = MEASURE_COLUMNS + ['protocol', 'cycles', 'converged']
SEPARATION_COLUMNS = ['mu_s', 'mu_k', 'omega_sep_deg_s', 'celerity_sep_m_s', 'v1x_sep_m_s',
                      'com_speed_sep_m_s']
FIGURES = ('fig3_propulsion_speed.png', 'fig4_slip_factor.png', 'fig5_com_speed.png')
PROTOCOLS_FIGURE = 'protocols.png'


@dataclass(frozen=True)
class Separation:
    """Point of separation for one μ; the ω fields are None when there is none."""

    mu_s: float
    mu_k: float
    omega_sep_deg_s: float | None
    celerity_sep_m_s: float | None
    v1x_sep_m_s: float | None
    com_speed_sep_m_s: float | None


def sqrt_mu_exponent(seps: list[Separation]) -> float | None:
    """Least-squares slope of log ω_sep against log μ_s over the μ with a separation."""
    pairs = [(s.mu_s, s.omega_sep_deg_s) for s in seps
             if s.omega_sep_deg_s is not None and s.mu_s > 0]
    if len(pairs) < 2:
        return None
    mus, omegas = np.array(pairs).T
    return float(np.polyfit(np.log(mus), np.log(omegas), 1)[0])


def unconverged_summary(points: list) -> list[str]:
    """One warning line per μ_s with steady cells that did not converge."""
    lines = []
    for mu_s in sorted({p.mu_s for p in points}):
        bad = sorted(p.omega_deg_s for p in points if p.mu_s == mu_s and not p.converged)
        if bad:
            cycles = max(p.cycles for p in points if p.mu_s == mu_s)
            listed = ', '.join(f'{w:g}' for w in bad[:6]) + (', ...' if len(bad) > 6 else '')
            lines.append(f'sweep: warning: mu_s = {mu_s:g}: {len(bad)} of '
                         f'{sum(p.mu_s == mu_s for p in points)} cells did not reach a steady '
                         f'cycle in {cycles} cycles (omega_deg_s {listed}); flagged '
                         'converged=false in sweep.csv')
    return lines


def separation_lines(protocol: str, seps: list[Separation]) -> list[str]:
    """One line per μ_s: ω_sep by ``protocol`` and the speeds there (or why there is none)."""
    lines = []
    for sep in seps:
        text = ('no separation (no grip plateau or none on the grid)'
                if sep.omega_sep_deg_s is None else
                f'omega_sep ({protocol}) = {sep.omega_sep_deg_s:7.1f} deg/s, '
                f'c = {sep.celerity_sep_m_s:.3f} m/s, v1x = {sep.v1x_sep_m_s:.3f} m/s')
        lines.append(ground_line(sep.mu_s, text))
    return lines


def plot_figures(points: list, seps: list[Separation], out_dir: str) -> list[str]:
    """Figs. 3-5 of the paper with the separation points marked; returns the paths."""
    protocol = points[0].protocol if points else ''
    mus = sorted({p.mu_s for p in points})
    specs = [('v1x_m_s', 'speed of propulsion $V_{1x}$ (m/s)',
              'Fig. 3  Speed of propulsion vs joint angular frequency', FIGURES[0]),
             ('slip_percent', 'slip factor $\\varepsilon$ (%)',
              'Fig. 4  Slip factor vs joint angular frequency', FIGURES[1]),
             ('com_speed_m_s', 'average CoM velocity $D/T$ (m/s)',
              'Fig. 5  Average velocity of the robot vs joint angular frequency', FIGURES[2])]
    paths = []
    for field, ylabel, title, name in specs:
        path = os.path.join(out_dir, name)
        with saved_figure(path, figsize=(8, 5.2), dpi=110) as (plt, fig, ax):
            colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(mus)))
            if field == 'v1x_m_s':
                row = sorted((p for p in points if p.mu_s == mus[0]),
                             key=lambda p: p.omega_deg_s)
                ax.plot([p.omega_deg_s for p in row], [p.celerity_m_s for p in row], ':',
                        color='black', lw=1.5, label='celerity $c = \\omega/k$')
            for colour, mu in zip(colours, mus):
                row = sorted((p for p in points if p.mu_s == mu), key=lambda p: p.omega_deg_s)
                ax.plot([p.omega_deg_s for p in row], [getattr(p, field) for p in row], '-',
                        color=colour, lw=1.6, label=f'$\\mu_s$ = {mu:g}')
                sep = next(s for s in seps if s.mu_s == mu)
                if sep.omega_sep_deg_s is not None:
                    point = next(p for p in row if p.omega_deg_s == sep.omega_sep_deg_s)
                    ax.plot(point.omega_deg_s, getattr(point, field), 'o', color=colour,
                            markersize=8, markeredgecolor='black', zorder=5)
            ax.plot([], [], 'o', color='white', markeredgecolor='black',
                    label=f'point of separation $\\omega_{{sep}}$ ({protocol})')
            if field == 'v1x_m_s':
                top = max(p.v1x_m_s for p in points)
                ax.set_ylim(0.0, 1.35 * top)
            ax.set_xlabel('joint angular frequency $\\omega$ (deg/s)')
            ax.set_ylabel(ylabel)
            ax.set_title(f'{title}\n({protocol} protocol)', fontsize=11)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8, loc='best')
        paths.append(path)
    return paths


def plot_protocols(points_by_protocol: dict, seps_by_protocol: dict, mu_s: float,
                   path: str) -> str:
    """Slip factor against ω at one μ_s for each protocol, each ω_sep marked."""
    styles = {'ramp': ('tab:blue', '-'), 'steady': ('tab:green', '-'),
              'rest': ('tab:red', '--')}
    with saved_figure(path, figsize=(8, 5.2), dpi=110) as (_, fig, ax):
        omegas = sorted({p.omega_deg_s for points in points_by_protocol.values()
                         for p in points if p.mu_s == mu_s})
        for rank, (name, points) in enumerate(points_by_protocol.items()):
            colour, line = styles.get(name, ('black', '-'))
            row = sorted((p for p in points if p.mu_s == mu_s), key=lambda p: p.omega_deg_s)
            ax.plot([p.omega_deg_s for p in row], [p.slip_percent for p in row], line,
                    color=colour, lw=1.6, label=name)
            sep = next((s for s in seps_by_protocol[name] if s.mu_s == mu_s), None)
            if sep is not None and sep.omega_sep_deg_s is not None:
                point = next(p for p in row if p.omega_deg_s == sep.omega_sep_deg_s)
                ax.plot(point.omega_deg_s, point.slip_percent, 'o', color=colour,
                        markersize=12 - 2.5 * rank, markeredgecolor='black', zorder=5 + rank,
                        label=f'$\\omega_{{sep}}$ ({name}) = {sep.omega_sep_deg_s:.0f}°/s')
            unconverged = [p for p in row if not p.converged]
            if unconverged:
                ax.plot([p.omega_deg_s for p in unconverged],
                        [p.slip_percent for p in unconverged], 'x', color=colour,
                        markersize=4, label=f'{name}: not steady within its max cycles')
        ax.set_xlabel('joint angular frequency $\\omega$ (deg/s)')
        ax.set_ylabel('slip factor $\\varepsilon$ (%)')
        ax.set_title(f'Slip factor by sweep protocol, $\\mu_s$ = {mu_s:g}\n'
                     f'({len(omegas)} values of $\\omega$, {omegas[0]:g}–{omegas[-1]:g}°/s)',
                     fontsize=11)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='lower right')
    return path


def separation_table(seps_by_protocol: dict) -> list[str]:
    """Markdown table: ω_sep (deg/s) per μ_s, one column per protocol, and the exponent."""
    names = list(seps_by_protocol)
    mus = sorted({s.mu_s for seps in seps_by_protocol.values() for s in seps})
    lines = ['| μ_s | ' + ' | '.join(f'ω_sep {n} (°/s)' for n in names) + ' |',
             '|---|' + '---|' * len(names)]
    for mu in mus:
        cells = []
        for name in names:
            sep = next((s for s in seps_by_protocol[name] if s.mu_s == mu), None)
            cells.append('none' if sep is None or sep.omega_sep_deg_s is None
                         else f'{sep.omega_sep_deg_s:.0f}')
        lines.append(f'| {mu:g} | ' + ' | '.join(cells) + ' |')
    exponents = []
    for name in names:
        slope = sqrt_mu_exponent(seps_by_protocol[name])
        exponents.append('–' if slope is None else f'{slope:.3f}')
    lines.append('| fitted exponent of ω_sep ∝ μ_s^x | ' + ' | '.join(exponents) + ' |')
    return lines
