"""Unit tests of the Drake systems (no closed loop): FixValue the inputs, Eval the outputs."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
from drake_flowfield.learning.fields import CircleField, ConstantField, ZeroField
from drake_flowfield.robot.systems import (
    FlowFieldSource,
    GraspSegment,
    HumanForceScript,
    ImpedanceController,
    LiveHand,
    PushSegment,
    TipStateSource,
    TipVelocityEstimator,
    damped_task_inertia,
    hand_force,
    min_jerk,
    rotation_error,
)
from drake_flowfield.robot.systems.impedance import critical_damping

RNG = np.random.default_rng(3)


# ------------------------------------------------------------------ fields
@pytest.mark.parametrize("field", [
    CircleField([0.8, 0.0, 0.4], [1.0, 0.2, -0.1], 0.1, 0.1, gain=5.0),
    CircleField([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.05, 0.3, gain=2.0),
    ConstantField([0.1, -0.2, 0.05]),
    ZeroField(),
])
def test_field_acceleration_matches_finite_differences(field):
    h = 1e-6
    worst = 0.0
    for _ in range(20):
        x = RNG.normal(size=3) * 0.2 + getattr(field, "center", np.zeros(3))
        xdot = RNG.normal(size=3)
        fd = (field.velocity(x + h * xdot) - field.velocity(x - h * xdot)) / (2 * h)
        worst = max(worst, np.max(np.abs(field.acceleration(x, xdot) - fd)))
    assert worst < 1e-7
    assert field.weights(np.zeros(3)).shape == (0,)


def test_circle_field_is_a_limit_cycle_of_the_given_speed():
    f = CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1, gain=5.0)
    for phi in np.linspace(0, 2 * np.pi, 7):
        x = f.center + 0.1 * np.array([0.0, np.cos(phi), np.sin(phi)])
        v = f.velocity(x)
        assert np.linalg.norm(v) == pytest.approx(0.1, rel=1e-12)
        assert abs(v @ (x - f.center)) < 1e-14 and abs(v[0]) < 1e-14
        assert f.distance(x) < 1e-15
    # Off the circle the field points back towards it (distance decreases).
    x = f.center + np.array([0.02, 0.13, 0.0])
    d0 = f.distance(x)
    assert f.distance(x + 1e-3 * f.velocity(x)) < d0


def test_field_validation():
    with pytest.raises(ValueError, match="radius"):
        CircleField([0, 0, 0], [0, 0, 1], -1.0, 0.1)
    with pytest.raises(ValueError, match="normal"):
        CircleField([0, 0, 0], [0, 0, 0], 0.1, 0.1)
    with pytest.raises(ValueError, match="v_W"):
        ConstantField([0.0, np.nan, 0.0])


# ------------------------------------------------------------ FlowFieldSource
_KEEP = []  # keep simulators alive for the duration of the module


def _initialized(system, inputs, t=0.0):
    """A context of ``system`` with fixed inputs, after its initialisation events."""
    sim = Simulator(system)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    ctx.SetTime(t)
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(ctx, value)
    sim.Initialize()
    return sim, ctx


def _source_context(source, p, v, t=0.0):
    return _initialized(source, {"p_WT": p, "v_WT": v}, t)[1]


def _reinitialize(system, ctx, inputs):
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(ctx, value)
    sim = [s for s in _KEEP if s.get_context() is ctx or s.get_mutable_context() is ctx]
    (sim[0] if sim else None).Initialize()


def test_flow_source_computes_eq7_exactly():
    f = CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1, gain=5.0)
    dt = 0.01
    p = np.array([0.81, 0.03, 0.47])
    v_meas = np.array([0.0, 0.2, -0.1])
    v_d = f.velocity(p)
    a_d = f.acceleration(p, v_d)
    expected = p + dt * v_d + 0.5 * dt**2 * a_d
    poly = FlowFieldSource(f, dt)
    ctx = _source_context(poly, p, v_meas, t=1.0)
    assert poly.GetOutputPort("fault").Eval(ctx)[0] == 0.0
    assert poly.GetOutputPort("weights").Eval(ctx).shape == (0,)
    for tau in (0.0, 0.004, dt):
        ctx.SetTime(1.0 + tau)
        np.testing.assert_allclose(poly.GetOutputPort("p_WT_desired").Eval(ctx),
                                   p + tau * v_d + 0.5 * tau**2 * a_d, atol=1e-15)
        np.testing.assert_allclose(poly.GetOutputPort("v_WT_desired").Eval(ctx),
                                   v_d + tau * a_d, atol=1e-15)
        np.testing.assert_allclose(poly.GetOutputPort("a_WT_desired").Eval(ctx), a_d,
                                   atol=1e-15)
    # At tau = dt the polynomial is eq. (7).
    np.testing.assert_allclose(poly.GetOutputPort("p_WT_desired").Eval(ctx), expected, atol=1e-15)
    # The stacked output is the three, bit for bit.
    for t in (1.0, 1.003, 1.0 + dt, 1.02):
        ctx.SetTime(t)
        stacked = poly.GetOutputPort("desired_WT").Eval(ctx)
        np.testing.assert_array_equal(stacked, np.concatenate(
            [poly.GetOutputPort(n).Eval(ctx)
             for n in ("p_WT_desired", "v_WT_desired", "a_WT_desired")]))


class _BrokenField:
    n_components_ = 2

    def velocity(self, x):
        return np.array([np.nan, 0.0, 0.0])

    def acceleration(self, x, xdot):
        return np.zeros(3)

    def weights(self, x):
        return np.array([0.5, 0.5])


def test_flow_source_nan_gives_finite_outputs_and_fault():
    f = CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1)
    source = FlowFieldSource(f, 0.01)
    # Good update, then a NaN measurement: the last finite anchor is kept.
    p = np.array([0.8, 0.1, 0.4])
    ctx = _source_context(source, p, np.zeros(3))
    _reinitialize(source, ctx, {"p_WT": [np.nan, 0.0, 0.0]})
    for name in ("p_WT_desired", "v_WT_desired", "a_WT_desired"):
        assert np.all(np.isfinite(source.GetOutputPort(name).Eval(ctx)))
    np.testing.assert_array_equal(source.GetOutputPort("p_WT_desired").Eval(ctx), p)
    np.testing.assert_array_equal(source.GetOutputPort("v_WT_desired").Eval(ctx), np.zeros(3))
    assert source.GetOutputPort("fault").Eval(ctx)[0] == 1.0
    # A field that returns NaN: measured position held, zero velocity, fault.
    broken = FlowFieldSource(_BrokenField(), 0.01)
    ctx = _source_context(broken, p, np.zeros(3))
    np.testing.assert_array_equal(broken.GetOutputPort("p_WT_desired").Eval(ctx), p)
    np.testing.assert_array_equal(broken.GetOutputPort("weights").Eval(ctx), np.zeros(2))
    assert broken.GetOutputPort("fault").Eval(ctx)[0] == 1.0


class _RefusingField(ZeroField):
    """A field that refuses to evaluate once ``refuse`` is set, as a FlowField does whose
    weighting or gate radii were changed after its fit; or that overflows with ``overflow``."""

    refuse = False
    overflow = False

    def velocity(self, x):
        if self.refuse:
            raise InputError("weighting: fitted under another scheme")
        if self.overflow:
            raise FloatingPointError("overflow")
        return super().velocity(x)


def test_flow_source_refusal_of_the_field_raises_and_is_no_silent_fault():
    from drake_flowfield import FlowField

    t = np.linspace(0.0, 2.0 * np.pi, 200)
    X = np.column_stack([0.8 + 0.0 * t, 0.1 * np.cos(t), 0.4 + 0.1 * np.sin(t)])
    V = np.column_stack([0.0 * t, -0.1 * np.sin(t), 0.1 * np.cos(t)])
    field = FlowField(4, "gmm").fit(X, V)
    field.set_params(weighting="independent")             # changed after the fit
    with pytest.raises(InputError, match="fitted under 'gmm' weights"):
        FlowFieldSource(field, 0.01)                     # the field's own message, at once
    field.set_params(weighting="gmm")
    source = FlowFieldSource(field, 0.01)
    field.set_params(weighting="independent")             # after the source was built
    with pytest.raises(InputError, match="fitted under 'gmm' weights"):
        _source_context(source, X[0], np.zeros(3))       # propagates out of the update

    refusing = _RefusingField()
    source = FlowFieldSource(refusing, 0.01)
    refusing.refuse = True
    with pytest.raises(InputError, match="fitted under another scheme"):
        _source_context(source, X[0], np.zeros(3))
    # An arithmetic error at run time stays the fail-safe: zero command, fault raised.
    refusing.refuse, refusing.overflow = False, True
    ctx = _source_context(source, X[0], np.zeros(3))
    assert source.GetOutputPort("fault").Eval(ctx)[0] == 1.0
    np.testing.assert_array_equal(source.GetOutputPort("v_WT_desired").Eval(ctx), np.zeros(3))


def test_flow_source_validation():
    with pytest.raises(ValueError, match="period"):
        FlowFieldSource(ZeroField(), 0.0)
    with pytest.raises(ValueError, match="anchor_period"):
        FlowFieldSource(ZeroField(), 0.01, anchor_period=0.003)
    with pytest.raises(TypeError, match="presentation"):
        FlowFieldSource(ZeroField(), presentation="hold")      # removed: one presentation
    with pytest.raises(ValueError, match="velocity"):
        FlowFieldSource(object())

    class Planar(ZeroField):
        dim_ = 2
    with pytest.raises(ValueError, match="dim_"):
        FlowFieldSource(Planar())


# ------------------------------------------------------------------- plant
def _controller_context(ctrl, plant, q, v, p_d, v_d=np.zeros(3), a_d=np.zeros(3)):
    """Context after initialisation (R_WT_desired latched) and the update at t = 0."""
    sim, ctx = _initialized(ctrl, {"estimated_state": np.concatenate([q, v]),
                                   "desired_WT": np.concatenate([p_d, v_d, a_d])})
    sim.AdvanceTo(1e-9)  # dispatches the periodic update at t = 0
    return ctx


def _update(ctrl, ctx):
    return (ctrl.GetOutputPort("actuation").Eval(ctx).copy(),
            ctrl.GetOutputPort("fault").Eval(ctx)[0])


def _at(plant, q, v=None):
    """A plant context at q (and v), and the gravity generalized forces there."""
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    if v is not None:
        plant.SetVelocities(ctx, v)
    return ctx, plant.CalcGravityGeneralizedForces(ctx)


def _tip(plant, frame, q):
    return frame.CalcPoseInWorld(_at(plant, q)[0])


def test_gravity_compensation_mode_equals_minus_tau_g(wam):
    plant, instance, frame = wam
    ctrl = ImpedanceController(plant, instance, frame, gravity_compensation_only=True)
    for q in (np.array(WAM_DRAWING_POSTURE), np.array([0.3, -0.5, 0.2, 1.0, 0.1, -0.4, 0.2])):
        ctx, tau_g = _at(plant, q)
        c = _controller_context(ctrl, plant, q, np.zeros(7), np.zeros(3))
        tau, fault = _update(ctrl, c)
        print(f"gravity compensation at q={np.round(q, 2)}: tau = {np.round(tau, 3)} N m")
        np.testing.assert_allclose(tau, np.clip(-tau_g, -ctrl.effort_limits, ctrl.effort_limits),
                                   atol=1e-12)
        assert fault == 0.0
    # Drake's sign: tau_g = -dV/dq, so the compensation -tau_g is the gradient of the
    # potential energy V (finite differences).
    h = 1e-6
    grad = np.zeros(7)
    for i in range(7):
        for sgn in (1, -1):
            dq = np.zeros(7)
            dq[i] = sgn * h
            plant.SetPositions(ctx, q + dq)
            grad[i] += sgn * plant.CalcPotentialEnergy(ctx) / (2 * h)
    np.testing.assert_allclose(tau, grad, atol=1e-5)


def test_stiffness_term_pulls_the_tip_back(wam):
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE)
    X_WT = _tip(plant, frame, q)
    ctx, tau_g = _at(plant, q)
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                          plant.world_frame(), plant.world_frame())
    ctrl = ImpedanceController(plant, instance, frame, R_WT_desired=X_WT.rotation(),
                               effort_limits=np.full(7, 1e6))
    worst = -np.inf
    for _ in range(10):
        delta = RNG.normal(size=3)
        delta *= 0.005 / np.linalg.norm(delta)
        # The tip is displaced by delta from the desired point: p_d = p - delta.
        c = _controller_context(ctrl, plant, q, np.zeros(7), X_WT.translation() - delta)
        tau, _ = _update(ctrl, c)
        tau_stiff = tau + tau_g  # at rest, the rest of the law is the stiffness term
        # Joint power of the stiffness torque along the displacement's joint motion:
        # F_W . delta < 0, F_W from J^T F = tau_stiff (least squares on the 6 rows).
        F = np.linalg.lstsq(J.T, tau_stiff, rcond=None)[0]
        worst = max(worst, F[3:] @ delta)
        np.testing.assert_allclose(F[3:], -1500.0 * delta, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(F[:3], 0.0, atol=1e-9)
    print(f"stiffness force along the displacement: max F.delta = {worst:.4f} N m (< 0)")
    assert worst < 0


def test_saturation_at_effort_limits(wam):
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE)
    ctrl = ImpedanceController(plant, instance, frame)
    limits = ctrl.effort_limits
    np.testing.assert_allclose(limits, [62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36])
    c = _controller_context(ctrl, plant, q, np.zeros(7),
                            _tip(plant, frame, q).translation() + [0.0, 0.5, 0.3])
    tau, fault = _update(ctrl, c)
    print(f"1 m-scale error: |tau| / limit = {np.round(np.abs(tau) / limits, 3)}")
    assert np.all(np.abs(tau) <= limits + 1e-12)
    assert np.any(np.isclose(np.abs(tau), limits))
    assert fault == 0.0


def test_nan_input_gives_finite_torque_and_fault(wam):
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE)
    ctrl = ImpedanceController(plant, instance, frame)
    _, tau_g = _at(plant, q)
    for p_d, v_d, a_d in (([np.nan, 0, 0], [0, 0, 0], [0, 0, 0]),
                          ([0.8, 0, 0.4], [0, np.inf, 0], [0, 0, 0]),
                          ([0.8, 0, 0.4], [0, 0, 0], [0, 0, -np.inf])):
        c = _controller_context(ctrl, plant, q, np.zeros(7), p_d, v_d, a_d)
        tau, fault = _update(ctrl, c)
        assert np.all(np.isfinite(tau)) and fault == 1.0
        np.testing.assert_allclose(tau, np.clip(-tau_g, -ctrl.effort_limits, ctrl.effort_limits),
                                   atol=1e-12)
    c = _controller_context(ctrl, plant, np.full(7, np.nan), np.zeros(7), [0.8, 0, 0.4])
    tau, fault = _update(ctrl, c)
    np.testing.assert_array_equal(tau, np.zeros(7))
    assert fault == 1.0
    # Huge but finite inputs (no overflow warning; the torque saturates).
    c = _controller_context(ctrl, plant, q, np.zeros(7), [1e160, 0.0, 0.4], [0, 1e200, 0])
    tau, _ = _update(ctrl, c)
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= ctrl.effort_limits)


def test_task_dynamics_are_those_of_the_impedance(wam):
    """With the law's torque, the plant's task acceleration is a_d + Lambda^-1 (-K e - D edot)
    (the printed law: D itself, not the sampled damping; the tank off)."""
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE) + RNG.normal(size=7) * 0.05
    v = RNG.normal(size=7) * 0.2
    ctrl = ImpedanceController(plant, instance, frame, effort_limits=np.full(7, 1e6),
                               null_damping=0.0, sampled_damping=False, energy_tank=False)
    X_WT = _tip(plant, frame, q)
    p_d = X_WT.translation() + [0.003, -0.002, 0.001]
    v_d, a_d = np.array([0.05, 0.1, 0.0]), np.array([0.2, -0.3, 0.1])
    c = _controller_context(ctrl, plant, q, v, p_d, v_d, a_d)
    tau, _ = _update(ctrl, c)
    ctx, tau_g = _at(plant, q, v)
    M = plant.CalcMassMatrix(ctx)
    vdot = np.linalg.solve(M, tau + tau_g - plant.CalcBiasTerm(ctx))
    W = plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3), W, W)
    Ab = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, frame, np.zeros(3), W, W)
    xddot = J @ vdot + np.concatenate([Ab.rotational(), Ab.translational()])
    R = X_WT.rotation().matrix()
    e = np.concatenate([rotation_error(R, R), X_WT.translation() - p_d])
    K = np.diag([0, 0, 0, 1500.0, 1500.0, 1500.0])
    D = np.diag([0, 0, 0, 120.0, 120.0, 120.0])
    K[:3, :3] = R @ np.diag([400.0, 400.0, 40.0]) @ R.T
    D[:3, :3] = R @ np.diag([2.5, 2.5, 0.25]) @ R.T
    Lambda_inv = J @ np.linalg.solve(M, J.T)
    V = J @ v
    expected = np.concatenate([np.zeros(3), a_d]) + Lambda_inv @ (
        -K @ e - D @ (V - np.concatenate([np.zeros(3), v_d])))
    print(f"task acceleration error: {np.max(np.abs(xddot - expected)):.2e} (m/s^2, rad/s^2)")
    np.testing.assert_allclose(xddot, expected, atol=1e-6 * np.max(np.abs(expected)))


def test_damped_inverse_and_critical_damping():
    A = RNG.normal(size=(6, 6))
    S = A @ A.T + 0.1 * np.eye(6)
    S = np.diag([1e-3, 1e-3, 1e-3, 1.0, 1.0, 1.0]) @ S @ np.diag([1e-3, 1e-3, 1e-3, 1, 1, 1]) \
        + np.diag([1e-7] * 3 + [0.0] * 3)
    np.testing.assert_allclose(damped_task_inertia(S, 1e-6) @ S, np.eye(6), atol=1e-6)
    singular = np.outer([1.0, 2.0, 0.5], [1.0, 2.0, 0.5])
    L = damped_task_inertia(singular, 1e-3)
    assert np.all(np.isfinite(L)) and np.max(np.abs(L)) < 1e4
    D = critical_damping(np.array([[2.0]]), np.array([[800.0]]), 1.0)
    assert D[0, 0] == pytest.approx(2.0 * np.sqrt(1600.0))


def test_rotation_error():
    from pydrake.math import RotationMatrix
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    Rd = RotationMatrix.MakeXRotation(0.4).matrix()
    from pydrake.common.eigen_geometry import AngleAxis
    R = RotationMatrix(AngleAxis(0.7, axis)).matrix() @ Rd
    np.testing.assert_allclose(rotation_error(R, Rd), 0.7 * axis, atol=1e-12)


def test_rotation_vector_matches_drakes_angle_axis():
    """The control law's rotation vector (Shepperd's quaternion route) equals Drake's
    ``RotationMatrix.ToAngleAxis`` at every angle."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RotationMatrix

    rng = np.random.default_rng(3)
    # Every branch of Shepperd's method: small angles, about pi around each
    # axis (the largest diagonal entry), and random rotations.
    angles = np.concatenate([[0.0, 1e-9, 1e-4, np.pi - 1e-6, np.pi], rng.uniform(0, np.pi, 200)])
    worst = 0.0
    for i, angle in enumerate(angles):
        axis = np.eye(3)[i % 3] if i < 15 else rng.standard_normal(3)
        axis = axis / np.linalg.norm(axis)
        R = RotationMatrix(AngleAxis(angle, axis)).matrix()
        ours = rotation_error(R, np.eye(3))
        aa = RotationMatrix(R).ToAngleAxis()
        drakes = aa.angle() * aa.axis()
        if angle > np.pi - 1e-5:
            # At pi the sign of the axis is arbitrary (both are the same
            # rotation), and near it the axis is ill-conditioned in R.
            np.testing.assert_allclose(np.abs(ours), np.abs(drakes), atol=1e-7)
            continue
        worst = max(worst, float(np.max(np.abs(ours - drakes))))
        assert np.linalg.norm(ours) == pytest.approx(angle, abs=1e-7)
    assert worst < 1e-12


