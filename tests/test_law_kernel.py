"""The impedance law written once: compiled, its pure-Python version and a plain reference agree.

The one implementation is :mod:`drake_flowfield.robot._law_kernel`; the
reference is ``tests/reference_law.py``.
"""

import warnings

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

import reference_law as reference
from drake_flowfield import _numba
from drake_flowfield.robot import _law_kernel

pytestmark = pytest.mark.skipif(not _numba.AVAILABLE, reason="numba is not installed")

RNG = np.random.default_rng(11)
PYTHON = _law_kernel.PURE_PYTHON


def _random_rotation():
    R, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
    return R * np.sign(np.linalg.det(R))


def _drake_terms(plant, frame, x, ctx=None):
    """M, C v, X34, J, Jdot v, v, tau_g of the WAM at state x, as the controller gets them."""
    ctx = plant.CreateDefaultContext() if ctx is None else ctx
    plant.SetPositionsAndVelocities(ctx, x)
    W = plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3), W, W)
    Jdot_v = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                               W, W).get_coeffs()
    return (plant.CalcMassMatrix(ctx), plant.CalcBiasTerm(ctx),
            frame.CalcPoseInWorld(ctx).GetAsMatrix34(), J, Jdot_v, x[7:],
            plant.CalcGravityGeneralizedForces(ctx))


def _gains(m):
    """[K_T D_T] (m, 2m): random symmetric positive definite blocks."""
    def spd(scale):
        A = RNG.normal(size=(3, 3))
        return scale * (np.eye(3) + 0.2 * A @ A.T)
    Z = np.zeros((3, 3))
    if m == 3:
        return np.hstack([spd(1500.0), spd(120.0)])
    return np.hstack([np.block([[spd(400.0), Z], [Z, spd(1500.0)]]),
                      np.block([[spd(2.5), Z], [Z, spd(120.0)]])])


def _law(kernel, M, Cv, X34, J, Jdot_v, v, tau_g, p_d, v_d, a_d, R_WD, KD, null_damping,
         singular_damping, damping_ratio):
    """tau (nv,) and the fault flag of the printed law (eq. 8-12: full activation, the held
    damping, no tank, no drag, no effort limit) as ``kernel`` (``controller_update``, compiled
    or its Python version) computes it."""
    nv = v.shape[0]
    tau, u = np.empty(nv), np.empty(nv)
    law = np.array([null_damping, singular_damping, damping_ratio, 0.0, 0.0, 0.0, 0.0])
    fault, _ = kernel(M, Cv, X34, J, Jdot_v, v, tau_g, np.concatenate([p_d, v_d, a_d]), R_WD,
                      KD, np.zeros(3), 0.0, 1.0, law, np.eye(nv), True, np.full(nv, np.inf),
                      np.array([0.0, 0.0, 1.0, 1e-3]), np.array([0.0, 1.0, 0.0]), tau, u)
    np.testing.assert_array_equal(u, tau)
    return tau, fault


