"""The field kernel: compiled, uncompiled (py_func), the batch form and the reference agree.

The single point of the control loop is the kernel
:func:`drake_flowfield.learning._field_kernel.field_point` only; where numba
fails it runs uncompiled (the same function), with one RuntimeWarning.
"""

import numpy as np
import pytest

from drake_flowfield import _numba as _kernels
from drake_flowfield._validate import InputError
from drake_flowfield.learning import evaluation as _evaluation_module
from drake_flowfield.learning._field_kernel import field_point
from drake_flowfield.learning.flowfield import FlowField
from reference_field import evaluate_reference

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")

RNG = np.random.default_rng(11)


def _data():
    """Three loops in 3-D [m] and their velocities [m/s]."""
    t = np.linspace(0.0, 2.0 * np.pi, 300)
    X, V = [], []
    for z in (0.0, 0.05, 0.1):
        X.append(np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), z + 0.01 * np.sin(3 * t)]))
        V.append(np.column_stack([-0.1 * np.sin(t), 0.1 * np.cos(t), 0.03 * np.cos(3 * t)]))
    return np.vstack(X), np.vstack(V)


def _field(weighting):
    """A 3-D field of three loops, K = 6."""
    return FlowField(6, weighting, random_state=0).fit(*_data())


@pytest.mark.parametrize("weighting", ["independent", "gmm", "gated"])
def test_compiled_uncompiled_batch_and_reference_agree(kernels, weighting):
    field = _field(weighting)
    speed = float(np.max(np.abs(field.velocity(field.means_))))
    worst = np.zeros((3, 3))          # rows: uncompiled, batch, reference; columns: v, a, h
    n_gate_edge = 0
    for i in range(200):
        # Near the components, in the gate's transition (3..5 sd) and far away.
        x = field.means_[i % 6] + RNG.normal(scale=0.01 * (1 + i // 50), size=3)
        xdot = None if i % 2 else RNG.normal(scale=0.1, size=3)
        kernels(True)
        compiled = field.velocity_acceleration_weights(x, xdot)
        kernels(False)
        uncompiled = field.velocity_acceleration_weights(x, xdot)
        along = compiled[0] if xdot is None else xdot
        H, V, A = field._evaluate(x[None], along[None])
        batch = (V[0], A[0], H[0])
        H, V, A = evaluate_reference(field, x[None], along[None])
        reference = (V[0], A[0], H[0])
        for row, other in enumerate((uncompiled, batch, reference)):
            for j, (a, b) in enumerate(zip(compiled, other)):
                assert a.shape == b.shape
                worst[row, j] = max(worst[row, j], float(np.max(np.abs(a - b))))
        n_gate_edge += bool(0.0 < uncompiled[2].sum() < 0.999)    # gated: sum h = g, the gate
    assert np.all(worst[:, 0] < 1e-12 * speed)          # v [m/s]
    assert np.all(worst[:, 1] < 1e-10 * speed)          # a [m/s^2]
    assert np.all(worst[:, 2] < 1e-12)                  # h [-]
    if weighting == "gated":
        assert n_gate_edge >= 10                 # the gate's transition was exercised


def test_the_point_is_checked_the_same_compiled_or_not(kernels):
    field = _field("gated")
    for on in (True, False):
        kernels(on)
        for bad in (np.array([np.nan, 0.0, 0.0]), np.zeros(2), np.array([1e13, 0.0, 0.0])):
            with pytest.raises(InputError):
                field.velocity_acceleration_weights(bad)


def test_a_kernel_that_fails_to_compile_runs_uncompiled(monkeypatch):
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
        np.testing.assert_array_equal(a, b)       # the uncompiled kernel, bit for bit
    np.testing.assert_array_equal(out[0], field_point.py_func(
        x, x, True, *field._kernel_arguments)[0])


def test_a_kernel_failing_at_run_time_runs_uncompiled(kernels, monkeypatch):
    field = _field("gmm")
    x = field.means_[1] + 0.01
    kernels(False)
    ref = field.velocity_acceleration_weights(x)
    kernels(True)

    from numba.core.errors import TypingError

    class Broken:
        """A compiled kernel whose call fails in numba; its Python version works."""

        py_func = staticmethod(field_point.py_func)

        def __call__(self, *args):
            raise TypingError("typing failed")

    monkeypatch.setattr(_evaluation_module, "field_point", Broken())
    with pytest.warns(RuntimeWarning, match="kernel failed.*typing failed"):
        out = field.velocity_acceleration_weights(x)
    assert _kernels.ENABLED is False
    for a, b in zip(out, ref):
        np.testing.assert_array_equal(a, b)


def test_a_bug_in_a_compiled_call_is_not_blamed_on_numba(kernels, monkeypatch):
    """Only numba's own errors switch the kernels off; any other exception propagates."""
    field = _field("gmm")
    kernels(True)

    class Buggy:
        py_func = staticmethod(field_point.py_func)

        def __call__(self, *args):
            raise ZeroDivisionError("a bug, not numba")

    monkeypatch.setattr(_evaluation_module, "field_point", Buggy())
    with pytest.raises(ZeroDivisionError, match="a bug"):
        field.velocity_acceleration_weights(field.means_[0])
    assert _kernels.ENABLED is True


def test_a_scheme_changed_after_the_fit_is_refused_until_refitted(kernels):
    field = _field("independent")
    x = field.means_[2] + 0.005
    before = field.velocity_acceleration_weights(x)
    field.set_params(weighting="gmm")
    for on in (True, False):
        kernels(on)
        for evaluate in (field.velocity_acceleration_weights, field.velocity, field.weights):
            with pytest.raises(InputError, match="fitted under 'independent' weights.*fit the "
                                                 "field again with weighting='gmm'"):
                evaluate(x)
    field.set_params(weighting="independent")            # back to the fitted scheme
    for got, want in zip(field.velocity_acceleration_weights(x), before):
        np.testing.assert_array_equal(got, want)
    field.set_params(weighting="gmm").fit(*_data())      # refitted under gmm weights
    assert field.weighting_ == "gmm"
    v, a, h = field.velocity_acceleration_weights(x)
    assert h.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(v, _field("gmm").velocity_acceleration_weights(x)[0])
    field.set_params(weighting="bogus")
    with pytest.raises(ValueError, match="weighting"):
        field.velocity_acceleration_weights(x)


def test_gate_radii_changed_after_the_fit_are_noticed_and_refused_until_refitted(kernels):
    field = _field("gated")
    field.set_params(gate_radii=[3.0, 5.0])              # a list: editable in place
    x = field.means_[3] + 0.02
    before = field.velocity_acceleration_weights(x)
    assert field.gate_radii_ == (3.0, 5.0)
    field.gate_radii[1] = 100.0                          # in place: the same list object
    for on in (True, False):
        kernels(on)
        for evaluate in (field.velocity_acceleration_weights, field.velocity, field.weights):
            with pytest.raises(InputError, match=r"gate_radii: the local systems were fitted "
                                                 r"under gated weights with gate radii "
                                                 r"\(3.0, 5.0\).*\(3.0, 100.0\)"):
                evaluate(x)
    field.gate_radii[1] = 5.0                            # back to the fitted radii
    for got, want in zip(field.velocity_acceleration_weights(x), before):
        np.testing.assert_array_equal(got, want)
    field.set_params(gate_radii=(3.0, 8.0)).fit(*_data())  # refitted under the new radii
    assert field.gate_radii_ == (3.0, 8.0)
    np.testing.assert_array_equal(field.velocity(x), FlowField(
        6, "gated", random_state=0, gate_radii=(3.0, 8.0)).fit(*_data()).velocity(x))
    # The gate does not enter the other schemes' fit: their radii may change freely.
    gmm = _field("gmm")
    v = gmm.velocity(x)
    gmm.set_params(gate_radii=(2.0, 3.0))
    np.testing.assert_array_equal(gmm.velocity(x), v)


def test_call_runs_the_python_version_when_the_kernels_are_off(kernels):
    assert _kernels.python_version(field_point) is field_point.py_func
    plain = lambda a: a + 1       # noqa: E731  (not compiled: its own Python version)
    assert _kernels.python_version(plain) is plain
    kernels(False)
    assert _kernels.call(plain, 1) == 2