def test_controller_validation(wam):
    plant, instance, frame = wam
    with pytest.raises(ValueError, match="K_trans"):
        ImpedanceController(plant, instance, frame, K_trans=-1.0)
    with pytest.raises(ValueError, match="D_rot"):
        ImpedanceController(plant, instance, frame, D_rot=[[1, 2, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="task"):
        ImpedanceController(plant, instance, frame, task="joint")
    with pytest.raises(ValueError, match="tip_frame"):
        ImpedanceController(plant, instance, "no_such_frame")
    with pytest.raises(ValueError, match="effort_limits"):
        ImpedanceController(plant, instance, frame, effort_limits=np.ones(6))


def test_bad_or_absent_desired_input_gives_gravity_compensation(wam):
    """A NaN anywhere in desired_WT, or desired_WT not connected: gravity compensation and
    the fault flag; the optional inputs not connected take their neutral values."""
    plant, instance, frame = wam
    q = np.asarray(WAM_DRAWING_POSTURE, dtype=float)
    v = np.linspace(-0.2, 0.2, 7)
    x = np.concatenate([q, v])
    p_d = _tip(plant, frame, q).translation() + np.array([0.01, -0.005, 0.02])
    desired = np.concatenate([p_d, [0.05, 0.0, -0.02], [0.1, 0.2, 0.0]])
    ctrl = ImpedanceController(plant, instance, frame)
    sim, ctx = _initialized(ctrl, {"estimated_state": x, "desired_WT": desired})
    sim.AdvanceTo(1e-9)
    tau, fault = _update(ctrl, ctx)
    assert fault == 0.0 and np.max(np.abs(tau)) > 1.0       # real torques [N m]
    # The neutral values, given: the same torque, bit for bit.
    g = ctrl.gains
    sim, ctx = _initialized(ctrl, {"estimated_state": x, "desired_WT": desired,
                                   "K_trans": g.K_trans.ravel(), "D_trans": g.D_trans.ravel(),
                                   "activation": [1.0], "drag": np.zeros(3)})
    sim.AdvanceTo(1e-9)
    np.testing.assert_array_equal(_update(ctrl, ctx)[0], tau)
    gravity_only = ImpedanceController(plant, instance, frame, gravity_compensation_only=True)
    sim, ctx = _initialized(gravity_only, {"estimated_state": x})
    sim.AdvanceTo(1e-9)
    tau_g = _update(gravity_only, ctx)[0]
    nan_desired = desired.copy()
    nan_desired[7] = np.nan
    for inputs in ({"estimated_state": x}, {"estimated_state": x, "desired_WT": nan_desired}):
        sim, ctx = _initialized(ctrl, inputs)
        sim.AdvanceTo(1e-9)
        tau_bad, fault_bad = _update(ctrl, ctx)
        assert fault_bad == 1.0 and np.all(np.isfinite(tau_bad))
        np.testing.assert_allclose(tau_bad, tau_g, atol=1e-12)


def test_position_task_has_three_rows(wam):
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE)
    ctrl = ImpedanceController(plant, instance, frame, task="position",
                               effort_limits=np.full(7, 1e6))
    delta = np.array([0.0, 0.004, -0.002])
    c = _controller_context(ctrl, plant, q, np.zeros(7), _tip(plant, frame, q).translation() - delta)
    tau, _ = _update(ctrl, c)
    ctx, tau_g = _at(plant, q)
    Jv = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                                plant.world_frame(), plant.world_frame())
    np.testing.assert_allclose(tau + tau_g,
                               Jv.T @ (-1500.0 * delta), atol=1e-9)


