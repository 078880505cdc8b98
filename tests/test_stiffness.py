"""Stiffness and damping from the covariances of the active components (an option).

Asserted: every stiffness is symmetric positive definite with eigenvalues in
the documented bounds, stiffest along the direction in which the
demonstrations vary least; the constant gains where no component is active;
the controller applies the stiffness it is given and refuses a bad one; and
the WAM draws letter A with it, stiffer normal to the board.
"""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from drake_flowfield import FlowField
from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
from drake_flowfield.learning.stiffness import CovarianceGains, component_stiffness
from drake_flowfield.robot.systems import FlowFieldSource, ImpedanceController

_KEEP = []


def test_component_stiffness_is_stiff_where_the_data_agree():
    R = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    cov = np.stack([R @ np.diag([1e-4, 1e-6, 1e-5]) @ R.T, np.diag([4e-4, 4e-4, 4e-4])])
    K = component_stiffness(cov, 500.0, 3000.0)
    lam, U = np.linalg.eigh(K[0])
    print(f"\nstiffness eigenvalues {np.round(lam)} N/m")
    np.testing.assert_allclose(lam, [500.0, 500.0, 3000.0])      # 3000 * 1e-6 / 1e-5 = 300 -> 500
    assert abs(U[:, 2] @ R[:, 1]) == pytest.approx(1.0)          # stiff along the least variance
    np.testing.assert_allclose(K[1], 3000.0 * np.eye(3), atol=1e-9)   # isotropic: k_max
    for bad, match in [(dict(k_min=0.0), "k_min"), (dict(k_min=4000.0), "k_min"),
                       (dict(k_max=np.nan), "k_max")]:
        kw = {"k_min": 500.0, "k_max": 3000.0, **bad}
        with pytest.raises(ValueError, match=match):
            component_stiffness(cov, **kw)
    with pytest.raises(ValueError, match="positive definite"):
        component_stiffness(np.zeros((1, 3, 3)), 500.0, 3000.0)


@pytest.fixture(scope="module")
def field():
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 300)
    X = np.column_stack([0.8 + 1e-3 * rng.normal(size=300), 0.1 * t, 0.4 + 0.05 * np.sin(6 * t)])
    Xdot = np.column_stack([np.zeros(300), 0.1 * np.ones(300), 0.3 * np.cos(6 * t)])
    return FlowField(4, "gated", min_std=0.001).fit(X, Xdot)


def test_blended_gains_are_spd_and_constant_far_away(field):
    g = CovarianceGains(field, k_min=500.0, k_max=3000.0)
    rng = np.random.default_rng(2)
    points = np.vstack([field.means_ + 0.01 * rng.normal(size=field.means_.shape),
                        rng.uniform([0.7, -0.1, 0.3], [0.9, 0.2, 0.5], size=(200, 3))])
    lo, hi = np.inf, -np.inf
    for x in points:
        K, D = g.gains(field.weights(x))
        lam = np.linalg.eigvalsh(K)
        lo, hi = min(lo, lam.min()), max(hi, lam.max())
        np.testing.assert_allclose(K, K.T, atol=1e-9)
        np.testing.assert_allclose(D @ D, (120.0 ** 2 / 1500.0) * K, rtol=1e-9, atol=1e-6)
    print(f"\nstiffness eigenvalues over {len(points)} points: {lo:.0f} .. {hi:.0f} N/m")
    assert 500.0 - 1e-9 <= lo and hi <= 3000.0 + 1e-9
    # Inside the region the board normal (x, where the data vary least) is stiffest.
    K, _ = g.gains(field.weights(field.means_[1]))
    assert K[0, 0] > 2900.0 and K[0, 0] > K[1, 1] and K[0, 0] > K[2, 2]
    # Far from every component: exactly the constant gains.
    K, D = g.gains(field.weights(np.array([5.0, 5.0, 5.0])))
    np.testing.assert_array_equal(K, 1500.0 * np.eye(3))
    np.testing.assert_allclose(D, 120.0 * np.eye(3), rtol=1e-12)
    with pytest.raises(ValueError, match="weights"):
        g.gains(np.full(field.n_components_, np.nan))
    with pytest.raises(ValueError, match="weights: expected shape"):
        g.gains(np.ones(2))


