"""The compiled impedance-law kernel (numba) computes what the numpy code computes."""

import numpy as np
import pytest

from drake_flowfield import _numba as _kernels
from drake_flowfield.robot._law_kernel import impedance_law as _impedance_law

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")

RNG = np.random.default_rng(11)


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
