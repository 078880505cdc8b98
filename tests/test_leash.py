"""The leashed anchor and reference (FlowFieldSource ``leash``, ``reference_leash``,
docs/method.md 11).

- :func:`leashed` keeps a point within the leash of the tip, radially, and
  falls back to the tip on a non-finite point;
- a source whose tip is held still lets its reference run on along the field
  until it is one reference leash ahead, then holds it there, while the
  desired position stays one leash ahead towards it; at a region's edge
  (activation below 1) the reference leash shrinks to the leash over the
  reference memory (1 s) while the tip is held off, so the reference comes
  back to one leash ahead; with the reference
  leash at the leash both are the same point; with no leash the desired
  position never leaves the tip by more than one period's motion; under a
  speed bound both leashes are whole up to 0.8 of it; above, the leash
  shrinks at most at 1 / LEASH_TIME and the reference leash to the leash
  over the reference memory;
- on the WAM, a 10 N push for 0.2 s while the demo's letter A is drawn: with
  the leash the tip is back within 3 mm of the undisturbed drawing 1 s after
  the push, without it (the paper's anchoring) it is not; one along the board
  at the top of B's upper bowl moves the tip 13 mm: with the reference leash
  the tip is back on the path (within 1 mm) 1 s later, with the reference
  dragged along (``reference_leash=leash``) it is 11-12 mm off;
- bad values are refused by name.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.learning.fields import ConstantField
from drake_flowfield.robot.systems import FlowFieldSource
from drake_flowfield.robot.systems.flow_source import (LEASH, LEASH_KNEE, LEASH_TIME,
                                                        REFERENCE_LEASH, REFERENCE_MEMORY,
                                                        leashed)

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


def _desired_with_the_tip_held(source, p, n, reference=None):
    """Desired positions (n, 3) at the 1 ms ticks with the tip held at ``p`` (and the
    references, appended to the list ``reference``)."""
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
        if reference is not None:
            reference.append(source.reference(ctx))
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


class _HalfActive(ConstantField):
    """A constant field whose one weight is 0.5: activation 0.5, as at a region's edge."""

    n_components_ = 1

    def weights(self, x):
        return np.array([0.5])


_V = np.array([0.06, -0.08, 0.0])                           # 0.1 m/s
_P = np.array([0.8, 0.0, 0.5])


def _held(field, n):
    """A default source on ``field`` with the tip held at _P for n ticks: the references
    (n, 3), the desired positions (n, 3) and their distances from the tip (n,) each."""
    refs = []
    desired = _desired_with_the_tip_held(FlowFieldSource(field, _DT, anchor_period=_H), _P,
                                         n, refs)
    refs = np.array(refs)
    return refs, desired, np.linalg.norm(refs - _P, axis=1), np.linalg.norm(desired - _P, axis=1)


def test_a_held_tip_keeps_the_reference_one_reference_leash_ahead_inside_a_region():
    v, p = _V, _P
    refs, desired, r, d = _held(ConstantField(v), 400)
    # Fully active: the reference runs on at 0.1 m/s until it is 15 mm ahead (150 ms),
    # then stays there; the desired position stops 3 mm ahead after 30 ms.
    assert abs(r[99] - 0.010) < 1e-9
    assert np.all(r[170:] >= REFERENCE_LEASH - 1e-12)
    assert np.all(r[170:] <= REFERENCE_LEASH + 0.1e-3 + 1e-12)
    assert np.all(d[40:] >= LEASH - 1e-12) and np.all(d[40:] <= LEASH + 0.1e-3 + 1e-12)
    for q in (desired[-1], refs[-1]):                       # both straight ahead along v
        np.testing.assert_allclose((q - p) / np.linalg.norm(q - p), v / 0.1, atol=1e-9)
    # reference_leash at the leash (or below): the reference is the desired position.
    refs = []
    same = _desired_with_the_tip_held(FlowFieldSource(ConstantField(v), _DT, anchor_period=_H,
                                                      reference_leash=LEASH), p, 200, refs)
    np.testing.assert_array_equal(np.array(refs), same)
    assert np.linalg.norm(same - p, axis=1).max() <= LEASH + 0.1e-3 + 1e-12