def test_controller_tip_outputs_are_the_exact_kinematics_at_each_new_state(wam):
    """The controller's p_WT and v_WT (read by the FlowFieldCommand each step) equal a
    TipStateSource's at the same state bit for bit, follow each new state (the pose its
    cache entry holds is not stale) and are NaN at a non-finite one."""
    plant, instance, frame = wam
    ctrl = ImpedanceController(plant, instance, frame)
    tip = TipStateSource(plant, frame)
    c, t = ctrl.CreateDefaultContext(), tip.CreateDefaultContext()
    for _ in range(3):
        x = np.concatenate([np.array(WAM_DRAWING_POSTURE) + RNG.normal(size=7) * 0.2,
                            RNG.normal(size=7) * 0.3])
        ctrl.GetInputPort("estimated_state").FixValue(c, x)
        tip.get_input_port(0).FixValue(t, x)
        for name in ("p_WT", "v_WT"):
            np.testing.assert_array_equal(ctrl.GetOutputPort(name).Eval(c),
                                          tip.GetOutputPort(name).Eval(t))
        np.testing.assert_allclose(ctrl.GetOutputPort("p_WT").Eval(c),
                                   _tip(plant, frame, x[:7]).translation(), atol=1e-15)
    ctrl.GetInputPort("estimated_state").FixValue(c, np.full(14, np.nan))
    for name in ("p_WT", "v_WT"):
        assert np.all(np.isnan(ctrl.GetOutputPort(name).Eval(c)))


