"""
``--find separation``: the search finds the full scan's ω_sep (no ROS).

- the rule itself, on synthetic slip curves: a single crossing anywhere on grids of any
  size gives the full scan's ω_sep; a spike above the threshold that returns to the
  plateau is found as the first crossing and the group is flagged;
- the study: a (mu_s, winding_angle_deg, wave_number) study, steady protocol, searched,
  writes the full scan's best.csv byte for byte and its separation.csv but for the counts
  of unconverged cells (of the cells run), and its study.csv rows are rows of the full scan;
- the sweep: the default (ramp) sweep and a steady sweep, searched, write the full scan's
  separation.csv (test_sweep.py); ``--resolution`` searches a finer ω grid.
"""

import csv

import numpy as np
import pytest
from snake_ros.model.separation import find_separation
from snake_ros.tools import study, study_search, sweep


def _rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def _search(slips):
    """Drive next_indices over a slip curve; return the indices it evaluated."""
    known = {}
    while True:
        wanted = study_search.next_indices(known, len(slips))
        if not wanted:
            return known
        assert not set(wanted) & set(known), 'a cell asked for twice'
        for i in wanted:
            known[i] = float(slips[i])


def _sep(omegas, slips, known=None):
    idx = sorted(known) if known is not None else range(len(slips))
    index = find_separation(np.asarray(omegas)[list(idx)], np.asarray(slips)[list(idx)])
    return None if index is None else float(np.asarray(omegas)[list(idx)][index])


@pytest.mark.parametrize('n', [2, 3, 17, 50, 150, 250, 1000])
def test_a_single_crossing_anywhere_gives_the_full_scan_separation(n):
    omegas = 20.0 * np.arange(1, n + 1)
    rng = np.random.default_rng(n)
    for cross in list(range(1, min(n, 40))) + list(rng.integers(1, n, 20)) + [n]:
        plateau = 3.0 + rng.random()
        slips = plateau + rng.uniform(-0.5, 0.95, n)        # within the 1 pp rule ...
        slips[0] = plateau
        slips[cross:] = plateau + 1.0 + 5.0 * rng.random(n - cross) + 1e-9  # ... then past it
        known = _search(slips)
        assert _sep(omegas, slips, known) == _sep(omegas, slips), (n, cross)
        assert not study_search.non_monotone(known)
        if n >= 150:
            assert len(known) <= 26, len(known)        # far fewer than the n cells


def test_no_plateau_and_no_crossing_are_the_full_scan_answers_too():
    omegas = 20.0 * np.arange(1, 251)
    for slips in (np.full(250, 80.0), np.full(250, 3.5)):
        known = _search(slips)
        assert _sep(omegas, slips, known) is None and _sep(omegas, slips) is None
    assert len(_search(np.full(250, 80.0))) == 3         # the first round only


def test_a_spike_above_the_threshold_is_the_first_crossing_and_is_flagged():
    omegas = 20.0 * np.arange(1, 101)
    slips = np.full(100, 3.0)
    slips[7] = 9.0                     # a coarse ω above the threshold, then the plateau
    slips[60:] = 20.0
    known = _search(slips)
    assert _sep(omegas, slips, known) == _sep(omegas, slips) == omegas[6]
    assert study_search.non_monotone(known)


def test_resolution_makes_a_finer_grid_over_the_same_range():
    assert study_search.search_grid((20.0, 40.0, 1000.0), 5.0)[:3] == (20.0, 25.0, 30.0)
    assert study_search.search_grid((20.0, 1000.0), 5.0)[-1] == 1000.0
    with pytest.raises(ValueError, match='--resolution'):
        study_search.search_grid((20.0, 1000.0), 0.0)
    with pytest.raises(ValueError, match='--resolution'):
        study_search.search_grid((20.0, 1000.0), 1e-4)


STUDY = ['--grid', 'mu_s=0.3,0.7', '--grid', 'winding_angle_deg=10,30,50',
         '--grid', 'wave_number=1,2', '--grid', 'omega_deg=40:2440:25', '--protocol',
         'steady', '--no-progress', '--jobs', '2']


def test_a_searched_study_writes_the_full_scan_tables(tmp_path, capsys):
    full, searched = tmp_path / 'full', tmp_path / 'searched'
    assert study.main(STUDY + ['--out', str(full)]) == 0
    assert study.main(STUDY + ['--out', str(searched), '--find', 'separation']) == 0
    out = capsys.readouterr().out
    assert (searched / 'best.csv').read_bytes() == (full / 'best.csv').read_bytes()
    # separation.csv: the same rows but for the counts of unconverged cells, which count
    # the cells that were run

    def table(out):
        rows = _rows(out / 'separation.csv')
        return [{k: v for k, v in r.items() if not k.startswith('unconverged')} for r in rows]
    assert table(searched) == table(full)
    rows_full = (full / 'study.csv').read_text().splitlines()
    rows_searched = (searched / 'study.csv').read_text().splitlines()
    assert rows_searched[0] == rows_full[0]
    assert set(rows_searched[1:]) < set(rows_full[1:])
    assert len(rows_searched) - 1 < 0.6 * (len(rows_full) - 1)
    assert 'a search for separation' in out
    assert (searched / 'separation.png').read_bytes()[:4] == b'\x89PNG'
    # the separation rows name a ω_sep in every group (the grid reaches past it)
    seps = (searched / 'separation.csv').read_text().splitlines()[1:]
    assert len(seps) == 12 and all(line.split(',')[4] for line in seps)


def test_resume_finishes_a_search(tmp_path):
    out = tmp_path / 'o'
    argv = ['--grid', 'mu_s=0.4,0.8', '--grid', 'omega_deg=40:2000:50', '--protocol', 'rest',
            '--no-progress', '--jobs', '1', '--find', 'separation']
    assert study.main(argv + ['--out', str(tmp_path / 'whole')]) == 0
    assert study.main(argv + ['--out', str(out)]) == 0
    journal = (out / 'journal.csv').read_text().splitlines(keepends=True)
    (out / 'journal.csv').write_text(''.join(journal[:5]))
    (out / 'separation.csv').unlink()
    assert study.main(argv + ['--out', str(out), '--resume']) == 0
    for name in ('study.csv', 'separation.csv', 'best.csv'):
        assert (out / name).read_bytes() == (tmp_path / 'whole' / name).read_bytes(), name


def test_sweep_resolution_searches_between_the_given_values(tmp_path):
    common = ['--protocol', 'rest', '--mu-s', '0.6', '--no-progress', '--jobs', '1']
    assert sweep.main(common + ['--omega-deg', '20:1000:50', '--out', str(tmp_path / 'full')]) == 0
    assert sweep.main(common + ['--omega-deg', '20,1000', '--find', 'separation',
                                '--resolution', '20', '--out', str(tmp_path / 'fine')]) == 0

    def omega_sep(out):
        rows = (out / 'separation.csv').read_text().splitlines()
        return rows[1].split(',')[2]
    assert omega_sep(tmp_path / 'fine') == omega_sep(tmp_path / 'full') == '400.0'
    assert len((tmp_path / 'fine' / 'sweep.csv').read_text().splitlines()) - 1 < 25
