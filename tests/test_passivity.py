"""The energy tank (Kronander and Billard, RA-L 2016; docs/method.md, section 11).

Asserted: the gate lets through a share in [0, 1] that never overdraws the
tank (a property test of the kernel); the sampled damping is at most D and
never overshoots; in closed loop the controller's booked injected energy
equals the rectangle rule of ``(tau + tau_g) . v`` over the 1 ms logs, and
never exceeds the initial level plus what the dissipation returned; a tank
too small for a fast circle keeps the tip slower than the field asks while
the default tank lets a long circle run finish, as fast as with no tank.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.multibody.plant import MultibodyPlant

from drake_flowfield.learning.fields import CircleField
from drake_flowfield.robot import _law_kernel
from drake_flowfield.robot.arm import (
    R_WT_PEN_FORWARD,
    WAM_BOARD,
    WAM_DRAWING_POSTURE,
    AddArm,
    SolveTipIK,
)
from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

H = 1e-3


@settings(max_examples=200, deadline=None)
@given(level=st.floats(0.0, 5.0), drive=st.floats(-1e4, 1e4), diss=st.floats(0.0, 1e3),
       band=st.floats(0.0, 2.0))
def test_the_gate_never_overdraws_the_tank(level, drive, diss, band):
    beta = _law_kernel.call("tank_gate", level, drive, diss, H, band)
    assert 0.0 <= beta <= 1.0
    assert level + H * (diss - beta * drive) >= -1e-12 * max(1.0, abs(H * drive))
    if drive <= 0.0 and level + H * diss >= band and level + H * diss > 0.0:
        assert beta == 1.0          # a drive that takes energy out, a tank above its band
    if level + H * diss > band + 2.0 * H * abs(drive) + 1e-9:
        assert beta == 1.0          # a tank with more than the period can spend: all of it


def test_the_sampled_damping_is_at_most_d_and_does_not_overshoot(wam):
    plant, instance, tip = wam
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, instance, WAM_DRAWING_POSTURE)
    from pydrake.multibody.tree import JacobianWrtVariable

    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tip, np.zeros(3),
                                          plant.world_frame(), plant.world_frame())
    Linv = J @ np.linalg.solve(plant.CalcMassMatrix(ctx), J.T)
    D = np.diag([2.5, 2.5, 0.25, 215.0, 215.0, 215.0])   # free-space friction at rest
    explicit = np.linalg.eigvals(np.eye(6) - H * Linv @ D)
    Dh = _law_kernel.call("sampled_damping", D, Linv, H)
    sampled = np.linalg.eigvals(np.eye(6) - H * Linv @ Dh)
    print(f"\none held period of damping scales the task-velocity modes by "
          f"{np.round(np.sort(explicit.real), 3)} (explicit D) and "
          f"{np.round(np.sort(sampled.real), 3)} (sampled D)")
    assert explicit.real.min() < -0.5            # the explicit damping flips a mode's sign
    assert sampled.real.min() > 0.0 and sampled.real.max() <= 1.0 + 1e-12
    assert np.all(np.linalg.eigvalsh(D - Dh) >= -1e-9)
    assert np.all(np.linalg.eigvalsh(Dh) >= -1e-9)


def _circle_run(speed, duration, tank):
    center = np.array([WAM_BOARD.drawing_x, 0.0, WAM_BOARD.center[2]])
    field = CircleField(center, [1.0, 0.0, 0.0], 0.10, speed, gain=5.0)
    probe = MakeArmDiagram(None, with_board=False)
    q0 = SolveTipIK(probe.plant, probe.plant.CreateDefaultContext(), probe.tip_frame,
                    center + [0.0, 0.10, 0.0], R_WT_PEN_FORWARD, q_guess=WAM_DRAWING_POSTURE)
    built = MakeArmDiagram(field, q0=q0, log_period=H, controller={"energy_tank": tank},
                           max_speed=0.0)
    return built, simulate(built, duration)


def _net_power(r):
    """``(tau + tau_g(q)) . v`` [W] at each 1 ms sample (Drake's sign of tau_g)."""
    plant = MultibodyPlant(H)
    AddArm(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    out = np.empty(len(r["q"]))
    for i, (q, v, tau) in enumerate(zip(r["q"], r["v"], r["tau"])):
        plant.SetPositions(ctx, q)
        out[i] = (tau + plant.CalcGravityGeneralizedForces(ctx)) @ v
    return out


def test_a_small_tank_bounds_what_the_field_injects():
    capacity = 0.05
    built, r = _circle_run(0.5, 1.5, {"capacity": capacity})
    E = np.asarray(r["energy"])
    injected, level, returned = E[:, 0], E[:, 1], E[:, 2]
    margin = capacity + returned - injected
    true = np.cumsum(_net_power(r)) * H        # the rectangle rule of the logged power
    speed = np.linalg.norm(r["v_WT"], axis=1)
    print(f"\ntank of {capacity} J, circle at 0.5 m/s: peak tip speed {speed.max():.3f} m/s; "
          f"injected {injected[-1]:.4f} J, returned {returned[-1]:.4f} J, invariant margin "
          f">= {margin.min():.2e} J; booked vs logged power |diff| <= "
          f"{np.abs(true - injected).max():.1e} J; lowest level {level.min():.2e} J")
    assert margin.min() >= -1e-12
    assert level.min() >= -1e-12
    assert np.abs(true - injected).max() < 1e-2
    assert speed.max() < 0.4                   # starved: slower than the 0.5 m/s asked


def test_the_default_tank_does_not_starve_a_long_run():
    _, on = _circle_run(0.15, 6.0, True)
    built, off = _circle_run(0.15, 6.0, False)
    arc = {k: np.sum(np.linalg.norm(np.diff(r["p_WT"], axis=0), axis=1))
           for k, r in (("on", on), ("off", off))}
    E = np.asarray(on["energy"])
    initial = built.systems["controller"].energy_tank.initial
    print(f"\ncircle 6 s at 0.15 m/s: arc {arc['on']:.3f} m with the tank, {arc['off']:.3f} m "
          f"without; tank level >= {E[:, 1].min():.3f} J; invariant margin >= "
          f"{np.min(initial + E[:, 2] - E[:, 0]):.3f} J")
    assert arc["on"] == pytest.approx(arc["off"], rel=0.01)
    assert E[:, 1].min() > 0.5
    assert np.min(initial + E[:, 2] - E[:, 0]) >= 0.0
