"""
The sweep writes, byte for byte, what it wrote before it became a study-engine preset.

The reference CSVs in test/data/sweep_main were written by main's own sweep (see the
README there); this is a regression check of the plumbing (grid values, μ_k, order,
rounding, the separation table) for each protocol and for one and two workers, not a
check of the physics (test_protocols.py and test_invariants.py do that).
"""

import os

import pytest
from snake_ros.tools import sweep

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data', 'sweep_main')
CASES = {
    'ramp': ['--mu-s', '0.3,0.6', '--omega-deg', '100:1000:10'],
    'steady': ['--protocol', 'steady', '--mu-s', '0.4', '--omega-deg', '200:1200:6',
               '--max-cycles', '10'],
    'rest': ['--protocol', 'rest', '--mu-s', '0.4', '--omega-deg', '200:1200:6',
             '--settle-cycles', '2'],
}


@pytest.mark.parametrize('jobs', ['1', '2'])
@pytest.mark.parametrize('name', sorted(CASES))
def test_sweep_csvs_are_those_of_the_sweep_before(tmp_path, capsys, name, jobs):
    assert sweep.main([*CASES[name], '--jobs', jobs, '--no-progress', '--out',
                       str(tmp_path)]) == 0
    for csv_name in ('sweep.csv', 'separation.csv'):
        with open(os.path.join(DATA, name, csv_name), 'rb') as stream:
            assert (tmp_path / csv_name).read_bytes() == stream.read(), (name, csv_name)
    # the study journal that the run kept is gone once the results are written
    assert not (tmp_path / 'journal.csv').exists() and not (tmp_path / 'study.json').exists()
