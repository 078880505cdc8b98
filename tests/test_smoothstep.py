"""The one C2 smoothstep: its values, its slope, and every user taking it from one place."""

import numpy as np
import pytest

from drake_flowfield import _numba
from drake_flowfield._smoothstep import smoothstep, smoothstep_array, smoothstep_slope

RNG = np.random.default_rng(7)
# Random points around [0, 1], a grid, the last 10^5 floats below 1 (where the
# polynomial rounds above 1), the ends and the infinities.
U = np.concatenate([RNG.uniform(-0.5, 1.5, 20_000), np.linspace(0.0, 1.0, 1001),
                    np.nextafter(1.0, 0.0) - np.arange(100_000) * 2.0 ** -53,
                    [0.0, 1.0, -np.inf, np.inf]])


def _bits(a):
    return np.ascontiguousarray(a, dtype=float).view(np.uint64)


def test_the_step_and_its_slope():
    s = np.array([smoothstep(u) for u in U.tolist()])
    ds = np.array([smoothstep_slope(u) for u in U.tolist()])
    assert np.all((s >= 0.0) & (s <= 1.0))                   # bounded, also where it rounds
    assert np.all(s[U <= 0.0] == 0.0) and np.all(s[U >= 1.0] == 1.0)
    assert np.all(ds[(U <= 0.0) | (U >= 1.0)] == 0.0) and np.all(ds >= 0.0)
    inside = (U > 0.0) & (U < 1.0)
    u = U[inside]
    np.testing.assert_allclose(s[inside], u ** 3 * (10 - 15 * u + 6 * u * u), rtol=0, atol=4e-15)
    np.testing.assert_allclose(ds[inside], 30 * u * u * (u - 1) ** 2, rtol=0, atol=1e-14)
    grid = np.linspace(0.0, 1.0, 1001)
    assert np.all(np.diff([smoothstep(x) for x in grid]) > 0.0)   # rising (to round-off)
    h = 1e-6                                                 # the slope is S's derivative
    mid = grid[1:-1]
    fd = (np.array([smoothstep(x + h) for x in mid]) - np.array([smoothstep(x - h) for x in mid]))
    np.testing.assert_allclose(fd / (2 * h), [smoothstep_slope(x) for x in mid], atol=1e-8)
    assert smoothstep(0.5) == 0.5 and smoothstep_slope(0.5) == 1.875
    assert np.isnan(smoothstep(float("nan"))) and np.isnan(smoothstep_slope(float("nan")))


@pytest.mark.parametrize("on", [True, False])
def test_the_array_form_is_the_float_form_to_the_last_bit(kernels, on):
    kernels(on)
    sub = U[:U.size // 7 * 7].reshape(-1, 7)[:, ::2]         # any shape, not contiguous
    s, ds = smoothstep_array(sub)
    assert s.shape == ds.shape == sub.shape
    np.testing.assert_array_equal(_bits(s), _bits([[smoothstep(u) for u in row] for row in sub]))
    np.testing.assert_array_equal(_bits(ds),
                                  _bits([[smoothstep_slope(u) for u in row] for row in sub]))


@pytest.mark.skipif(not _numba.AVAILABLE, reason="numba is not installed")
def test_a_compiled_kernel_computes_the_same_bits():
    import numba

    @numba.njit
    def both(u):
        out = np.empty((2, u.size))
        for i in range(u.size):
            out[0, i] = smoothstep(u[i])
            out[1, i] = smoothstep_slope(u[i])
        return out

    compiled = both(U)
    np.testing.assert_array_equal(_bits(compiled[0]), _bits([smoothstep(u) for u in U]))
    np.testing.assert_array_equal(_bits(compiled[1]), _bits([smoothstep_slope(u) for u in U]))


def test_every_user_takes_it_from_here():
    from drake_flowfield.learning import activation, weighting
    from drake_flowfield.robot import _command_kernel, _law_kernel
    from drake_flowfield.robot.systems import min_jerk

    assert _law_kernel._smoothstep is smoothstep and _command_kernel._smoothstep is smoothstep
    assert weighting.smoothstep5 is smoothstep_array
    for u in (-0.25, 0.0, 0.3, 0.75, 1.0, 2.0):
        # The minimum-jerk profile keeps its own arithmetic form (the golden logs: a change
        # in its last bits moves the demo's gated run), equal to the smoothstep to rounding.
        phi, dphi = min_jerk(u)
        assert abs(phi - smoothstep(u)) <= 4e-15 and abs(dphi - smoothstep_slope(u)) <= 4e-14
        assert activation.activation([0.5 * u, 0.5 * u]) == smoothstep(u)


def test_libm_exp_and_the_speed_bounds_tanh_round_as_the_c_library_on_every_cpu():
    """drake_flowfield._libm.exp and the saturation's tanh: bit for bit math.exp and
    math.tanh (numpy's own float64 exp and tanh round differently on CPUs with AVX-512)."""
    import math

    from drake_flowfield import _libm
    from drake_flowfield.learning.safety import saturate

    x = np.random.default_rng(0).uniform(-40.0, 5.0, 20000).reshape(100, 200)
    e = _libm.exp(x)
    assert e.shape == x.shape
    np.testing.assert_array_equal(e.ravel(), [math.exp(v) for v in x.ravel()])
    r = np.abs(x) / 40.0                       # speeds [m/s] across the knee
    s, _ = saturate(r, 0.25, 0.8)
    assert s.shape == r.shape
    a = 0.8 * 0.25
    w = 0.25 - a
    np.testing.assert_array_equal(
        s.ravel(), [v if v <= a else a + w * math.tanh((v - a) / w) for v in r.ravel()])
    assert _libm.exp(np.array(0.5)).shape == () and _libm.exp([[0.0]])[0, 0] == 1.0