# ------------------------------------------------------------- tip systems
def test_tip_state_source_matches_kinematics_and_finite_differences(wam):
    plant, _, frame = wam
    tip = TipStateSource(plant, frame)
    q = np.array(WAM_DRAWING_POSTURE)
    v = RNG.normal(size=7) * 0.3
    ctx = tip.CreateDefaultContext()
    tip.get_input_port(0).FixValue(ctx, np.concatenate([q, v]))
    p = tip.GetOutputPort("p_WT").Eval(ctx)
    np.testing.assert_allclose(p, _tip(plant, frame, q).translation(), atol=1e-15)
    h = 1e-6
    fd = (_tip(plant, frame, q + h * v).translation()
          - _tip(plant, frame, q - h * v).translation()) / (2 * h)
    np.testing.assert_allclose(tip.GetOutputPort("v_WT").Eval(ctx), fd, atol=1e-8)


def test_velocity_estimator_ramp_and_filter_gain():
    T, fc = 0.001, 30.0
    est = TipVelocityEstimator(T, fc)
    assert est.alpha == pytest.approx(1 - np.exp(-2 * np.pi * fc * T))
    v_true = np.array([0.1, -0.05, 0.02])
    sim, ctx = _initialized(est, {"p_WT": np.zeros(3)})
    sim.AdvanceTo(0.5 * T)  # the update at t = 0 (p still 0)
    out = []
    for k in range(1, 400):
        est.get_input_port(0).FixValue(ctx, v_true * k * T)
        sim.AdvanceTo((k + 0.5) * T)
        out.append(est.get_output_port(0).Eval(ctx).copy())
    out = np.array(out)
    # Steady state: a constant velocity is reproduced; the first-order lag is 1/(2 pi fc).
    np.testing.assert_allclose(out[-1], v_true, rtol=1e-6)
    k63 = np.argmax(out[:, 0] > (1 - np.exp(-1)) * v_true[0])
    print(f"estimator: 63 % rise after {k63 + 1} samples (tau = {1 / (2 * np.pi * fc) / T:.1f})")
    assert abs((k63 + 1) - 1 / (2 * np.pi * fc) / T) <= 1.5
    with pytest.raises(ValueError, match="cutoff_hz"):
        TipVelocityEstimator(0.001, 0.0)