def test_source_outputs_the_gains_of_its_weights(field):
    g = CovarianceGains(field)
    source = FlowFieldSource(field, 0.01, gains=g)
    sim = Simulator(source)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    p = field.means_[2]
    source.GetInputPort("p_WT").FixValue(ctx, p)
    source.GetInputPort("v_WT").FixValue(ctx, np.zeros(3))
    sim.Initialize()
    K = source.GetOutputPort("K_trans").Eval(ctx).reshape(3, 3)
    D = source.GetOutputPort("D_trans").Eval(ctx).reshape(3, 3)
    K_ref, D_ref = g.gains(field.weights(p))
    np.testing.assert_allclose(K, K_ref, rtol=1e-12)
    np.testing.assert_allclose(D, D_ref, rtol=1e-12)
    with pytest.raises(ValueError, match="gains"):
        FlowFieldSource(field, 0.01, gains=object())


def _torque(ctrl, q, p_d, K=None, D=None, v=None, v_d=None, a_d=None):
    sim = Simulator(ctrl)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    inputs = {"estimated_state": np.concatenate([q, np.zeros(7) if v is None else v]),
              "desired_WT": np.concatenate([p_d, np.zeros(3) if v_d is None else v_d,
                                            np.zeros(3) if a_d is None else a_d])}
    if K is not None:
        inputs.update({"K_trans": np.ravel(K), "D_trans": np.ravel(D)})
    for name, value in inputs.items():
        ctrl.GetInputPort(name).FixValue(ctx, value)
    sim.Initialize()
    sim.AdvanceTo(1e-9)
    return ctrl.GetOutputPort("actuation").Eval(ctx).copy(), ctrl.GetOutputPort("fault").Eval(ctx)[0]


def _spd(rng, lo, hi):
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return R @ np.diag(rng.uniform(lo, hi, 3)) @ R.T


@pytest.mark.parametrize("task", ["pose", "position"])
def test_variable_gains_equal_constant_gains_of_the_same_value(wam, task):
    """At moving states, the torque with K, D given on the inputs equals the torque of a
    controller built with those constant K, D; another D gives another torque."""
    plant, instance, frame = wam
    rng = np.random.default_rng(7)
    limits = np.full(7, 1e6)
    for _ in range(4):
        q = np.array(WAM_DRAWING_POSTURE) + 0.1 * rng.normal(size=7)
        v = 0.3 * rng.normal(size=7)
        v_d, a_d = 0.1 * rng.normal(size=3), rng.normal(size=3)
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, q)
        X_WT = frame.CalcPoseInWorld(ctx)
        p_d = X_WT.translation() + 0.01 * rng.normal(size=3)
        K, D = _spd(rng, 300.0, 3000.0), _spd(rng, 30.0, 200.0)
        common = dict(task=task, effort_limits=limits)
        if task == "pose":
            common["R_WT_desired"] = X_WT.rotation()
        var = ImpedanceController(plant, instance, frame, **common)
        const = ImpedanceController(plant, instance, frame, K_trans=K, D_trans=D, **common)
        tau_var, fault = _torque(var, q, p_d, K, D, v, v_d, a_d)
        tau_const, _ = _torque(const, q, p_d, v=v, v_d=v_d, a_d=a_d)
        np.testing.assert_allclose(tau_var, tau_const, rtol=1e-10, atol=1e-9)
        assert fault == 0.0
        tau_other, _ = _torque(var, q, p_d, K, 2.0 * D, v, v_d, a_d)
        assert np.abs(tau_other - tau_var).max() > 1e-3