def test_under_a_speed_bound_the_leashes_shrink_only_above_the_knee():
    """The 0.1 m/s field with the tip held: under a 0.2 m/s bound (0.5 of it, below
    LEASH_KNEE) both leashes are whole; under 0.11 m/s (0.91 of it) the leash's factor
    falls to 1 - 0.109 / 0.2 = 0.45 at most 1 / LEASH_TIME per second, and the reference
    leash shrinks to the leash over the reference memory (12 mm/s)."""
    for max_speed, factor, reach in ((0.2, 1.0, REFERENCE_LEASH),
                                     (0.11, 1.0 - (0.1 / 0.11 - LEASH_KNEE) / 0.2, LEASH)):
        refs = []
        desired = _desired_with_the_tip_held(
            FlowFieldSource(ConstantField(_V), _DT, anchor_period=_H, max_speed=max_speed), _P,
            1300, refs)
        d = np.linalg.norm(desired - _P, axis=1)
        r = np.linalg.norm(np.array(refs) - _P, axis=1)
        assert np.all(r[1200:] >= reach - 1e-12)
        assert np.all(r[1200:] <= reach + 0.1e-3 + 1e-12)
        assert np.all(d[300:] >= factor * LEASH - 1e-12)
        assert np.all(d[300:] <= factor * LEASH + 0.1e-3 + 1e-12)
        # The factor swings by at most 1 / LEASH_TIME per second: the leash by 15 um/ms;
        # the reference leash by at most 12 um/ms.
        assert np.diff(d[40:]).min() >= -LEASH * _H / LEASH_TIME - 1e-12
        assert np.diff(r[200:]).min() >= -(REFERENCE_LEASH - LEASH) * _H / REFERENCE_MEMORY \
            - 1e-12


class _AlmostFull(ConstantField):
    """A constant field whose one weight is 1 - 3e-5: activation 1 - 2.7e-13, as normalised
    weights that sum to 1 within rounding give (a few units in the last place below 1)."""

    n_components_ = 1

    def weights(self, x):
        return np.array([1.0 - 3e-5])


def test_an_activation_one_within_rounding_is_fully_active():
    from drake_flowfield.learning.activation import activation
    from drake_flowfield.robot._command_kernel import FULLY_ACTIVE

    assert FULLY_ACTIVE <= activation(_AlmostFull(_V).weights(_P)) < 1.0
    _, _, r, _ = _held(_AlmostFull(_V), 1200)
    # As inside a region (the test above), not as at its edge (below: back to 3 mm in 1 s).
    assert np.all(r[170:] >= REFERENCE_LEASH - 1e-12)
    assert np.all(r[170:] <= REFERENCE_LEASH + 0.1e-3 + 1e-12)


def test_at_a_regions_edge_a_held_tip_has_the_reference_back_within_the_reference_memory():
    """Half active (a hand guiding the tip in, or holding it at the edge): once the
    reference is more than the leash off the tip (30 ms), its leash shrinks from 15 mm at
    12 mm/s (to the leash in REFERENCE_MEMORY = 1 s). The reference, running on at
    0.1 m/s, meets the shrinking leash at 13.7 mm after 137 ms and is then dragged back
    with it, to one leash after 1.03 s."""
    _, _, r, d = _held(_HalfActive(_V), 1200)
    rate = (REFERENCE_LEASH - LEASH) / REFERENCE_MEMORY
    t_meet = (REFERENCE_LEASH + rate * LEASH / 0.1) / (0.1 + rate)
    assert abs(r.max() - 0.1 * t_meet) < 0.2e-3
    assert np.all(r[1040:] <= LEASH + 0.1e-3 + 1e-12) and np.all(r[1040:] >= LEASH - 1e-12)
    assert np.all(d[40:] >= LEASH - 1e-12) and np.all(d[40:] <= LEASH + 0.1e-3 + 1e-12)


def _gaps(source, v, n, v_tip, blind=(), failing=None, field=None):
    """|p_d - tip| [m] at the 1 ms ticks while the field is the constant v and the tip moves
    at v_tip; a NaN measurement at the ticks in ``blind``; ``failing(k)`` True: the source's
    ``field`` (a _SometimesFailing) raises ArithmeticError at tick k."""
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
            field.failing = failing(k - 1)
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
    field = _SometimesFailing(v)
    src = FlowFieldSource(field, _DT, anchor_period=_H)
    failed = _gaps(src, v, 300, 0.5 * v, failing=lambda k: 100 <= k < 110, field=field)
    assert failed[60:100].min() >= LEASH - 1e-12
    assert failed[100:110].max() <= 0.1 * _H + 1e-12


@pytest.mark.parametrize("name", ["leash", "reference_leash", "reference_memory"])
@pytest.mark.parametrize("bad", [-0.001, np.nan, np.inf, "3 mm"])
def test_bad_leash_is_refused_by_name(name, bad):
    with pytest.raises(InputError, match=name):
        FlowFieldSource(ConstantField(np.zeros(3)), _DT, **{name: bad})


