"""CycleMonitor: one cycle-mean forward speed per 2π of gait phase (no ROS)."""

import math

import numpy as np
import pytest

from snake_ros.control.cycle_monitor import CycleMonitor, CycleStats


def feed(monitor, times, speeds, omegas):
    cycles = []
    for t, v, w in zip(times, speeds, omegas):
        cycles.extend(monitor.add_sample(float(t), float(v), float(w)))
    return cycles


def test_constant_omega_cycles_have_period_and_mean_speed():
    omega = math.radians(100.0)
    period = 2 * math.pi / omega
    times = np.arange(0.0, 5.5 * period, 0.01)
    # Forward speed oscillating at twice the gait frequency around 0.1 m/s.
    speeds = 0.1 + 0.05 * np.sin(2 * omega * times + 0.3)
    cycles = feed(CycleMonitor(), times, speeds, np.full_like(times, omega))
    assert len(cycles) == 5
    for i, cycle in enumerate(cycles):
        assert cycle.t_start == pytest.approx(i * period, abs=1e-9)
        assert cycle.duration == pytest.approx(period, rel=1e-9)
        assert cycle.mean_omega == pytest.approx(omega, rel=1e-9)
        # Trapezoid on 0.01 s samples of a 1.8 s-period wave: error well under 1e-4 m/s.
        assert cycle.mean_forward_speed == pytest.approx(0.1, abs=1e-4)


def test_mean_is_independent_of_start_phase_and_sampling():
    omega = 3.0
    exact = []
    for start, step in ((0.0, 0.01), (0.37, 0.013), (1.1, 0.0021)):
        times = np.arange(start, start + 3.2 * 2 * math.pi / omega, step)
        speeds = 0.2 + 0.1 * np.sin(omega * times)
        cycles = feed(CycleMonitor(), times, speeds, np.full_like(times, omega))
        assert len(cycles) == 3
        exact.extend(c.mean_forward_speed for c in cycles)
    # The mean of 0.2 + 0.1 sin over any whole period is 0.2.
    np.testing.assert_allclose(exact, 0.2, atol=2e-5)


def test_changing_omega_counts_phase_not_time():
    # ω = 2 rad/s for 1 s (2 rad), then 8 rad/s: the first cycle ends when
    # 2 + 8 (t - 1) = 2π, i.e. at t = 1 + (2π - 2)/8.
    times = np.arange(0.0, 3.0, 0.001)
    omegas = np.where(times < 1.0, 2.0, 8.0)
    omegas[1000] = 8.0  # the sample at t = 1 already carries the new ω
    cycles = feed(CycleMonitor(), times, np.ones_like(times), omegas)
    # The step is trapezoidal over one 1 ms interval: 3 mrad of phase uncertainty.
    expected_end = 1.0 + (2 * math.pi - 2.0) / 8.0
    assert cycles[0].t_end == pytest.approx(expected_end, abs=1e-3)
    assert cycles[1].duration == pytest.approx(2 * math.pi / 8.0, rel=1e-9)
    for cycle in cycles:
        assert cycle.mean_forward_speed == pytest.approx(1.0, rel=1e-12)


def test_crossing_inside_interval_is_interpolated_for_linear_omega():
    # ω ramps linearly 1 -> 3 rad/s over 4 s: φ(t) = t + t²/4 = 2π at t = 2(√(1+2π) - 1).
    monitor = CycleMonitor(max_gap=10.0)
    assert monitor.add_sample(0.0, 0.0, 1.0) == []
    cycles = monitor.add_sample(4.0, 4.0, 3.0)   # v = t, one coarse interval
    t_cross = 2.0 * (math.sqrt(1.0 + 2.0 * math.pi) - 1.0)
    assert len(cycles) == 1
    assert cycles[0].t_end == pytest.approx(t_cross, rel=1e-12)
    # Mean of v = t over [0, t_cross] is t_cross / 2.
    assert cycles[0].mean_forward_speed == pytest.approx(t_cross / 2.0, rel=1e-12)
    assert monitor.phase == pytest.approx(4.0 + 16.0 / 4.0 - 2.0 * math.pi, rel=1e-12)