# ------------------------------------------------------------------- human
def test_min_jerk_endpoints():
    assert min_jerk(0.0) == (0.0, 0.0)
    assert min_jerk(1.0) == (1.0, 0.0)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)
    h = 1e-6
    for s in (0.1, 0.4, 0.9):
        assert min_jerk(s)[1] == pytest.approx((min_jerk(s + h)[0] - min_jerk(s - h)[0]) / (2 * h),
                                               rel=1e-6)


def _human_context(human, t, p, v):
    ctx = human.CreateDefaultContext()
    ctx.SetTime(t)
    human.GetInputPort("p_WH").FixValue(ctx, p)
    human.GetInputPort("v_WH").FixValue(ctx, v)
    return ctx


def test_human_force_law_and_segments(wam):
    plant, _, frame = wam
    P = np.array([[0.8, 0.0, 0.4], [0.8, 0.1, 0.4], [0.8, 0.1, 0.5]])
    grasp = GraspSegment(1.0, 3.0, P, K_h=400.0, D_h=20.0)
    bounded = GraspSegment(4.0, 5.0, P[:1], K_h=400.0, D_h=0.0, f_max=5.0)
    push = PushSegment(6.0, 7.0, [0.0, 20.0, 0.0], ramp=0.1)
    human = HumanForceScript([grasp, bounded, push], plant, frame)
    # Waypoints evenly spaced: the hand is at P[1] at t = 2, at rest.
    p_hand, v_hand = grasp.hand(2.0)
    np.testing.assert_allclose(p_hand, P[1], atol=1e-15)
    np.testing.assert_allclose(v_hand, 0.0, atol=1e-15)
    np.testing.assert_allclose(grasp.hand(1.5)[0], 0.5 * (P[0] + P[1]), atol=1e-15)
    np.testing.assert_allclose(grasp.hand(1.5)[1], [0.0, 1.875 * 0.1 / 1.0, 0.0], atol=1e-12)
    p, v = np.array([0.79, 0.02, 0.41]), np.array([0.0, 0.1, 0.0])
    ctx = _human_context(human, 1.5, p, v)
    ph, vh = grasp.hand(1.5)
    expected = 400.0 * (ph - p) + 20.0 * (vh - v)
    np.testing.assert_allclose(human.GetOutputPort("f_human_W").Eval(ctx), expected, atol=1e-12)
    forces = human.GetOutputPort("spatial_force").Eval(ctx)
    assert len(forces) == 1
    np.testing.assert_allclose(forces[0].F_Bq_W.translational(), expected, atol=1e-12)
    np.testing.assert_allclose(forces[0].F_Bq_W.rotational(), 0.0)
    assert forces[0].body_index == frame.body().index()
    np.testing.assert_allclose(forces[0].p_BoBq_B, frame.GetFixedPoseInBodyFrame().translation())
    assert human.GetOutputPort("grasping").Eval(ctx)[0] == 1.0
    # Bounded.
    ctx = _human_context(human, 4.5, P[0] + [0.0, 0.5, 0.0], np.zeros(3))
    f = human.GetOutputPort("f_human_W").Eval(ctx)
    assert np.linalg.norm(f) == pytest.approx(5.0)
    np.testing.assert_allclose(f / 5.0, [0.0, -1.0, 0.0], atol=1e-12)
    # Push with ramps.
    ctx = _human_context(human, 6.05, p, v)
    np.testing.assert_allclose(human.GetOutputPort("f_human_W").Eval(ctx), [0, 10.0, 0], atol=1e-9)
    ctx = _human_context(human, 6.5, p, v)
    np.testing.assert_allclose(human.GetOutputPort("f_human_W").Eval(ctx), [0, 20.0, 0])
    # Zero outside segments.
    for t in (0.0, 3.0, 3.5, 5.5, 7.0, 9.0):
        ctx = _human_context(human, t, p, v)
        np.testing.assert_array_equal(human.GetOutputPort("f_human_W").Eval(ctx), np.zeros(3))
        assert human.GetOutputPort("grasping").Eval(ctx)[0] == 0.0


