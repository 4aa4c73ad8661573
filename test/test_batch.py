"""
run_steady_cells gives, cell by cell and to the last bit, what the steady protocol gives.

The reference is ``protocols.run_cell(..., 'steady', ...)``, the per-cycle path (a
SnakeSimulation advanced one cycle at a time from Python, numpy joint motion and means);
the batch path runs the whole protocol of a cell in one numba call.
"""

from dataclasses import astuple
import math

import numpy as np
import pytest

from snake_ros.model.batch import pairwise_sum, run_steady_cells
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.model.protocols import run_cell

ROBOT = RobotParams()
GAIT = GaitParams()
CELLS = [
    (ROBOT, GAIT, 100.0),
    (ROBOT.replace(mu_s=0.3, mu_k=0.24), GAIT, 1000.0),
    (ROBOT.replace(mu_s=1.0, mu_k=0.8), GAIT.replace(winding_angle=math.radians(45.0),
                                                     wave_number=1.5), 2600.0),
    (RobotParams(num_modules=5, module_length=0.2, contact_offset=0.1,
                 module_inertia=0.5 * 0.2 ** 2 / 3), GAIT, 700.0),
]


def assert_same(batch, reference):
    assert astuple(batch) == astuple(reference), (batch, reference)


@pytest.mark.parametrize('workers', [1, 2])
def test_steady_cells_equal_the_steady_protocol_bit_for_bit(workers):
    results = run_steady_cells(CELLS, workers=workers)
    assert len(results) == len(CELLS)
    for (robot, gait, omega_deg), result in zip(CELLS, results):
        reference = run_cell(robot, gait, 'steady', omega_deg)
        assert reference.cycles >= 3
        assert_same(result, reference)
    assert any(result.converged for result in results)


def test_a_cell_that_reaches_max_cycles_and_a_long_cycle():
    # 30 deg/s: 6000 steps a cycle, integrated in more than one block; at 900 deg/s three
    # cycles are not enough to settle, so the cell is flagged as the protocol flags it.
    cells = [(ROBOT, GAIT, 30.0), (ROBOT, GAIT, 900.0)]
    results = run_steady_cells(cells, max_cycles=3)
    for (robot, gait, omega_deg), result in zip(cells, results):
        reference = run_cell(robot, gait, 'steady', omega_deg, max_cycles=3)
        assert_same(result, reference)
    assert results[0].converged
    assert not results[1].converged and results[1].cycles == 3


def test_pairwise_sum_is_numpys_sum():
    rng = np.random.default_rng(7)
    for count in [1, 2, 7, 8, 9, 127, 128, 129, 400, 1000, 6001, 20000]:
        values = rng.standard_normal(count) * 10.0 ** rng.uniform(-3, 3, count)
        assert pairwise_sum(values, 0, count) == np.sum(values)


@pytest.mark.parametrize('kwargs, message', [
    ({'workers': 0}, 'workers = 0 is not allowed'),
    ({'max_cycles': 1}, '--max-cycles = 1 is not allowed'),
])
def test_bad_options_are_refused_before_any_cell_runs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        run_steady_cells(CELLS, **kwargs)


def test_bad_omega_is_refused():
    with pytest.raises(ValueError, match='--omega-deg value 0.0 is not allowed'):
        run_steady_cells([(ROBOT, GAIT, 0.0)])
