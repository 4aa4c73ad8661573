"""
The stepping kernel reproduces, bit for bit, the results stored from the reference commit.

test/data/kernel_reference.npz holds what ``kernel_reference.py`` produced with the model
of commit 358dc6b (before the kernel was made faster): 300 steps of five scenarios (the
default robot, a fast gait on low μ, three friction zones, a 5-module robot with a small
ε, no friction), each with a change of dt and of mass half way, and the explicit outputs
at the end.  The faster kernel does the same floating-point operations in the same order,
so the comparison is exact.
"""

from kernel_reference import REFERENCE, scenario_results, SCENARIOS
import numpy as np
import pytest


@pytest.fixture(scope='module')
def reference():
    with np.load(REFERENCE) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize('name', sorted(SCENARIOS))
def test_scenario_is_bit_identical_to_the_reference(reference, name):
    results = scenario_results(name)
    assert sorted(results) == sorted(key.split('/')[1] for key in reference
                                     if key.startswith(name + '/'))
    for key, value in results.items():
        stored = reference[f'{name}/{key}']
        assert value.shape == stored.shape, key
        assert np.all(np.isfinite(value)), key
        mismatch = np.flatnonzero(value.ravel() != stored.ravel())
        assert mismatch.size == 0, (
            f'{name}/{key}: {mismatch.size} values differ, first at {mismatch[0]}: '
            f'{value.ravel()[mismatch[0]]!r} != {stored.ravel()[mismatch[0]]!r}')
