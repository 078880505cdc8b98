"""The compiled kernels (numba, optional) compute what the numpy code computes."""

import numpy as np
import pytest

from drake_flowfield import _numba as _kernels
from drake_flowfield.learning import flowfield as _flowfield_module
from drake_flowfield.learning._field_kernel import field_point as _field_point
from drake_flowfield.robot._law_kernel import impedance_law as _impedance_law
from drake_flowfield.learning.flowfield import FlowField

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")

RNG = np.random.default_rng(11)


@pytest.fixture
def kernels(monkeypatch):
    """Switch between the compiled and the numpy path: ``kernels(True)``, ``kernels(False)``."""
    def switch(on):
        monkeypatch.setattr(_kernels, "ENABLED", bool(on))
    return switch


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


def test_law_kernel_nan_when_mass_matrix_is_not_positive_definite():
    m, nv = 6, 7
    J = RNG.normal(size=(m, nv))
    args = (-np.eye(nv), np.zeros(nv), np.hstack([np.eye(3), np.zeros((3, 1))]), J, np.zeros(m),
            np.zeros(nv), np.zeros(nv), np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3),
            np.hstack([np.eye(m), np.eye(m)]), 50.0, 1e-3)
    assert np.all(np.isnan(_impedance_law(*args)))


@pytest.fixture(scope="module")
def wam_controllers(wam):
    from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
    from drake_flowfield.robot.systems import ImpedanceController

    plant, instance, tip = wam
    ctrls = {
        "pose": ImpedanceController(plant, instance, tip),
        "position": ImpedanceController(plant, instance, tip, task="position"),
        "variable gains": ImpedanceController(plant, instance, tip, variable_gains=True),
    }
    return plant, np.asarray(WAM_DRAWING_POSTURE, float), ctrls, instance


@pytest.mark.parametrize("name", ["pose", "position", "variable gains"])
def test_law_kernel_equals_numpy(kernels, wam_controllers, name):
    plant, q0, ctrls, _ = wam_controllers
    ctrl = ctrls[name]
    ctx = ctrl.CreateDefaultContext()
    R_WD = RNG.normal(size=(3, 3))
    R_WD, _ = np.linalg.qr(R_WD)
    R_WD *= np.sign(np.linalg.det(R_WD))
    if name == "variable gains":
        A = RNG.normal(size=(3, 3))
        K = 800.0 * np.eye(3) + 100.0 * (A @ A.T)
        ctrl.GetInputPort("K_trans").FixValue(ctx, K.reshape(-1))
        ctrl.GetInputPort("D_trans").FixValue(ctx, (0.05 * K).reshape(-1))
    worst, scale = 0.0, 0.0
    for _ in range(50):
        x = np.concatenate([q0 + 0.3 * RNG.normal(size=7), RNG.normal(size=7)])
        ctrl.get_input_port(0).FixValue(ctx, x)
        for port, value in (("p_WT_desired", RNG.normal(scale=0.5, size=3)),
                            ("v_WT_desired", RNG.normal(scale=0.2, size=3)),
                            ("a_WT_desired", RNG.normal(scale=1.0, size=3))):
            ctrl.GetInputPort(port).FixValue(ctx, value)
        kernels(True)
        fast, fault_fast = ctrl.CalcGeneralizedForces(ctx, R_WD)
        kernels(False)
        ref, fault_ref = ctrl.CalcGeneralizedForces(ctx, R_WD)
        assert not fault_fast and not fault_ref
        worst = max(worst, float(np.max(np.abs(fast - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))
    assert scale > 1.0                        # real torques [N m], not a no-op
    assert worst < 1e-9 * scale


def test_closed_loop_is_the_same_with_and_without_kernels(kernels):
    """The WAM drawing a learned field on the board: one tip path, either way."""
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.bench.perf import letters_field
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    field, p_start = letters_field(n_per_letter=4, n_demos=3)
    q0 = WamPenIK(p_start)
    paths = {}
    for on in (True, False):
        kernels(on)
        built = MakeArmDiagram(field, q0=q0, field_period=0.01, log_period=0.01)
        paths[on] = simulate(built, 1.0)["p_WT"]
    travelled = float(np.sum(np.linalg.norm(np.diff(paths[False], axis=0), axis=1)))
    assert travelled > 0.01                                  # it drew something [m]
    assert float(np.max(np.abs(paths[True] - paths[False]))) < 1e-12      # [m]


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


def test_law_kernel_that_is_not_finite_defers_to_numpy(kernels, wam_controllers, monkeypatch):
    """Where the kernel's damped Cholesky fails (a tiny singular_damping near a
    singularity) it returns NaN; the numpy code then decides, by its eigen route."""
    plant, q0, ctrls, _ = wam_controllers
    ctrl = ctrls["pose"]
    ctx = ctrl.CreateDefaultContext()
    ctrl.get_input_port(0).FixValue(ctx, np.concatenate([q0, np.full(7, 0.1)]))
    for port in ("p_WT_desired", "v_WT_desired", "a_WT_desired"):
        ctrl.GetInputPort(port).FixValue(ctx, np.full(3, 0.01))
    kernels(False)
    ref, fault_ref = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    kernels(True)
    from drake_flowfield.robot.systems import impedance as _impedance_module
    monkeypatch.setattr(_impedance_module, "impedance_law", lambda *args: np.full(7, np.nan))
    out, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    assert not fault and not fault_ref
    np.testing.assert_array_equal(out, ref)
    assert np.max(np.abs(ref)) > 1.0
