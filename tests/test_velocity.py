"""The velocities' smoothing chosen from the data (drake_flowfield.learning.velocity):
a short fast motion and a long slow one, each with noise, against their true velocities."""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from drake_flowfield.learning.defaults import smoothing_window
from drake_flowfield.learning.velocity import (candidate_windows, estimate_velocities,
                                               noise_level)


def _curve(duration, n, noise, seed=0, k=3):
    """k noisy demonstrations of one 3-D curve [m] lasting ``duration`` [s], n samples each,
    and the true velocity [m/s]."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, n)
    s = t / duration
    x = np.column_stack([0.1 * np.sin(2 * np.pi * s), 0.05 * np.cos(3 * np.pi * s), 0.02 * s])
    v = np.column_stack([0.2 * np.pi / duration * np.cos(2 * np.pi * s),
                         -0.15 * np.pi / duration * np.sin(3 * np.pi * s),
                         np.full(n, 0.02 / duration)])
    return [t] * k, [x + noise * rng.normal(size=x.shape) for _ in range(k)], np.vstack([v] * k)


def _rms(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _error_at(window, demos, dt, v):
    V = np.vstack([savgol_filter(x, window, 3, deriv=1, delta=dt, axis=0, mode="interp")
                   for x in demos])
    return _rms(V, v)


@pytest.mark.parametrize("duration, n, noise, longest_s, of_speed", [
    (1.0, 501, 1e-4, 0.2, 0.01),        # short and fast: 0.53 m/s, 0.1 mm noise at 2 ms
    (20.0, 2001, 3e-4, None, 0.02),     # long and slow: 27 mm/s, 0.3 mm noise at 10 ms
])
def test_the_window_chosen_from_the_data_beats_a_fixed_one(duration, n, noise, longest_s,
                                                           of_speed):
    times, demos, v = _curve(duration, n, noise)
    dt = times[0][1] - times[0][0]
    X, V, groups, choice = estimate_velocities(demos, times)
    assert choice.how == "auto" and len(X) == len(V) == len(groups) == 3 * n
    assert choice.noise == pytest.approx(noise, rel=0.25)
    err = _rms(V, v)
    speed = float(np.mean(np.linalg.norm(v, axis=1)))
    assert err < of_speed * speed
    # Better than no smoothing by far, and than the former fixed 0.3 s.
    assert err < 0.05 * _error_at(5, demos, dt, v)
    assert err < 0.25 * _error_at(smoothing_window(0.3, dt), demos, dt, v)
    if longest_s is not None:                       # the fast motion: a short window
        assert choice.window * dt < longest_s
    else:                                           # the slow one: a long one
        assert choice.window * dt > 1.0


def test_noise_free_data_get_the_least_window():
    times, demos, v = _curve(3.0, 301, 0.0)
    _, V, _, choice = estimate_velocities(demos, times)
    assert choice.window == candidate_windows(301)[0] == 5
    assert _rms(V, v) < 1e-3 * float(np.mean(np.linalg.norm(v, axis=1)))


def test_each_demonstration_is_differentiated_at_its_own_period():
    # The same path drawn in 2 s and in 3 s: each velocity at its own timescale.
    times, demos, _ = _curve(2.0, 401, 0.0, k=1)
    slow_t = times[0] * 1.5
    _, V, groups, choice = estimate_velocities([demos[0], demos[0]], [times[0], slow_t])
    assert choice.window > 0
    np.testing.assert_allclose(V[groups == 1] * 1.5, V[groups == 0], rtol=1e-9, atol=1e-12)


def test_uneven_times_are_differentiated_without_smoothing():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.008, 0.012, 200))
    x = np.column_stack([np.sin(t), np.cos(t), t])
    _, V, _, choice = estimate_velocities([x], [t])
    assert choice.window == 0 and choice.how == "non-uniform"
    np.testing.assert_allclose(V[5:-5], np.column_stack([np.cos(t), -np.sin(t), 1 + 0 * t])[5:-5],
                               atol=1e-3)
    with pytest.raises(ValueError, match="smoothing: needs a constant sample period"):
        estimate_velocities([x], [t], 0.1)


def test_the_noise_estimate_of_white_noise():
    rng = np.random.default_rng(2)
    assert noise_level(rng.normal(scale=0.004, size=(4000, 3))) == pytest.approx(0.004, rel=0.05)