def _live_hand_at(hand, context, command, p_WH, v_WH=np.zeros(3)):
    """Fix a LiveHand's inputs in ``context``."""
    hand.GetInputPort("command").FixValue(context, command)
    hand.GetInputPort("p_WH").FixValue(context, p_WH)
    hand.GetInputPort("v_WH").FixValue(context, v_WH)


def test_live_hand_moves_at_a_bounded_speed_and_holds_the_point_with_the_hand_law(wam):
    plant, _, frame = wam
    hand = LiveHand(plant, frame, K_h=400.0, D_h=20.0, max_speed=0.3, period=0.01)
    target0 = np.array([0.6, 0.0, 0.5])
    P, V = np.array([0.75, 0.05, 0.45]), np.array([0.0, 0.1, 0.0])
    simulator = Simulator(hand)
    context = simulator.get_mutable_context()
    _live_hand_at(hand, context, np.r_[target0, 0.0], P, V)
    simulator.Initialize()
    # Open hand: at its target, no force at all.
    np.testing.assert_array_equal(hand.GetOutputPort("p_hand").Eval(context), target0)
    assert hand.GetOutputPort("spatial_force").Eval(context) == []
    assert hand.GetOutputPort("grasping").Eval(context)[0] == 0.0
    # Grasp with a target 10 cm from the point: the hand closes on the point, then heads
    # for the target at 0.3 m/s, its position continuous between updates.
    target1 = P + [-0.1, 0.0, 0.0]
    hand.GetInputPort("command").FixValue(context, np.r_[target1, 1.0])
    simulator.AdvanceTo(0.105)           # updates at 0 (the grasp), 0.01, ..., 0.10
    t_grasp = 0.0
    p_hand = hand.GetOutputPort("p_hand").Eval(context)
    np.testing.assert_allclose(p_hand, P + [-0.3 * (0.105 - t_grasp), 0.0, 0.0], atol=1e-12)
    expected = hand_force(p_hand, [-0.3, 0.0, 0.0], P, V, 400.0, 20.0)
    np.testing.assert_allclose(hand.GetOutputPort("f_human_W").Eval(context), expected,
                               atol=1e-12)
    forces = hand.GetOutputPort("spatial_force").Eval(context)
    assert len(forces) == 1 and forces[0].body_index == frame.body().index()
    np.testing.assert_allclose(forces[0].F_Bq_W.translational(), expected, atol=1e-12)
    assert hand.GetOutputPort("grasping").Eval(context)[0] == 1.0
    # Arrived: at the target, at rest.
    simulator.AdvanceTo(0.5)
    np.testing.assert_allclose(hand.GetOutputPort("p_hand").Eval(context), target1, atol=1e-12)
    np.testing.assert_allclose(hand.GetOutputPort("f_human_W").Eval(context),
                               400.0 * (target1 - P) - 20.0 * V, atol=1e-9)
    # A target that is not finite holds the hand; a release drops the force at once.
    hand.GetInputPort("command").FixValue(context, [np.nan, 0.0, 0.0, 1.0])
    simulator.AdvanceTo(0.6)
    np.testing.assert_allclose(hand.GetOutputPort("p_hand").Eval(context), target1, atol=1e-12)
    hand.GetInputPort("command").FixValue(context, np.r_[target1, 0.0])
    simulator.AdvanceTo(0.615)
    assert hand.GetOutputPort("spatial_force").Eval(context) == []
    np.testing.assert_array_equal(hand.GetOutputPort("f_human_W").Eval(context), np.zeros(3))
    # A bounded hand.
    bounded = LiveHand(plant, frame, K_h=400.0, D_h=0.0, f_max=5.0)
    simulator = Simulator(bounded)
    context = simulator.get_mutable_context()
    _live_hand_at(bounded, context, np.r_[P + [0.0, 0.5, 0.0], 1.0], P)
    simulator.AdvanceTo(0.5)
    assert np.linalg.norm(bounded.GetOutputPort("f_human_W").Eval(context)) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="max_speed"):
        LiveHand(plant, frame, max_speed=0.0)