def _push_recovery(skill_file, leash, t0=4.5, force=None, reference_leash=REFERENCE_LEASH):
    """Distance [m] of the tip from its undisturbed drawing 1 s after a 10 N, 0.2 s push
    (``force`` [N], default along the board, across the stroke) at ``t0`` [s] from the
    skill's start (and the distance at the push's end)."""
    from drake_flowfield import FlowField
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import PushSegment

    field = FlowField.load(skill_file)
    q0 = WamPenIK(np.asarray(field.start_points_[0], dtype=float))

    def run(segments, duration):
        logs = simulate(MakeArmDiagram(field, q0=q0, segments=segments, log_period=0.01,
                                       max_speed=0.0,
                                       source=dict(leash=leash,
                                                   reference_leash=reference_leash)),
                        duration)
        return np.asarray(logs["t"]).reshape(-1), np.asarray(logs["p_WT"])

    t, ref = run([], t0 + 3.0)          # the undisturbed drawing, on beyond the pushed run
    if force is None:
        k = int(np.searchsorted(t, t0))
        along = np.cross(ref[k + 1] - ref[k - 1], [-1.0, 0.0, 0.0])   # in the board, across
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


#: 10 N along the board, mostly up, at the top of B's upper bowl 1.98 s after its start
#: (a push of the robustness campaign that the 3 mm leash alone did not undo).
_B_PUSH = (1.98, [1.73, 1.09, 9.79])


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_the_reference_leash_undoes_a_push_that_moves_the_tip_beyond_the_leash(demo_out,
                                                                             weighting):
    after, at_end = _push_recovery(demo_out / f"skill_B_{weighting}.json", LEASH, *_B_PUSH)
    dragged, _ = _push_recovery(demo_out / f"skill_B_{weighting}.json", LEASH, *_B_PUSH,
                                reference_leash=LEASH)
    print(f"\n{weighting}, B: {at_end * 1e3:.1f} mm off at the push's end; 1 s after "
          f"{after * 1e3:.2f} mm, {dragged * 1e3:.2f} mm with the reference dragged along")
    assert at_end > 0.010
    assert after <= 0.001                     # 0.00 mm (the skills issue asks 3 mm)
    assert dragged > 0.008                    # 12.3 and 10.9 mm: the field alone is slow


def test_without_the_leash_independent_weights_lose_the_pushed_letter(demo_out):
    """The paper's anchoring: the push carries the tip where the independent weights fade
    (their sum about 0.01), and 1 s later it is still centimetres off the drawing."""
    after, at_end = _push_recovery(demo_out / "skill_A_independent.json", 0.0)
    print(f"\nindependent, no leash: {at_end * 1e3:.1f} mm off at the push's end, "
          f"{after * 1e3:.2f} mm 1 s after")
    assert at_end > 0.015 and after > 0.010


def test_a_scenario_passes_its_leashes_to_the_source_and_refuses_negative_ones():
    from drake_flowfield.experiments.config import GainsConfig, ScenarioConfig
    from drake_flowfield.experiments.runs import source_options

    defaults = FlowFieldSource.__init__.__kwdefaults__
    assert GainsConfig().leash == LEASH == defaults["leash"]
    assert GainsConfig().reference_leash == REFERENCE_LEASH == defaults["reference_leash"]
    assert GainsConfig().reference_memory == REFERENCE_MEMORY == defaults["reference_memory"]
    options = source_options(ScenarioConfig(gains=GainsConfig(leash=0.0, reference_leash=0.02)))
    assert options["leash"] == 0.0 and options["reference_leash"] == 0.02
    for name in ("leash", "reference_leash"):
        with pytest.raises(InputError, match=f"gains.{name}"):
            ScenarioConfig(gains=GainsConfig(**{name: -0.001})).validate()


def test_the_leash_knee_is_the_bounds_knee():
    """One speed bound: a source on a BoundedField takes its speed and its knee for the clip
    and the leash; on any other field the knee is the bound's default."""
    from drake_flowfield.learning.safety import DEFAULT_KNEE, BoundedField

    base = ConstantField(np.array([0.1, 0.0, 0.0]))
    bounded = BoundedField(base, max_speed=0.2, knee=0.6)
    params = FlowFieldSource(bounded, _DT).params
    assert (params.max_speed, params.leash.speed_knee) == (0.2, 0.6)
    params = FlowFieldSource(base, _DT, max_speed=0.2).params
    assert (params.max_speed, params.leash.speed_knee) == (0.2, DEFAULT_KNEE)