CASES = {   # (task rows, singular_damping, damping_ratio)
    "pose": (6, 1e-3, 0.0),
    "position": (3, 1e-3, 0.0),
    "critical damping": (6, 1e-3, 0.8),
    "critical damping, position": (3, 1e-3, 1.0),
    "no singular damping": (6, 0.0, 0.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_law_equals_its_python_version_and_the_reference(wam, case):
    from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE

    plant, _, frame = wam
    m, singular_damping, zeta = CASES[case]
    q0 = np.asarray(WAM_DRAWING_POSTURE, float)
    ctx = plant.CreateDefaultContext()
    worst_py, worst_ref, scale = 0.0, 0.0, 0.0
    for _ in range(20):
        x = np.concatenate([q0 + 0.3 * RNG.normal(size=7), RNG.normal(size=7)])
        M, Cv, X34, J, Jdot_v, v, tau_g = _drake_terms(plant, frame, x, ctx)
        if m == 3:
            J, Jdot_v = J[3:], Jdot_v[3:]
        args = (M, Cv, X34, J, Jdot_v, v, tau_g, RNG.normal(scale=0.5, size=3),
                RNG.normal(scale=0.2, size=3), RNG.normal(size=3), _random_rotation(),
                _gains(m), 50.0, singular_damping, zeta)
        compiled, fault = _law(_law_kernel.controller_update, *args)
        assert fault == 0.0
        python, _ = _law(PYTHON["controller_update"], *args)
        worst_py = max(worst_py, float(np.max(np.abs(compiled - python))))
        ref = reference.impedance_law(*args)
        worst_ref = max(worst_ref, float(np.max(np.abs(compiled - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))
    assert scale > 1.0                                  # real torques [N m], not a no-op
    assert worst_py <= 1e-12 * scale
    assert worst_ref < 1e-8 * scale


def test_rotation_vector_and_the_damping_helpers_equal_the_reference():
    for _ in range(50):
        R = _random_rotation()
        np.testing.assert_allclose(_law_kernel.rotation_vector(R), reference.rotation_vector(R),
                                   atol=1e-12)
        np.testing.assert_array_equal(_law_kernel.rotation_vector(R),
                                      PYTHON["rotation_vector"](R))
    A = RNG.normal(size=(6, 6))
    Linv = A @ A.T + 0.01 * np.eye(6)
    for damping in (1e-3, 0.0):
        Lam = _law_kernel.damped_task_inertia(Linv, damping)
        np.testing.assert_allclose(Lam, reference.damped_task_inertia(Linv, damping),
                                   rtol=1e-9, atol=1e-9 * np.abs(Lam).max())
    K = np.diag([400.0, 300.0, 40.0, 1500.0, 1200.0, 1000.0])
    D = _law_kernel.critical_damping(Lam, K, 0.7)
    np.testing.assert_allclose(D, reference.critical_damping(Lam, K, 0.7), rtol=1e-8,
                               atol=1e-8 * np.abs(D).max())


def test_damped_inverse_takes_the_eigen_route_where_the_cholesky_solve_fails():
    """A rank-one J M^-1 J^T with a damping below rounding: S^2 + damping^2 I is not
    numerically positive definite, so the damped inverse comes from S's eigenvalues."""
    u = np.array([1.0, 2.0, 0.5])
    Linv = np.outer(u, u)
    s = 1.0 / np.sqrt(np.diag(Linv))
    S = Linv * np.outer(s, s)
    S2 = S @ S + 1e-24 * np.eye(3)
    assert np.all(np.isnan(_law_kernel._cholesky_solve(S2, S)))      # the solve does fail
    Lam = _law_kernel.damped_task_inertia(Linv, 1e-12)
    assert np.all(np.isfinite(Lam))
    np.testing.assert_allclose(Lam, reference.damped_task_inertia(Linv, 1e-12), atol=1e-12)
    np.testing.assert_array_equal(Lam, PYTHON["damped_task_inertia"](Linv, 1e-12))


def test_law_kernel_nan_when_mass_matrix_is_not_positive_definite():
    m, nv = 6, 7
    J = RNG.normal(size=(m, nv))
    args = (-np.eye(nv), np.zeros(nv), np.hstack([np.eye(3), np.zeros((3, 1))]), J, np.zeros(m),
            np.zeros(nv), np.zeros(nv), np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3),
            np.hstack([np.eye(m), np.eye(m)]), 50.0, 1e-3, 0.0)
    terms = args[:6] + args[7:] + (1.0, 0.0, 0.0, 0.0, 0.0)
    assert np.all(np.isnan(_law_kernel.impedance_terms(*terms)))
    assert np.all(np.isnan(PYTHON["impedance_terms"](*terms)))
    # The controller's update takes the fail-safe: gravity compensation, a fault.
    tau_g = np.arange(1.0, 8.0)
    args = args[:6] + (tau_g,) + args[7:]
    for kernel in (_law_kernel.controller_update, PYTHON["controller_update"]):
        tau, fault = _law(kernel, *args)
        assert fault == 1.0
        np.testing.assert_array_equal(tau, -tau_g)


def test_a_numba_failure_warns_once_and_the_python_version_answers(monkeypatch):
    from numba.core.errors import TypingError

    monkeypatch.setattr(_numba, "ENABLED", True)       # restored after the test
    assert _numba.ready()                              # compiled before the failure below

    def broken(*args):
        raise TypingError("simulated numba failure")    # numba's own error
    monkeypatch.setattr(_law_kernel, "controller_update", broken)
    A = RNG.normal(size=(7, 7))
    J = RNG.normal(size=(6, 7))
    args = (A @ A.T + np.eye(7), np.ones(7), np.hstack([np.eye(3), np.ones((3, 1))]), J,
            np.ones(6), np.ones(7), np.ones(7), np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3),
            np.hstack([np.eye(6), np.eye(6)]), 50.0, 1e-3, 0.0)
    def law(*args):
        return _law(lambda *a: _law_kernel.call("controller_update", *a), *args)[0]
    with pytest.warns(RuntimeWarning, match="simulated numba failure"):
        tau = law(*args)
    assert not _numba.ENABLED
    np.testing.assert_array_equal(tau, _law(PYTHON["controller_update"], *args)[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # no second warning
        np.testing.assert_array_equal(law(*args), tau)


def test_another_error_of_a_compiled_call_propagates_and_numba_stays_on(monkeypatch):
    """Only numba's own errors switch the kernels off; a bug or a bad argument is the caller's."""
    monkeypatch.setattr(_numba, "ENABLED", True)
    assert _numba.ready()

    def buggy(*args):
        raise IndexError("index 3 is out of bounds")
    monkeypatch.setattr(_law_kernel, "rotation_vector", buggy)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # no warning either
        with pytest.raises(IndexError, match="out of bounds"):
            _law_kernel.call("rotation_vector", np.eye(3))
    assert _numba.ENABLED is True


def test_public_helpers_validate_their_arguments(kernels):
    """The compiled kernels have no bounds checks (a 2 x 2 'rotation' gave zeros): the
    public helpers refuse wrong shapes and values with an InputError, numba left on."""
    from drake_flowfield import InputError
    from drake_flowfield.robot.systems.impedance import (critical_damping,
                                                         damped_task_inertia, rotation_error)

    kernels(True)
    assert _numba.ready()
    bad_calls = [
        (lambda: rotation_error(np.eye(2), np.eye(2)), "R_WT"),
        (lambda: rotation_error(np.eye(3), 2.0 * np.eye(3)), "R_WD"),
        (lambda: rotation_error(np.eye(3), np.full((3, 3), np.nan)), "R_WD"),
        (lambda: damped_task_inertia(np.ones((3, 2)), 1e-3), "Lambda_inv"),
        (lambda: damped_task_inertia(np.eye(3), -1.0), "damping"),
        (lambda: damped_task_inertia(np.diag([1.0, np.inf, 1.0]), 1e-3), "Lambda_inv"),
        (lambda: critical_damping(np.eye(3), np.eye(2), 1.0), "K"),
        (lambda: critical_damping(np.eye(3)[:2], np.eye(3), 1.0), "Lambda"),
        (lambda: critical_damping(np.eye(3), np.eye(3), np.nan), "zeta"),
    ]
    for call, name in bad_calls:
        with pytest.raises(InputError, match=f"^{name}:"):
            call()
        assert _numba.ENABLED is True
    R = _random_rotation()
    np.testing.assert_allclose(rotation_error(R, R), np.zeros(3), atol=1e-12)
    np.testing.assert_array_equal(critical_damping([[2.0]], [[800.0]], 1.0),
                                  PYTHON["critical_damping"](np.array([[2.0]]),
                                                             np.array([[800.0]]), 1.0))


def test_a_warmup_registered_after_the_first_ready_runs_at_the_next(monkeypatch):
    """A kernel module imported after the kernels were compiled gets its warmup run."""
    monkeypatch.setattr(_numba, "ENABLED", True)
    monkeypatch.setattr(_numba, "_WARMUPS", list(_numba._WARMUPS))
    monkeypatch.setattr(_numba, "_WARMED", set(_numba._WARMED))
    assert _numba.ready()
    ran = []
    late = _numba.register_warmup(lambda: ran.append("late"))
    assert ran == []
    assert _numba.call(lambda a: a + 1, 1) == 2          # the next call runs it first
    assert ran == ["late"] and late in _numba._WARMED
    assert _numba.ready() and ran == ["late"]           # once


@pytest.fixture(scope="module")
def wam_controllers(wam):
    from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
    from drake_flowfield.robot.systems import ImpedanceController

    plant, instance, tip = wam
    # The tank off: these states are random, their driving power far beyond what a tank of
    # 2 J lets through in 1 ms (the tank's own tests are in test_passivity.py).
    ctrls = {
        "pose": ImpedanceController(plant, instance, tip, energy_tank=False),
        "position": ImpedanceController(plant, instance, tip, task="position",
                                        energy_tank=False),
        "variable gains": ImpedanceController(plant, instance, tip, energy_tank=False),
        "critical damping": ImpedanceController(plant, instance, tip, damping_ratio=0.9,
                                                energy_tank=False),
        "scheduled": ImpedanceController(plant, instance, tip, energy_tank=False),
        "dragged": ImpedanceController(plant, instance, tip, energy_tank=False),
    }
    return plant, np.asarray(WAM_DRAWING_POSTURE, float), ctrls, instance


@pytest.mark.parametrize("name", ["pose", "position", "variable gains", "critical damping",
                                  "scheduled", "dragged"])
def test_controller_law_compiled_and_python_agree_with_the_reference(kernels, wam_controllers,
                                                                     name):
    """The controller's generalized forces: compiled kernel, pure-Python kernel, reference
    (with the damping sampled at the controller's period; dragged: the translational
    damping ``D - (D - d_free) w w^T`` for the drag w, d_free the free-space damping)."""
    plant, q0, ctrls, _ = wam_controllers
    ctrl = ctrls[name]
    ctx = ctrl.CreateDefaultContext()
    R_WD = _random_rotation()
    m = 3 if name == "position" else 6
    KD = ctrl.gains.stacked("position" if m == 3 else "pose").copy()
    if name == "variable gains":
        A = RNG.normal(size=(3, 3))
        K = 800.0 * np.eye(3) + 100.0 * (A @ A.T)
        ctrl.GetInputPort("K_trans").FixValue(ctx, K.reshape(-1))
        ctrl.GetInputPort("D_trans").FixValue(ctx, (0.05 * K).reshape(-1))
        KD[3:, 3:6], KD[3:, 9:] = K, 0.05 * K
    worst, worst_ref, scale = 0.0, 0.0, 0.0
    for _ in range(30):
        x = np.concatenate([q0 + 0.3 * RNG.normal(size=7), RNG.normal(size=7)])
        ctrl.GetInputPort("estimated_state").FixValue(ctx, x)
        desired = [RNG.normal(scale=0.5, size=3), RNG.normal(scale=0.2, size=3),
                   RNG.normal(scale=1.0, size=3)]
        ctrl.GetInputPort("desired_WT").FixValue(ctx, np.concatenate(desired))
        a = 1.0
        if name in ("scheduled", "dragged"):
            a = float(RNG.uniform(0.0, 1.0))
            ctrl.GetInputPort("activation").FixValue(ctx, [a])
        KD_now = KD
        if name == "dragged":
            u = RNG.normal(size=3)
            w = RNG.uniform(0.0, 1.0) * u / np.linalg.norm(u)
            ctrl.GetInputPort("drag").FixValue(ctx, w)
            KD_now = KD.copy()
            KD_now[3:, 9:] -= (120.0 - ctrl.free_space.damping) * np.outer(w, w)
        kernels(True)
        fast, fault_fast = ctrl.CalcGeneralizedForces(ctx, R_WD)
        kernels(False)
        slow, fault_slow = ctrl.CalcGeneralizedForces(ctx, R_WD)
        assert not fault_fast and not fault_slow
        M, Cv, X34, J, Jdot_v, v, tau_g = _drake_terms(plant, ctrl.tip_frame, x)
        if m == 3:
            J, Jdot_v = J[3:], Jdot_v[3:]
        free = ctrl.free_space
        terms = reference.impedance_terms(M, Cv, X34, J, Jdot_v, v, *desired, R_WD, KD_now,
                                          50.0, 1e-3, ctrl.gains.damping_ratio, a, free.damping,
                                          free.friction, free.friction_speed, ctrl.period)
        ref = terms[0] + terms[1] - tau_g
        worst = max(worst, float(np.max(np.abs(fast - slow))))
        worst_ref = max(worst_ref, float(np.max(np.abs(fast - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))
    assert scale > 1.0                        # real torques [N m], not a no-op
    assert worst <= 1e-12 * scale
    assert worst_ref < 1e-8 * scale


def test_closed_loop_is_the_same_with_and_without_kernels(kernels):
    """The WAM drawing a learned field on the board: one tip path, either way."""
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.experiments.letters import letters_field
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    field, p_start = letters_field(n_per_letter=4, n_demos=3)
    q0 = WamPenIK(p_start)
    paths = {}
    for on in (True, False):
        kernels(on)
        built = MakeArmDiagram(field, q0=q0, field_period=0.01, log_period=0.01, max_speed=0.0)
        paths[on] = simulate(built, 1.0)["p_WT"]
    travelled = float(np.sum(np.linalg.norm(np.diff(paths[False], axis=0), axis=1)))
    assert travelled > 0.01                                  # it drew something [m]
    assert float(np.max(np.abs(paths[True] - paths[False]))) < 1e-12      # [m]


def test_law_kernel_that_is_not_finite_gives_the_fail_safe(kernels, wam_controllers,
                                                           monkeypatch):
    """A non-finite law (M not positive definite) gives gravity compensation and the fault."""
    plant, q0, ctrls, _ = wam_controllers
    ctrl = ctrls["pose"]
    ctx = ctrl.CreateDefaultContext()
    x = np.concatenate([q0, np.full(7, 0.1)])
    ctrl.GetInputPort("estimated_state").FixValue(ctx, x)
    ctrl.GetInputPort("desired_WT").FixValue(ctx, np.full(9, 0.01))
    class NotPositiveDefinite:
        """The plant, with a mass matrix that is not positive definite."""
        def __getattr__(self, name):
            return getattr(plant, name)

        def CalcMassMatrix(self, context):
            return -np.eye(7)
    tau_g = _drake_terms(plant, ctrl.tip_frame, x)[-1]
    assert np.all(np.isfinite(ctrl.CalcGeneralizedForces(ctx, np.eye(3))[0]))
    monkeypatch.setattr(ctrl, "_plant", NotPositiveDefinite())
    for on in (True, False):
        kernels(on)
        out, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
        assert fault
        np.testing.assert_array_equal(out, -tau_g)