def test_human_validation(wam):
    plant, _, frame = wam
    with pytest.raises(ValueError, match="t_end > t_start"):
        GraspSegment(2.0, 1.0, [[0, 0, 0]])
    with pytest.raises(ValueError, match="p_W_hand"):
        GraspSegment(0.0, 1.0, [[0, 0, np.nan]])
    with pytest.raises(ValueError, match="p_W_hand"):
        GraspSegment(0.0, 1.0, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="times"):
        GraspSegment(0.0, 1.0, np.zeros((2, 3)), times=[0.5, 0.2])
    with pytest.raises(ValueError, match="times"):
        GraspSegment(0.0, 1.0, np.zeros((2, 3)), times=[0.0, 2.0])
    with pytest.raises(ValueError, match="K_h"):
        GraspSegment(0.0, 1.0, np.zeros(3), K_h=-5.0)
    with pytest.raises(ValueError, match="ramp"):
        PushSegment(0.0, 1.0, [1, 0, 0], ramp=0.7)
    with pytest.raises(ValueError, match="segments\\[0\\]"):
        HumanForceScript([(0.0, 1.0)], plant, frame)
    with pytest.raises(ValueError, match="frame"):
        HumanForceScript([], plant, "no_such_frame")


def test_arrays_given_are_copied_so_later_edits_of_the_callers_do_not_reach_the_system(wam):
    """No state outside the Context: the caller's arrays are copied (and stored read-only)."""
    import dataclasses

    plant, _, frame = wam
    f_W = np.array([0.0, 20.0, 0.0])
    push = PushSegment(0.0, 1.0, f_W)
    waypoints = np.array([[0.5, 0.0, 0.4], [0.5, 0.1, 0.4]])
    grasp = GraspSegment(0.0, 1.0, waypoints, interpolation="spline")
    hand_before = grasp.hand(0.5)
    v_W = np.array([0.1, 0.0, 0.0])
    constant = ConstantField(v_W)
    p_FT = np.array([0.0, 0.0, 0.05])
    tip = TipStateSource(plant, frame, p_FT)
    ctx = tip.CreateDefaultContext()
    tip.get_input_port(0).FixValue(ctx, np.concatenate([WAM_DRAWING_POSTURE, np.zeros(7)]))
    p_before = tip.GetOutputPort("p_WT").Eval(ctx).copy()
    for arr in (f_W, waypoints, v_W, p_FT):
        arr[...] = 7.0                                  # the caller edits its own arrays
    np.testing.assert_array_equal(push.force(0.5, np.zeros(3), np.zeros(3)), [0.0, 20.0, 0.0])
    for got, want in zip(grasp.hand(0.5), hand_before):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(constant.velocity(np.zeros(3)), [0.1, 0.0, 0.0])
    tip.get_input_port(0).FixValue(ctx, np.concatenate([WAM_DRAWING_POSTURE, np.zeros(7)]))
    np.testing.assert_array_equal(tip.GetOutputPort("p_WT").Eval(ctx), p_before)
    for stored in (push.f_W, grasp.p_W_hand, grasp.times, constant.v_W):
        assert not stored.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        grasp.K_h = 1.0                                 # segments are immutable
    with pytest.raises(dataclasses.FrozenInstanceError):
        push.f_W = np.zeros(3)
    # A changed copy is a new segment, with its own spline.
    moved = dataclasses.replace(grasp, p_W_hand=grasp.p_W_hand + [0.0, 0.0, 0.1])
    np.testing.assert_allclose(moved.hand(0.5)[0], hand_before[0] + [0.0, 0.0, 0.1], atol=1e-12)


