"""The leashed anchor (FlowFieldSource ``leash``, docs/method.md 11).

- :func:`leashed` keeps a point within the leash of the tip, radially, and
  falls back to the tip on a non-finite point;
- a source whose tip is held still lets its reference run on along the field
  until it is exactly one leash ahead, then holds it there; with no leash the
  desired position never leaves the tip by more than one period's motion;
- on the WAM, a 10 N push for 0.2 s while the demo's letter A is drawn: with
  the leash the tip is back within 3 mm of the undisturbed drawing 1 s after
  the push, without it (the paper's anchoring) it is not;
- bad values are refused by name.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.learning.fields import ConstantField
from drake_flowfield.robot.systems import FlowFieldSource
from drake_flowfield.robot.systems.flow_source import LEASH, leashed

_H, _DT = 1e-3, 0.01
_KEEP = []      # Python systems with events are not freed: keep their simulators


def test_leashed_keeps_the_point_within_the_leash_radially():
    p = np.array([0.1, -0.2, 0.3])
    near = p + np.array([0.0, 0.0012, -0.0016])            # 2 mm away: kept
    np.testing.assert_array_equal(leashed(p, near, 0.003), near)
    edge = p + np.array([0.001, 0.002, -0.002])            # 3 mm away: on the leash
    np.testing.assert_allclose(leashed(p, edge, 0.003), edge, atol=1e-15)
    far = p + np.array([0.0, 0.03, 0.04])                  # 50 mm away: pulled in to 3 mm
    out = leashed(p, far, 0.003)
    assert abs(np.linalg.norm(out - p) - 0.003) < 1e-15
    np.testing.assert_allclose((out - p) / 0.003, np.array([0.0, 0.6, 0.8]), atol=1e-12)
    np.testing.assert_array_equal(leashed(p, far, 0.0), p)
    np.testing.assert_array_equal(leashed(p, np.array([np.nan, 0.0, 0.0]), 0.003), p)


def _desired_with_the_tip_held(source, p, n):
    """Desired positions (n, 3) at the 1 ms ticks with the tip held at ``p``."""
    sim = Simulator(source)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    source.GetInputPort("v_WT").FixValue(ctx, np.zeros(3))
    source.GetInputPort("p_WT").FixValue(ctx, p)
    sim.Initialize()
    out = []
    for k in range(1, n + 1):
        sim.AdvanceTo(k * _H)
        out.append(source.GetOutputPort("p_WT_desired").Eval(ctx).copy())
    return np.array(out)


def test_the_reference_runs_one_leash_ahead_of_a_held_tip():
    v = np.array([0.06, -0.08, 0.0])                        # 0.1 m/s
    p = np.array([0.8, 0.0, 0.5])
    free = _desired_with_the_tip_held(
        FlowFieldSource(ConstantField(v), _DT, anchor_period=_H, leash=LEASH), p, 200)
    gap = np.linalg.norm(free - p, axis=1)
    # 0.1 m/s reaches the 3 mm leash after 30 ms; the anchor then stays on it (the
    # position presented between anchors runs at most one period, 0.1 mm, beyond).
    assert abs(gap[19] - 0.002) < 1e-9
    assert np.all(gap[40:] >= LEASH - 1e-12) and np.all(gap[40:] <= LEASH + 0.1e-3 + 1e-12)
    np.testing.assert_allclose((free[-1] - p) / gap[-1], v / 0.1, atol=1e-9)
    paper = _desired_with_the_tip_held(
        FlowFieldSource(ConstantField(v), _DT, anchor_period=_H, leash=0), p, 200)
    assert np.linalg.norm(paper - p, axis=1).max() <= 0.1 * _H + 1e-12


def _gaps(source, v, n, v_tip, blind=(), failing=None):
    """|p_d - tip| [m] at the 1 ms ticks while the field is the constant v and the tip moves
    at v_tip; a NaN measurement at the ticks in ``blind``; ``failing(k)`` True: the field
    raises ArithmeticError at tick k."""
    sim = Simulator(source)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    p0 = np.array([0.8, 0.0, 0.5])
    source.GetInputPort("v_WT").FixValue(ctx, v_tip)
    source.GetInputPort("p_WT").FixValue(ctx, p0)
    sim.Initialize()
    out = []
    for k in range(1, n + 1):
        tip = p0 + (k - 1) * _H * v_tip
        source.GetInputPort("p_WT").FixValue(ctx, np.full(3, np.nan) if k - 1 in blind else tip)
        if failing is not None:
            source._field.failing = failing(k - 1)
        sim.AdvanceTo(k * _H)
        out.append(np.linalg.norm(source.GetOutputPort("p_WT_desired").Eval(ctx) - tip))
    return np.array(out)


class _SometimesFailing(ConstantField):
    failing = False

    def velocity(self, X):
        if self.failing:
            raise ArithmeticError("a field that fails")
        return super().velocity(X)


def test_after_a_fault_the_reference_restarts_on_the_tip():
    """A blind update (NaN) must not leave the reference with a stale lag, and a failing
    field must not hold it a leash away at full gains: a fault anchors on the tip, and the
    reference then starts again from there (lagging only by the smooth return of the
    command from zero, half a field period of velocity)."""
    v = np.array([0.2, 0.0, 0.0])
    clean = _gaps(FlowFieldSource(ConstantField(v), _DT, anchor_period=_H), v, 300, v)
    blind = _gaps(FlowFieldSource(ConstantField(v), _DT, anchor_period=_H), v, 300, v,
                  blind=(100,))
    assert clean[20:].max() <= 0.2 * _H + 1e-12
    assert blind[150:].max() <= 0.2 * (_H + 0.55 * _DT)       # 1.3 mm; a stale anchor: 3 mm
    # The tip lags the field (half its speed): the reference runs one leash ahead, until the
    # field fails; the fault anchors on the tip itself (then the tip moves on, 0.1 mm a tick).
    src = FlowFieldSource(_SometimesFailing(v), _DT, anchor_period=_H)
    failed = _gaps(src, v, 300, 0.5 * v, failing=lambda k: 100 <= k < 110)
    assert failed[60:100].min() >= LEASH - 1e-12
    assert failed[100:110].max() <= 0.1 * _H + 1e-12


@pytest.mark.parametrize("bad", [-0.001, np.nan, np.inf, "3 mm"])
def test_bad_leash_is_refused_by_name(bad):
    with pytest.raises(InputError, match="leash"):
        FlowFieldSource(ConstantField(np.zeros(3)), _DT, leash=bad)


def _push_recovery(skill_file, leash, t0=4.5):
    """Distance [m] of the tip from its undisturbed drawing 1 s after a 10 N, 0.2 s push
    along the board, across A's stroke, at ``t0`` [s] from A's start (and the distance at the
    push's end)."""
    from drake_flowfield import FlowField
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import PushSegment

    field = FlowField.load(skill_file)
    q0 = WamPenIK(np.asarray(field.start_points_[0], dtype=float))

    def run(segments, duration):
        logs = simulate(MakeArmDiagram(field, q0=q0, segments=segments, log_period=0.01,
                                       source=dict(leash=leash)), duration)
        return np.asarray(logs["t"]).reshape(-1), np.asarray(logs["p_WT"])

    t, ref = run([], t0 + 3.0)          # the undisturbed drawing, on beyond the pushed run
    k = int(np.searchsorted(t, t0))
    along = np.cross(ref[k + 1] - ref[k - 1], [-1.0, 0.0, 0.0])   # in the board, across the stroke
    force = 10.0 * along / np.linalg.norm(along)
    t, p = run([PushSegment(t0, t0 + 0.2, force)], t0 + 1.25)

    window = ref[int(np.searchsorted(t, t0 - 0.5)):]      # the stretch drawn from then on

    def off(time):
        return float(np.min(np.linalg.norm(window - p[int(np.searchsorted(t, time))], axis=1)))

    return off(t0 + 1.2), off(t0 + 0.2)


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_a_push_inside_the_region_is_undone_with_the_leash(demo_out, weighting):
    after, at_end = _push_recovery(demo_out / f"skill_A_{weighting}.json", LEASH)
    print(f"\n{weighting}, leash {LEASH * 1e3:g} mm: {at_end * 1e3:.1f} mm off at the push's end, "
          f"{after * 1e3:.2f} mm 1 s after")
    assert at_end > 0.004                     # the push did move the tip
    assert after <= 0.003                     # the skills issue's recovery: within 3 mm


def test_without_the_leash_independent_weights_lose_the_pushed_letter(demo_out):
    """The paper's anchoring: the push carries the tip where the independent weights fade
    (their sum about 0.01), and 1 s later it is still centimetres off the drawing."""
    after, at_end = _push_recovery(demo_out / "skill_A_independent.json", 0.0)
    print(f"\nindependent, no leash: {at_end * 1e3:.1f} mm off at the push's end, "
          f"{after * 1e3:.2f} mm 1 s after")
    assert at_end > 0.015 and after > 0.010


def test_a_scenario_passes_its_leash_to_the_source_and_refuses_a_negative_one():
    from drake_flowfield.experiments.config import GainsConfig, ScenarioConfig
    from drake_flowfield.experiments.runs import source_options

    assert GainsConfig().leash == LEASH == FlowFieldSource.__init__.__kwdefaults__["leash"]
    assert source_options(ScenarioConfig(gains=GainsConfig(leash=0.0)))["leash"] == 0.0
    with pytest.raises(InputError, match="gains.leash"):
        ScenarioConfig(gains=GainsConfig(leash=-0.001)).validate()