def test_controller_applies_the_given_stiffness_and_refuses_a_bad_one(wam):
    plant, instance, frame = wam
    q = np.array(WAM_DRAWING_POSTURE)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    X_WT = frame.CalcPoseInWorld(ctx)
    tau_g = plant.CalcGravityGeneralizedForces(ctx)
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                          plant.world_frame(), plant.world_frame())
    ctrl = ImpedanceController(plant, instance, frame, R_WT_desired=X_WT.rotation(),
                               effort_limits=np.full(7, 1e6))
    R = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))[0]
    K = R @ np.diag([500.0, 1500.0, 3000.0]) @ R.T
    delta = np.array([0.003, -0.002, 0.004])
    tau, fault = _torque(ctrl, q, X_WT.translation() - delta, K, 100.0 * np.eye(3))
    F = np.linalg.lstsq(J.T, tau + tau_g, rcond=None)[0]
    print(f"\nforce {np.round(F[3:], 3)} N, expected {np.round(-K @ delta, 3)} N")
    np.testing.assert_allclose(F[3:], -K @ delta, rtol=1e-6, atol=1e-9)
    assert fault == 0.0
    good = 100.0 * np.eye(3)
    bad_ones = [np.full((3, 3), np.nan), np.diag([1500.0, -10.0, 1500.0]),
                np.array([[1500.0, 10.0, 0.0], [0.0, 1500.0, 0.0], [0.0, 0.0, 1500.0]])]
    for K_bad, D_bad in [(b, good) for b in bad_ones] + [(K, b / 15.0) for b in bad_ones]:
        tau, fault = _torque(ctrl, q, X_WT.translation() - delta, K_bad, D_bad)
        np.testing.assert_allclose(tau, -tau_g, atol=1e-12)    # gravity compensation
        assert fault == 1.0
    # With a damping ratio the damping is critical for K: the D_trans input is not read.
    critical = ImpedanceController(plant, instance, frame, R_WT_desired=X_WT.rotation(),
                                   effort_limits=np.full(7, 1e6), damping_ratio=1.0)
    v = np.full(7, 0.1)
    tau_1, fault_1 = _torque(critical, q, X_WT.translation() - delta, K, good, v=v)
    tau_2, _ = _torque(critical, q, X_WT.translation() - delta, K, 3.0 * good, v=v)
    np.testing.assert_array_equal(tau_1, tau_2)
    assert fault_1 == 0.0


def test_wam_draws_with_covariance_gains_stiffer_normal_to_the_board():
    """Drawing A, a 20 N pull off the board for 0.3 s moves the pen less with covariance
    gains (stiff and damped across the board, where the handwritings agree).

    The desired position is re-anchored on the measured tip every torque period (eq. 7 at
    the torque period, docs/method.md, section 11), so a stiffness K acts on one period's
    displacement only (as a damping K h, 1.5-4.5 N s/m here); the covariance gains resist
    the pull through their damping, ``D = (D_0 / sqrt(K_0)) K^1/2``, up to 1.4 times the
    constant one across the board."""
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.experiments.letters import letters_field
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import PushSegment

    f, p_start = letters_field(weighting="gated")
    q0 = WamPenIK(p_start)
    runs = {}
    for name, gains in (("constant", None), ("covariance", dict(k_min=500.0, k_max=3000.0))):
        for push in (False, True):
            segments = [PushSegment(1.0, 1.3, np.array([-20.0, 0.0, 0.0]), ramp=0.02)] \
                if push else []
            built = MakeArmDiagram(f, q0=q0, covariance_gains=gains, log_period=0.01,
                                   segments=segments, max_speed=0.0)
            log = simulate(built, 2.0)
            assert np.all(np.isfinite(log["tau"])) and not np.any(log["fault"])
            assert np.all(np.abs(log["tau"]) <= built.systems["controller"].effort_limits + 1e-9)
            runs[name, push] = log
    deflection, rms = {}, {}
    for name in ("constant", "covariance"):
        free = runs[name, False]
        p, p_d = free["p_WT"], free["p_WT_desired"]
        rms[name] = np.sqrt(np.mean(np.sum((p - p_d) ** 2, axis=1)))
        assert np.ptp(p[:, 1]) + np.ptp(p[:, 2]) > 0.05        # it draws
        deflection[name] = np.abs(runs[name, True]["p_WT"][:, 0] - p[:, 0]).max()
    print(f"\nRMS |p - p_d|: constant {rms['constant'] * 1000:.2f} mm, covariance "
          f"{rms['covariance'] * 1000:.2f} mm; pen pulled off the board by "
          f"{deflection['constant'] * 1000:.1f} mm (constant) and "
          f"{deflection['covariance'] * 1000:.1f} mm (covariance)")
    assert rms["constant"] < 0.005 and rms["covariance"] < 0.005
    # Measured 62.0 mm against 56.5 mm (57 mm against 38 mm while the desired position was
    # re-anchored every 10 ms only, when K acted as a spring for up to a field period).
    assert deflection["covariance"] < 0.95 * deflection["constant"]
