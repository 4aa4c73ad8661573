"""Atomic result files and the output-directory check (snake_ros.tools.output)."""

import os

import pytest
from snake_ros.tools.output import (atomic_open, check_output_dir, format_float, OutputError,
                                    write_csv_atomic)


def test_interrupted_write_keeps_old_file(tmp_path):
    path = tmp_path / 'a.csv'
    path.write_text('old\n')
    with pytest.raises(KeyboardInterrupt):
        with atomic_open(str(path)) as stream:
            stream.write('half')
            raise KeyboardInterrupt
    assert path.read_text() == 'old\n'
    assert os.listdir(tmp_path) == ['a.csv']


def test_csv_is_written_whole_without_float_noise(tmp_path):
    path = tmp_path / 'b.csv'
    write_csv_atomic(str(path), ['x', 'flag', 'n', 'none'],
                     [{'x': 0.2 * 0.8, 'flag': True, 'n': 3, 'none': None}])
    assert path.read_text().splitlines() == ['x,flag,n,none', '0.16,true,3,']
    assert format_float(0.26759123456789) == '0.267591234568'


def test_output_dir_errors_name_the_option(tmp_path):
    existing = tmp_path / 'file'
    existing.write_text('')
    with pytest.raises(OutputError, match=r'--out = .*exists and is not a directory'):
        check_output_dir(str(existing))
    with pytest.raises(OutputError, match=r"--out = '/proc/x' is not allowed: cannot write"):
        check_output_dir('/proc/x')
    made = check_output_dir(str(tmp_path / 'new' / 'dir'))
    assert os.path.isdir(made) and os.listdir(made) == []


def test_written_files_get_the_usual_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        path = tmp_path / 'c.csv'
        with atomic_open(str(path)) as stream:
            stream.write('x\n')
    finally:
        os.umask(umask)
    assert (path.stat().st_mode & 0o777) == 0o644
