"""
What the tools' reports share: progress bars, figures, CSV rows and summary lines.

The sweep, ``snake-adapt`` and the study write their results through these, so that every
progress bar goes to stderr the same way, every figure is drawn off-screen (Agg) and saved
whole or not at all (``output.savefig_atomic``), every CSV is written atomically with
floats by ``output.format_float``, and a line about one ground starts the same way.
No rclpy.
"""

from __future__ import annotations

import contextlib
import csv
import sys
from typing import Optional

from .output import savefig_atomic


class _Silent:
    """A progress bar that shows nothing."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True, initial: int = 0,
                 smoothing: Optional[float] = None):
    """
    Make a progress bar: ``update(n)`` and ``close()``.

    A tqdm bar on stderr, or a silent one when not ``enabled`` or without tqdm (a
    declared dependency).
    """
    try:
        from tqdm import tqdm
    except ImportError:
        enabled = False
    if not enabled:
        return _Silent()
    options = {} if smoothing is None else {'smoothing': smoothing}
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr,
                dynamic_ncols=True, **options)


def pyplot():
    """matplotlib.pyplot on the off-screen Agg backend."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


@contextlib.contextmanager
def saved_figure(path: str, *subplots, **options):
    """
    Draw a figure for ``path``: ``plt.subplots(*subplots, **options)`` as (plt, fig, axes).

    On leaving the block the figure is laid out and saved atomically to ``path``; it is
    closed in any case.
    """
    plt = pyplot()
    fig, axes = plt.subplots(*subplots, **options)
    try:
        yield plt, fig, axes
        fig.tight_layout()
        savefig_atomic(fig, path)
    finally:
        plt.close(fig)


def read_rows(path: str) -> list[dict]:
    """Read the rows of a CSV file with a header line, as dicts of text."""
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def ground_line(mu_s: float, text: str) -> str:
    """Start a summary line about the ground of static friction ``mu_s``."""
    return f'mu_s = {mu_s:4.2f}: {text}'
