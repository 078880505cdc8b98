"""The damping released along a drag (FlowFieldSource ``drag``, ImpedanceController
``drag`` input, docs/method.md 11).

- :func:`drag` is 0 while the tip is within 0.8 of the reference leash of the
  reference or does not move away from it, 1 on the full leash with the tip
  moving away at DRAG_SPEED or faster, C1 in between, and points from the
  reference to the tip;
- a source whose tip is moved back against the field (its reference one
  reference leash ahead) outputs a full drag, pointing back from the
  reference; one whose tip is held still, or moves with the field, outputs
  none; nor does one without a reference leash, nor one whose v_WT is not
  connected, nor one after a faulty update;
- the controller's law with the drag is checked against the reference law in
  test_law_kernel.py; here: a drag that is not finite or longer than 1 gives
  the fail-safe, bad combinations and values are refused by name, a
  FlowFieldSource's drag is wired by the builder (and not where the gains do
  not allow it), and a scenario can switch the release off;
- on the WAM, a hand that takes the tip straight off the board at 0.1 m/s
  while the demo's B is drawn, inside the region: with the release it pulls
  with the leashed stiffness (4.5 N) plus the free-space damping's 1.5 N,
  without it with the full damping's 12 N; the 10 N pushes of test_leash.py
  are still undone.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.learning.fields import ConstantField
from drake_flowfield.learning.safety import BoundedField
from drake_flowfield.robot.systems import FlowFieldSource, ImpedanceController
from drake_flowfield.robot.systems.flow_source import DRAG_ONSET, DRAG_SPEED, DRAG_TIME, drag

_H, _DT = 1e-3, 0.01
_KEEP = []      # Python systems with events are not freed: keep their simulators


def test_drag_is_zero_until_the_onset_and_full_on_the_reference_leash():
    r = np.array([0.8, 0.0, 0.5])
    u = np.array([0.0, 0.6, -0.8])
    m = 0.015
    away = 2 * DRAG_SPEED * u                                # the tip moving away
    for d in (0.0, 0.005, DRAG_ONSET * m - 1e-9):
        assert drag(r + d * u, r, m, away) == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(drag(r + m * u, r, m, away), u, atol=1e-15)
    np.testing.assert_allclose(drag(r + 2 * m * u, r, m, away), u, atol=1e-15)
    mid = np.array(drag(r + 0.9 * m * u, r, m, away))      # half-way up: S(0.5) = 0.5
    np.testing.assert_allclose(mid, 0.5 * u, atol=1e-12)
    # Held back, catching up, or moving across: no drag; at half the speed: S(0.5).
    side = np.array([1.0, 0.0, 0.0])
    for v in (np.zeros(3), -away, 0.05 * side, np.full(3, np.nan)):
        assert drag(r + m * u, r, m, v) == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(drag(r + m * u, r, m, 0.5 * DRAG_SPEED * u + 0.05 * side),
                               0.5 * u, atol=1e-12)
    # C1: the magnitude's slope is 0 at both ends of the ramp and continuous inside.
    d = np.linspace(0.7 * m, 1.1 * m, 4001)
    s = np.array([np.linalg.norm(drag(r + x * u, r, m, away)) for x in d])
    slope = np.diff(s) / np.diff(d)
    assert np.all(np.diff(s) >= -1e-15) and np.max(np.abs(np.diff(slope))) < 0.01 * slope.max()
    assert drag(r + m * u, r, 0.0, away) == [0.0, 0.0, 0.0]


def _drags(source, tip, n, v_tip=None):
    """The source's drag output (n, 3) at the 1 ms ticks, the tip at ``tip(t)`` moving at
    ``v_tip`` (None: v_WT not connected)."""
    sim = Simulator(source)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    if v_tip is not None:
        source.GetInputPort("v_WT").FixValue(ctx, v_tip)
    source.GetInputPort("p_WT").FixValue(ctx, tip(0.0))
    sim.Initialize()
    out = []
    for k in range(1, n + 1):
        source.GetInputPort("p_WT").FixValue(ctx, tip(k * _H))
        sim.AdvanceTo(k * _H)
        out.append(source.GetOutputPort("drag").Eval(ctx).copy())
    return np.array(out)


_V = np.array([0.06, -0.08, 0.0])                           # 0.1 m/s
_P = np.array([0.8, 0.0, 0.5])


def _source(field=None, **kwargs):
    return FlowFieldSource(ConstantField(_V) if field is None else field, _DT,
                           anchor_period=_H, **kwargs)


def _back(t):
    """The tip moved back against the field at 0.05 m/s."""
    return _P - 0.5 * _V * t


def test_a_tip_moved_back_drags_its_reference_and_one_held_or_following_does_not():
    # The reference, running on at 0.1 m/s, is 15 mm ahead of the tip after 100 ms: no
    # drag until 12 mm (80 ms), the full drag from 15 mm on, from the reference back to
    # the tip.
    back = _drags(_source(), _back, 300, -0.5 * _V)
    assert np.all(np.linalg.norm(back, axis=1)[:75] == 0.0)
    np.testing.assert_allclose(back[150:], np.tile(-_V / 0.1, (150, 1)), atol=1e-9)
    held = _drags(_source(), lambda t: _P, 300, np.zeros(3))   # held still: the reference
    assert np.abs(held).max() == 0.0                           # is held back, not dragged
    follows = _drags(_source(), lambda t: _P + t * _V, 300, _V)
    assert np.abs(follows).max() == 0.0
    none = _drags(_source(reference_leash=0.003), _back, 300, -0.5 * _V)
    assert np.abs(none).max() == 0.0
    unconnected = _drags(_source(), _back, 300)
    assert np.abs(unconnected).max() == 0.0
    # The drag eases in: by at most 1 / DRAG_TIME per second.
    assert np.abs(np.diff(back, axis=0)).max() <= _H / DRAG_TIME + 1e-12
    # Under a 0.2 m/s bound (below its knee) the same drag; under 0.11 m/s the reference
    # leash shrinks, and the drag is measured against the leash it is on: full as well.
    below = _drags(_source(max_speed=0.2), _back, 300, -0.5 * _V)
    np.testing.assert_allclose(below, back, atol=1e-12)
    above = _drags(_source(max_speed=0.11), _back, 300, -0.5 * _V)
    np.testing.assert_allclose(above[150:], np.tile(-_V / 0.1, (150, 1)), atol=1e-9)


class _Failing(ConstantField):
    """A constant field that raises ArithmeticError (a fault of the moment) from 0.2 s on
    (its ``t`` set by the test)."""

    t = 0.0

    def velocity(self, X):
        if self.t >= 0.2:
            raise ArithmeticError("a field that fails")
        return super().velocity(X)


def test_after_a_faulty_update_the_source_drags_nothing():
    field = _Failing(_V)

    def tip(t):
        field.t = t
        return _back(t)
    out = _drags(_source(field), tip, 400, -0.5 * _V)
    assert np.linalg.norm(out[190]) == pytest.approx(1.0, abs=1e-9)       # dragged
    # The field fails at its update at 0.2 s (seen from out[200], at 0.201 s); the
    # governor, whose step at 0.2 s runs beside that update, sees the fault at its next
    # step and drags nothing from then on, at once.
    assert np.linalg.norm(out[200]) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(out[201:]).max() == 0.0                                # failed: none
    out = _drags(_source(), lambda t: np.full(3, np.nan) if t > 0.25 else _back(t), 400,
                 -0.5 * _V)
    assert np.linalg.norm(out[240]) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(out[250:]).max() == 0.0                                # blind: none


def _controller_context(wam, **kwargs):
    from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE

    plant, instance, tip = wam
    ctrl = ImpedanceController(plant, instance, tip, energy_tank=False, **kwargs)
    ctx = ctrl.CreateDefaultContext()
    q0 = np.asarray(WAM_DRAWING_POSTURE, float)
    ctrl.GetInputPort("estimated_state").FixValue(ctx, np.concatenate([q0, np.full(7, 0.1)]))
    ctrl.GetInputPort("desired_WT").FixValue(ctx, np.full(9, 0.01))
    return ctrl, ctx


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.6, 0.6, 0.6]])
def test_a_bad_drag_gives_the_fail_safe(wam, bad):
    ctrl, ctx = _controller_context(wam)
    ctrl.GetInputPort("drag").FixValue(ctx, [0.0, 0.6, 0.8])
    tau, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    assert not fault and np.all(np.isfinite(tau))
    ctrl.GetInputPort("drag").FixValue(ctx, bad)
    tau, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    assert fault and np.all(np.isfinite(tau))


def test_bad_drag_settings_are_refused_by_name(wam):
    plant, instance, tip = wam
    for kwargs in (dict(drag_damping=0.0), dict(drag_damping=np.nan), dict(drag_damping=-1.0)):
        with pytest.raises(InputError, match="drag_damping"):
            ImpedanceController(plant, instance, tip, **kwargs)
    ctrl = ImpedanceController(plant, instance, tip, drag_damping=20.0)
    assert ctrl.drag_damping == 20.0
    assert ImpedanceController(plant, instance, tip).drag_damping == ctrl.free_space.damping
    # Gains the drag cannot release: the drag input is not read.
    for kwargs in (dict(damping_ratio=0.9), dict(D_trans=(100.0, 120.0, 120.0))):
        assert ImpedanceController(plant, instance, tip, **kwargs).drag_damping is None


def test_a_drag_is_not_read_where_the_gains_cannot_release_it(wam):
    ctrl, ctx = _controller_context(wam, D_trans=(100.0, 120.0, 120.0))
    tau, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    ctrl.GetInputPort("drag").FixValue(ctx, [0.0, 0.6, 0.8])
    np.testing.assert_array_equal(ctrl.CalcGeneralizedForces(ctx, np.eye(3))[0], tau)
    ctrl, ctx = _controller_context(wam)
    tau, fault = ctrl.CalcGeneralizedForces(ctx, np.eye(3))
    ctrl.GetInputPort("drag").FixValue(ctx, [0.0, 0.6, 0.8])
    assert np.abs(ctrl.CalcGeneralizedForces(ctx, np.eye(3))[0] - tau).max() > 1e-3


def _connected(built, name):
    """Whether the controller's input ``name`` is connected in ``built``'s diagram."""
    ctrl = built.systems["controller"]
    return ctrl.GetInputPort(name).HasValue(ctrl.GetMyContextFromRoot(
        built.diagram.CreateDefaultContext()))


def test_the_builder_wires_the_drag_where_the_gains_allow_it_and_a_scenario_can_refuse_it():
    from drake_flowfield.experiments.config import GainsConfig, ScenarioConfig
    from drake_flowfield.experiments.runs import controller_options
    from drake_flowfield.robot.diagram import MakeArmDiagram

    field = ConstantField(np.zeros(3))
    assert _connected(MakeArmDiagram(field), "drag")
    assert not _connected(MakeArmDiagram(field, controller=dict(damping_ratio=0.9)), "drag")
    off = controller_options(ScenarioConfig(gains=GainsConfig(drag_release=False)))
    assert off["release_drag"] is False
    assert "release_drag" not in controller_options(ScenarioConfig())
    assert not _connected(MakeArmDiagram(field, controller=off), "drag")


def _pull(skill_file, drag_release, t0=3.0, t_pull=0.3, speed=0.1, max_speed=0.0):
    """The demo's B (its skill file, under ``max_speed`` [m/s] if > 0) drawn on the WAM
    from its start; from t0 a firm hand
    (5000 N/m, 150 N s/m) takes the tip straight off the board at ``speed`` for ``t_pull``
    (at constant speed after a 50 ms ramp). Returns, over the pull's last third, the hand's
    mean force [N] and the least activation."""
    from drake_flowfield.learning.flowfield import FlowField
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import GraspSegment

    field = FlowField.load(skill_file)
    start = np.mean([np.asarray(p)[0] for p in field.demonstration_paths_[0]], axis=0)
    if max_speed > 0:
        field = BoundedField(field, max_speed=max_speed)
    options = dict(release_drag=drag_release)
    p0 = np.asarray(simulate(MakeArmDiagram(field, q0=WamPenIK(start), controller=options,
                                            max_speed=max_speed),
                             t0)["p_WT"])[-1]
    ramp = 0.05
    times = t0 + np.concatenate([[ramp], np.linspace(2 * ramp, t_pull, 12)])
    off = np.array([-1.0, 0.0, 0.0])                        # off the board, to the writer
    waypoints = p0 + speed * (times - t0 - 0.5 * ramp)[:, None] * off
    pull = GraspSegment(t0, t0 + t_pull, waypoints, times=times, K_h=5000.0, D_h=150.0,
                        interpolation="spline", from_tip=True)
    built = MakeArmDiagram(field, q0=WamPenIK(start), segments=[pull], log_period=1e-3,
                           controller=options, max_speed=max_speed)
    r = simulate(built, t0 + t_pull)
    t = np.asarray(r["t"]).reshape(-1)
    late = slice(np.searchsorted(t, t0 + 2 * t_pull / 3),
                 np.searchsorted(t, t0 + t_pull - 0.005))
    force = np.linalg.norm(np.asarray(r["f_human"])[late], axis=1).mean()
    return force, float(np.asarray(r["activation"])[late].min())


@pytest.mark.parametrize("weighting, max_speed", [("independent", 0.0), ("gated", 0.0),
                                                  ("gated", 0.25)])
def test_a_hand_that_drags_the_tip_inside_a_region_meets_the_free_space_damping(
        demo_out, weighting, max_speed):
    """Also under the scenarios' default speed bound."""
    on, act_on = _pull(demo_out / f"skill_B_{weighting}.json", True, max_speed=max_speed)
    off, act_off = _pull(demo_out / f"skill_B_{weighting}.json", False, max_speed=max_speed)
    print(f"\n{weighting}, max_speed {max_speed}: B pulled off the board at 0.1 m/s "
          f"(activation >= {min(act_on, act_off):.2f}): {on:.1f} N with the release, "
          f"{off:.1f} N without")
    assert min(act_on, act_off) >= 0.99
    # K l + d v (the leashed pull, 4.5 N, and the damping at 0.1 m/s): 6.0 N with the free
    # space's 15 N s/m, 16.5 N with the 120 N s/m; the rest is the hand's own dynamics.
    # Under the bound the leash is shorter (by 1 - |v_d| / max_speed), so is K l.
    assert on <= 4.5 + 15.0 * 0.1 + 2.0
    assert off >= (0.0 if max_speed else 4.5) + 120.0 * 0.1 - 1.5
