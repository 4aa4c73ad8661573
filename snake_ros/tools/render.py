"""
Pictures of the snake from module poses (matplotlib, no rclpy).

``render_snapshots`` draws the robot at several instants, oldest lightest, with the
path of its CoM; the input is what the simulator publishes on ``module_poses``:
each module's centre (x, y) and heading θ in the world, m and rad.
"""

from __future__ import annotations

import numpy as np


def module_segments(centres: np.ndarray, headings: np.ndarray, module_length: float,
                    contact_offset: float) -> np.ndarray:
    """Start and end points of each module, (p, 2, 2), from centres G_j and headings θ_j."""
    direction = np.stack([np.cos(headings), np.sin(headings)], axis=-1)
    start = centres - contact_offset * direction
    end = start + module_length * direction
    return np.stack([start, end], axis=1)


def render_snapshots(path: str, snapshots, module_length: float, contact_offset: float,
                     com_path=None, title: str = '', times=None) -> str:
    """Write a PNG of the robot at each snapshot (a list of (centres (p,2), headings (p,)))."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(9, 4.2), dpi=110)
    shades = np.linspace(0.25, 1.0, len(snapshots))
    for index, ((centres, headings), shade) in enumerate(zip(snapshots, shades)):
        centres = np.asarray(centres, dtype=float)
        segments = module_segments(centres, np.asarray(headings, dtype=float), module_length,
                                   contact_offset)
        colour = plt.cm.Greens(shade)
        ax.add_collection(LineCollection(segments, colors=[colour], linewidths=5,
                                         capstyle='round'))
        ax.plot(centres[:, 0], centres[:, 1], 'o', color='black', markersize=2)
        ax.plot(*segments[0, 0], 'o', color='firebrick', markersize=5)   # the nose
        if times is not None:
            ax.annotate(f'{times[index]:.1f} s', segments[0, 0], textcoords='offset points',
                        xytext=(0, 8), ha='center', fontsize=7)
    if com_path is not None:
        com_path = np.asarray(com_path, dtype=float)
        ax.plot(com_path[:, 0], com_path[:, 1], '--', color='steelblue', lw=1,
                label='path of the CoM')
    ax.plot([], [], 'o', color='firebrick', label='head (nose)')
    ax.legend(loc='upper right', fontsize=8)
    ax.set_aspect('equal')
    ax.autoscale_view()
    ax.margins(0.08)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    from .output import savefig_atomic
    try:
        savefig_atomic(fig, path)      # the figure is whole or absent
    finally:
        plt.close(fig)
    return path