def test_several_cycles_in_one_interval():
    monitor = CycleMonitor(max_gap=1.0)
    monitor.add_sample(0.0, 0.5, 20.0)
    cycles = monitor.add_sample(1.0, 0.5, 20.0)   # 20 rad: 3 full cycles
    assert len(cycles) == 3
    assert [c.duration for c in cycles] == pytest.approx([2 * math.pi / 20.0] * 3)
    assert all(c.mean_forward_speed == pytest.approx(0.5) for c in cycles)
    assert monitor.phase == pytest.approx(20.0 - 6 * math.pi)


def test_backwards_time_or_gap_restarts_the_cycle():
    monitor = CycleMonitor(max_gap=0.5)
    omega = 2 * math.pi  # 1 s period
    feed(monitor, np.arange(0.0, 0.9, 0.01), np.ones(90), np.full(90, omega))
    assert monitor.phase > 5.0
    # Simulator restart: time goes back to 0; the partial cycle is discarded.
    assert monitor.add_sample(0.0, 3.0, omega) == []
    assert monitor.restarts == 1
    assert monitor.phase == 0.0 and monitor.cycle_start == 0.0
    cycles = feed(monitor, np.arange(0.01, 1.05, 0.01), np.full(104, 3.0), np.full(104, omega))
    assert len(cycles) == 1
    assert cycles[0].t_start == 0.0
    assert cycles[0].mean_forward_speed == pytest.approx(3.0)
    # A gap longer than max_gap restarts too, and loses no cycle that was complete.
    assert monitor.add_sample(2.0, 1.0, omega) == []
    assert monitor.restarts == 2 and monitor.cycle_start == 2.0


def test_duplicate_time_is_ignored_and_zero_omega_never_completes():
    monitor = CycleMonitor()
    monitor.add_sample(0.0, 1.0, 0.0)
    assert monitor.add_sample(0.0, 99.0, 5.0) == []
    assert feed(monitor, np.arange(0.1, 3.0, 0.1), np.ones(29), np.zeros(29)) == []
    assert monitor.phase == 0.0


@pytest.mark.parametrize('field, sample', [
    ('t', (math.nan, 0.0, 1.0)),
    ('v_forward', (0.0, math.inf, 1.0)),
    ('omega', (0.0, 0.0, math.nan)),
    ('omega', (0.0, 0.0, -1.0)),
])
def test_bad_samples_raise_value_error_naming_the_field(field, sample):
    monitor = CycleMonitor()
    with pytest.raises(ValueError, match=field):
        monitor.add_sample(*sample)
    # Nothing was recorded: the next good sample starts the first cycle.
    assert monitor.cycle_start is None


@pytest.mark.parametrize('gap', [0.0, -1.0, math.nan])
def test_bad_max_gap(gap):
    with pytest.raises(ValueError, match='max_gap'):
        CycleMonitor(max_gap=gap)


def test_cycle_stats_properties():
    stats = CycleStats(1.0, 3.0, 0.25)
    assert stats.duration == 2.0
    assert stats.mean_omega == pytest.approx(math.pi)


def test_the_monitor_and_the_model_runner_take_the_same_cycle_mean():
    """At a step that fits the cycle, the monitor's mean is ``cycle_mean``'s (the runner's)."""
    from snake_ros.model.separation import cycle_mean
    steps, dt = 400, 0.0025
    omega = 2 * math.pi / (steps * dt)
    times = dt * np.arange(2 * steps + 1)
    speeds = 0.3 + 0.1 * np.sin(3 * omega * times + 0.2) + 0.01 * times
    cycles = feed(CycleMonitor(), times, speeds, np.full_like(times, omega))
    assert len(cycles) == 2
    for k, cycle in enumerate(cycles):
        expected = cycle_mean(speeds[k * steps:(k + 1) * steps + 1])
        assert cycle.mean_forward_speed == pytest.approx(expected, rel=1e-12)
    assert cycles[1].mean_forward_speed != pytest.approx(cycles[0].mean_forward_speed,
                                                         rel=1e-6)
