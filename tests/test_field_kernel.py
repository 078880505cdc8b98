"""The compiled field kernel (numba) computes what the numpy code computes."""

import numpy as np
import pytest

from drake_flowfield import _numba as _kernels
from drake_flowfield.learning import flowfield as _flowfield_module
from drake_flowfield.learning.flowfield import FlowField

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")

RNG = np.random.default_rng(11)


def _field(weighting):
    """A 3-D field of three loops, K = 6."""
    t = np.linspace(0.0, 2.0 * np.pi, 300)
    X, V = [], []
    for z in (0.0, 0.05, 0.1):
        X.append(np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), z + 0.01 * np.sin(3 * t)]))
        V.append(np.column_stack([-0.1 * np.sin(t), 0.1 * np.cos(t), 0.03 * np.cos(3 * t)]))
    return FlowField(6, weighting, random_state=0).fit(np.vstack(X), np.vstack(V))


@pytest.mark.parametrize("weighting", ["independent", "gmm", "gated"])
def test_field_kernel_equals_numpy(kernels, weighting):
    field = _field(weighting)
    speed = float(np.max(np.abs(field.velocity(field.means_))))
    worst = np.zeros(3)
    n_gate_edge = 0
    for i in range(400):
        # Near the components, in the gate's transition (3..5 sd) and far away.
        x = field.means_[i % 6] + RNG.normal(scale=0.01 * (1 + i // 100), size=3)
        xdot = None if i % 2 else RNG.normal(scale=0.1, size=3)
        kernels(True)
        fast = field.velocity_acceleration_weights(x, xdot)
        kernels(False)
        ref = field.velocity_acceleration_weights(x, xdot)
        for j, (a, b) in enumerate(zip(fast, ref)):
            assert a.shape == b.shape
            worst[j] = max(worst[j], float(np.max(np.abs(a - b))))
        n_gate_edge += bool(0.0 < ref[2].sum() < 0.999)    # gated: sum h = g, the gate
    assert worst[0] < 1e-12 * speed          # v [m/s]
    assert worst[1] < 1e-10 * speed          # a [m/s^2]
    assert worst[2] < 1e-12                  # h [-]
    if weighting == "gated":
        assert n_gate_edge >= 10                 # the gate's transition was exercised


def test_field_kernel_refuses_what_numpy_refuses(kernels):
    field = _field("gated")
    kernels(True)
    for bad in (np.array([np.nan, 0.0, 0.0]), np.zeros(2), np.array([1e13, 0.0, 0.0])):
        with pytest.raises(ValueError):
            field.velocity_acceleration_weights(bad)


def test_a_kernel_that_fails_to_compile_falls_back_to_numpy(monkeypatch):
    field = _field("gated")
    x = field.means_[0] + 0.01
    monkeypatch.setattr(_kernels, "ENABLED", False)
    ref = field.velocity_acceleration_weights(x)

    def broken():
        raise RuntimeError("no LLVM today")

    monkeypatch.setattr(_kernels, "ENABLED", True)
    monkeypatch.setattr(_kernels, "_READY", None)
    monkeypatch.setattr(_kernels, "_WARMUPS", [broken])
    with pytest.warns(RuntimeWarning, match="failed to compile.*no LLVM today"):
        out = field.velocity_acceleration_weights(x)
    assert _kernels.ENABLED is False
    for a, b in zip(out, ref):
        np.testing.assert_array_equal(a, b)       # the numpy path, bit for bit


def test_scheme_changed_after_the_fit_is_followed(kernels):
    field = _field("independent")
    x = field.means_[2] + 0.005
    field.set_params(weighting="gmm")
    kernels(True)
    v, a, h = field.velocity_acceleration_weights(x)
    kernels(False)
    ref = field.velocity_acceleration_weights(x)
    assert h.sum() == pytest.approx(1.0, abs=1e-12)          # gmm weights, not the old ones
    for got, want in zip((v, a, h), ref):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-14)
    field.set_params(weighting="bogus")
    with pytest.raises(ValueError, match="weighting"):
        field.velocity_acceleration_weights(x)


def test_a_kernel_failing_at_run_time_falls_back_to_numpy(kernels, monkeypatch):
    field = _field("gmm")
    x = field.means_[1] + 0.01
    kernels(False)
    ref = field.velocity_acceleration_weights(x)
    kernels(True)

    def broken(*args):
        raise RuntimeError("typing failed")

    monkeypatch.setattr(_flowfield_module, "field_point", broken)
    with pytest.warns(RuntimeWarning, match="kernel failed.*typing failed"):
        out = field.velocity_acceleration_weights(x)
    assert _kernels.ENABLED is False
    for a, b in zip(out, ref):
        np.testing.assert_array_equal(a, b)
