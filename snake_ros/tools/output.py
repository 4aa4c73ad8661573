"""
Result files that are never half-written: atomic writes and an output check before work.

Every tool that writes results (sweep, snake-adapt, study, scripts) uses these, so that a
Ctrl-C, a SIGTERM or a full disk leaves either the old file or the new one, never a
truncated one, and a bad ``--out`` is refused before any simulation runs.  No rclpy.
"""

from __future__ import annotations

import contextlib
import csv
import os
import tempfile


class OutputError(ValueError):
    """An output path that cannot be used; the message is one line naming the path."""


def check_output_dir(path: str, option: str = '--out') -> str:
    """
    Make sure ``path`` is (or can be made) a writable directory; return its absolute path.

    Raises OutputError naming ``option``, the path and the reason: an existing file, a
    location that cannot be created or written (e.g. under /proc).
    """
    if not path:
        raise OutputError(f'{option} = {path!r} is not allowed: give a directory')
    absolute = os.path.abspath(path)
    if os.path.exists(absolute) and not os.path.isdir(absolute):
        raise OutputError(f'{option} = {path!r} is not allowed: it exists and is not a '
                          'directory')
    try:
        os.makedirs(absolute, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=absolute, prefix='.write-test-', delete=True)
        probe.close()
    except OSError as error:
        raise OutputError(f'{option} = {path!r} is not allowed: cannot write there '
                          f'({error.strerror or error})') from None
    return absolute


@contextlib.contextmanager
def atomic_open(path: str, mode: str = 'w', **kwargs):
    """
    Open a temporary file beside ``path``; rename it onto ``path`` only on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` keeps its previous content.
    """
    directory = os.path.dirname(os.path.abspath(path))
    descriptor, temporary = tempfile.mkstemp(dir=directory, prefix=f'.{os.path.basename(path)}.',
                                             suffix='.tmp')
    try:
        # mkstemp makes the file 0600; give it the mode open() would have (0666 less umask).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        with os.fdopen(descriptor, mode, **kwargs) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise


def format_float(value) -> str:
    """
    Shortest text that reads back as the same float; '' for None.

    ``repr`` of a float is already the shortest round-trip form; values that were computed
    (e.g. 0.2 * 0.8 = 0.16000000000000003) are rounded to 12 significant digits first, so
    CSVs carry no float noise while keeping far more precision than any measure has.
    """
    if value is None:
        return ''
    number = float(value)
    rounded = float(f'{number:.12g}')
    return repr(rounded)


def write_csv_atomic(path: str, columns: list[str], rows) -> None:
    """
    Write ``rows`` (objects with attributes, or dicts, named by ``columns``) atomically.

    Floats go through :func:`format_float`; str and bool values are written as they are.
    """
    with atomic_open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell_text(row[c] if isinstance(row, dict) else getattr(row, c))
                             for c in columns])


def _cell_text(value) -> str:
    if value is None:
        return ''
    if isinstance(value, (bool, str)):
        return str(value).lower() if isinstance(value, bool) else value
    if isinstance(value, int):
        return str(value)
    return format_float(value)


def savefig_atomic(fig, path: str, **kwargs) -> None:
    """``fig.savefig`` through a temporary file, so a figure is whole or absent."""
    extension = os.path.splitext(path)[1].lstrip('.') or 'png'
    with atomic_open(path, 'wb') as stream:
        fig.savefig(stream, format=extension, **kwargs)