def test_grasp_spline_from_the_tip_follows_each_start_point():
    """The spline of a from_tip grasp depends on where the grasp began: one per start."""
    seg = GraspSegment(0.0, 1.0, [[0.5, 0.1, 0.4], [0.5, 0.2, 0.5]], interpolation="spline",
                       from_tip=True)
    starts = (np.array([0.5, 0.0, 0.4]), np.array([0.45, -0.05, 0.35]))
    for p_start in starts + starts:                    # alternating: the memo is re-keyed
        fresh = GraspSegment(0.0, 1.0, [[0.5, 0.1, 0.4], [0.5, 0.2, 0.5]],
                             interpolation="spline", from_tip=True)
        for t in (0.2, 0.6):
            for got, want in zip(seg.hand(t, p_start), fresh.hand(t, p_start)):
                np.testing.assert_array_equal(got, want)
    assert not np.allclose(seg.hand(0.2, starts[0])[0], seg.hand(0.2, starts[1])[0])


def test_add_human_force_script_takes_the_old_keyword_p_FT_with_a_warning():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_flowfield.robot.arm import WAM_TIP_FRAME, AddArm
    from drake_flowfield.robot.builders import AddHumanForceScript

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    instance = AddArm(plant)
    plant.Finalize()
    frame = plant.GetFrameByName(WAM_TIP_FRAME, instance)
    push = [PushSegment(0.0, 1.0, [0.0, 1.0, 0.0])]
    with pytest.warns(DeprecationWarning, match="p_FT is deprecated; it is named p_FH"):
        human = AddHumanForceScript(builder, plant, push, frame, p_FT=[0.0, 0.0, 0.01])
    np.testing.assert_allclose(human._p_BH, frame.GetFixedPoseInBodyFrame().multiply(
        [0.0, 0.0, 0.01]))
    with pytest.warns(DeprecationWarning, match="HumanForceScript: the keyword p_FT"):
        HumanForceScript(push, plant, frame, p_FT=[0.0, 0.0, 0.01])
    with pytest.raises(InputError, match="give only p_FH"):
        HumanForceScript(push, plant, frame, p_FH=[0.0, 0.0, 0.0], p_FT=[0.0, 0.0, 0.01])


def test_tip_state_with_nan_state_outputs_nan_instead_of_aborting():
    from drake_flowfield.robot.diagram import MakeArmDiagram
    from drake_flowfield.robot.systems import TipStateSource

    built = MakeArmDiagram(None, with_board=False)
    tip = TipStateSource(built.plant, built.tip_frame)
    ctx = tip.CreateDefaultContext()
    tip.get_input_port(0).FixValue(ctx, np.full(14, np.nan))
    assert np.all(np.isnan(tip.GetOutputPort("p_WT").Eval(ctx)))
    assert np.all(np.isnan(tip.GetOutputPort("v_WT").Eval(ctx)))


def test_a_fixed_hold_position_is_one_constant_desired_input():
    """AddImpedanceController wires one constant (9,) source for a held position; its parts
    are logged, and the arm comes to rest there."""
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    built = MakeArmDiagram(None, p_WT_hold="initial", with_board=False)
    logs = simulate(built, 0.5, v0=np.full(7, 0.2))
    assert np.max(np.abs(logs["tau"])) > 1.0
    assert logs["fault"].max() == 0.0
    held = logs["p_WT_desired"][0]
    np.testing.assert_array_equal(logs["p_WT_desired"], np.tile(held, (len(logs["t"]), 1)))
    assert np.all(logs["v_WT_desired"] == 0.0) and np.all(logs["a_WT_desired"] == 0.0)
    assert np.linalg.norm(logs["p_WT"][-1] - held) < 2e-3
