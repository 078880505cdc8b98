"""Physical interaction with the WAM where no skill is active, and what the controller receives.

docs/method.md, section 11. On the pooled A + B letters field
(:func:`~drake_flowfield.experiments.letters.letters_field`, the paper's fit),
a 1 ms plant and controller, logged every 1 ms:

- outside every region a 10 N push moves the tip at >= 250 mm/s 0.3 s after
  it starts; after it the tip coasts at most 10 cm and is at rest (< 1 mm/s)
  within 1 s (the free-space damping and friction);
- a hand (500 N/m, 30 N s/m) grasps the tip mid-letter and takes it about
  30 cm away in 2 s (min jerk): the joint torques do not alternate step to
  step (lag-1 correlation of the torque increments > 0 for every joint and
  scheme) and, for every scheme under the 0.25 m/s speed bound, the RMS of
  the second difference of every joint torque is <= 0.05 N m; the energy
  tank's invariant holds; unbounded, the gmm field runs away (> 1 m/s) and
  drives the pen into the board: the tank's invariant and the torque limits
  still hold;
- the commanded tip speed, and the speed at which the desired position
  leaves its anchor, are at most ``max_speed`` everywhere (a property test).

The demo's own numbers (hand force, energy, release) are checked in
test_experiments.py.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.experiments.letters import letter_paths, letters_field
from drake_flowfield.experiments.runs import away_point, path_point
from drake_flowfield.learning.activation import activation, check_activation, full_sum
from drake_flowfield.learning.fields import CircleField
from drake_flowfield.learning.safety import BoundedField
from drake_flowfield.robot.arm import WamPenIK
from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
from drake_flowfield.robot.systems import (
    EnergyTank,
    FlowFieldSource,
    FreeSpace,
    GraspSegment,
    ImpedanceController,
    PushSegment,
)

HAND = (500.0, 30.0)          # the demo's hand [N/m], [N s/m]
_H, _DT, _VMAX = 1e-3, 0.01, 0.25


@pytest.fixture(scope="module")
def letters():
    """(paths of A, paths of B), the hand paths on the board [m]."""
    return tuple(letter_paths(n, 5, 0.16, lift_height=0.03, min_down=0.0)[0] for n in "AB")


def _tank_margin(logs, initial):
    """min over the run of ``initial + returned - injected`` [J] (>= 0: the invariant)."""
    E = np.asarray(logs["energy"])
    return float(np.min(initial + E[:, 2] - E[:, 0]))


# ------------------------------------------------------------------ free space
def test_activation_is_a_documented_smooth_function_of_the_weights():
    assert activation(np.zeros(4)) == 0.0
    assert activation(np.array([0.7, 0.5])) == 1.0          # sum >= full
    assert activation(np.array([0.25, 0.25])) == pytest.approx(0.5)
    assert activation(np.array([0.1]), "linear") == pytest.approx(0.1)
    assert activation(np.zeros(3), "constant") == 1.0
    assert activation(np.zeros(0)) == 1.0                   # a field without weights
    # Independent weights sum to well below 1 inside the region: full from 0.25 on.
    assert full_sum(letters_field(weighting="independent")[0]) == 0.25
    assert full_sum(BoundedField(letters_field(weighting="independent")[0])) == 0.25
    assert full_sum(letters_field(weighting="gated")[0]) == 1.0
    assert full_sum(CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1)) == 1.0
    assert activation(np.array([0.125]), full=0.25) == pytest.approx(0.5)
    # C2 at both ends: the first and second differences vanish there.
    e = 1e-4
    for s0 in (0.0, 1.0):
        a = [activation(np.array([max(s0 + k * e, 0.0)])) for k in (-1, 0, 1)]
        assert abs(a[2] - a[0]) < 1e-10 and abs(a[2] - 2 * a[1] + a[0]) < 1e-10


def test_the_compiled_activation_equals_activation_to_the_last_bit():
    """The sampler's kernel sums the weights in numpy's pairwise order and applies the same
    formula: its activation is activation()'s exactly (a plain loop sum is not)."""
    from drake_flowfield.learning.activation import ACTIVATIONS, activation_of_sum, weights_sum
    numba = pytest.importorskip("numba")
    compiled = numba.njit(lambda w: weights_sum(w))
    rng = np.random.default_rng(3)
    loop_differs = 0
    for n in list(range(0, 300)) * 3:
        w = rng.random(n) ** 3 * 10.0 ** rng.integers(-6, 1)
        assert weights_sum(w) == float(np.sum(w))
        assert compiled(w) == float(np.sum(w))
        loop_differs += sum(w.tolist()) != float(np.sum(w))
        for code, kind in enumerate(ACTIVATIONS):
            for full in (1.0, 0.25):
                if n:
                    assert activation_of_sum(weights_sum(w), code, full) == \
                        activation(w, kind, full)
    assert loop_differs > 100           # the order matters: the test can fail


def test_free_space_push_is_light_and_the_tip_comes_to_rest(letters):
    field, _ = letters_field(weighting="independent")
    p0 = away_point({"A": letters[0], "B": letters[1]}, 0.25)
    t0, t1 = 0.2, 0.7
    push = PushSegment(t0, t1, [-10.0, 0.0, 0.0])           # away from the board
    built = MakeArmDiagram(field, q0=WamPenIK(p0), segments=[push], log_period=1e-3,
                           max_speed=0.0)
    r = simulate(built, t1 + 1.3)
    t = np.asarray(r["t"]).reshape(-1)
    speed = np.linalg.norm(r["v_WT"], axis=1)
    i1 = np.searchsorted(t, t1)
    v03 = speed[np.searchsorted(t, t0 + 0.3)]
    coast = np.linalg.norm(r["p_WT"][i1:] - r["p_WT"][i1], axis=1).max()
    moving = np.flatnonzero(speed[i1:] >= 1e-3)
    rest = t[i1 + moving[-1] + 1] - t1 if len(moving) else 0.0
    print(f"\nfree-space push 10 N: {v03 * 1e3:.0f} mm/s at 0.3 s (limit >= 250), coasts "
          f"{coast * 1e3:.1f} mm (limit 100), < 1 mm/s {rest:.2f} s after (limit 1); weights "
          f"sum <= {np.asarray(r['weights']).sum(axis=1).max():.1e}")
    assert np.asarray(r["weights"]).sum(axis=1).max() < 1e-3
    assert np.asarray(r["activation"]).max() < 1e-6
    assert v03 >= 0.25
    assert coast <= 0.10
    assert rest <= 1.0 and speed[-1] < 1e-3
    assert _tank_margin(r, built.systems["controller"].energy_tank.initial) >= 0.0


# ------------------------------------------------------------------ the hand's pull
def _hand_pull(letters, field):
    """The hand grasps the tip mid-A and takes it 25 cm away in 2 s: (built, logs, the
    grasp's samples after its first and before its last 50 ms)."""
    p_mid = path_point(letters[0], 0.5)
    away = away_point({"A": letters[0], "B": letters[1]}, 0.25)
    grasp = GraspSegment(0.2, 2.5, np.array([away]), times=[2.2], K_h=HAND[0], D_h=HAND[1],
                         from_tip=True)
    built = MakeArmDiagram(field, q0=WamPenIK(p_mid), segments=[grasp], log_period=1e-3,
                           max_speed=0.0)       # (the field's own bound, if any)
    r = simulate(built, 2.5)
    t = np.asarray(r["t"]).reshape(-1)
    return built, r, slice(np.searchsorted(t, 0.25), np.searchsorted(t, 2.45))


def _second_difference_rms(tau):
    """RMS over time of the second difference of each joint torque (nv,) [N m]."""
    return np.sqrt(np.mean(np.diff(tau, 2, axis=0) ** 2, axis=0))


@pytest.mark.parametrize("weighting", ["independent", "gated", "gmm"])
def test_a_hand_moving_the_arm_meets_no_torque_chatter(letters, weighting):
    """The cause of the former alternation (docs/method.md, section 11): the explicit
    damping held for 1 ms along the wrist's light directions (h D / lambda > 1 once the
    free-space friction acts) and the desired position re-anchored only every 10 ms.
    Every scheme under the package's speed bound (the gmm field, unbounded, commands
    1.3 m/s far from the data and drives the wrist into its joint limit: see
    test_unbounded_gmm_runs_away_within_the_tank_and_the_torque_limits)."""
    field, _ = letters_field(weighting=weighting)
    built, r, grasp = _hand_pull(letters, BoundedField(field, max_speed=_VMAX))
    tau = np.asarray(r["tau"])[grasp]
    d2 = _second_difference_rms(tau)
    inc = np.diff(tau, axis=0)
    lag1 = np.array([np.corrcoef(inc[:-1, j], inc[1:, j])[0, 1] for j in range(6)])
    force = np.linalg.norm(r["f_human"][grasp], axis=1).mean()
    moved = np.linalg.norm(r["p_WT"][grasp.stop] - r["p_WT"][grasp.start])
    margin = _tank_margin(r, built.systems["controller"].energy_tank.initial)
    print(f"\n{weighting}: hand moved the tip {moved * 1e3:.0f} mm, mean force {force:.1f} N; "
          f"RMS 2nd difference of tau {np.round(d2, 4)} N m (max {d2.max():.4f}); lag-1 "
          f"correlation of the increments {np.round(lag1, 2)}; tank margin {margin:.3f} J")
    assert moved > 0.2
    assert np.all(lag1 > 0.0)             # no step-to-step alternation, for every scheme
    assert margin >= 0.0
    assert d2.max() <= 0.05


def test_unbounded_gmm_runs_away_within_the_tank_and_the_torque_limits(letters):
    built, r, grasp = _hand_pull(letters, letters_field(weighting="gmm")[0])
    controller = built.systems["controller"]
    tau = np.asarray(r["tau"])
    d2 = _second_difference_rms(tau[grasp])
    speed = np.linalg.norm(r["v_WT_desired"], axis=1).max()
    print(f"\nunbounded gmm: commanded up to {speed:.2f} m/s; RMS 2nd difference of tau "
          f"{np.round(d2, 3)} N m; peak |tau| {np.round(np.abs(tau).max(axis=0), 1)} N m")
    assert speed > 1.0
    assert _tank_margin(r, controller.energy_tank.initial) >= 0.0
    assert np.all(np.abs(tau) <= controller.effort_limits + 1e-9)


# ------------------------------------------------------------------ speed bound


def _bounded_sources():
    gmm, _ = letters_field(weighting="gmm")
    raw = CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.8, gain=30.0)
    out = []
    for source in (FlowFieldSource(BoundedField(gmm, max_speed=_VMAX), _DT, anchor_period=_H),
                   FlowFieldSource(raw, _DT, anchor_period=_H, max_speed=_VMAX)):
        sim = Simulator(source)
        out.append((source, sim))
    return out


_SOURCES = []


def _sources():
    if not _SOURCES:          # built once: Python systems with events are not freed
        _SOURCES.extend(_bounded_sources())
    return _SOURCES


_point = st.tuples(*(st.floats(-2.0, 2.0) for _ in range(3)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p1=_point, p2=_point, which=st.integers(0, 1), n_switch=st.integers(0, 25),
       n_end=st.integers(1, 25), frac=st.floats(0.05, 0.95))
def test_commanded_speed_is_bounded_everywhere(p1, p2, which, n_switch, n_end, frac):
    """Wherever the tip is and jumps to (the blend of two field updates), at any time:
    |v_d| <= max_speed and |p_d(t) - p_d(t_a)| <= max_speed (t - t_a) since its anchor."""
    source, sim = _sources()[which]
    ctx = sim.get_mutable_context()
    ctx.SetTime(0.0)
    source.GetInputPort("v_WT").FixValue(ctx, np.zeros(3))
    source.GetInputPort("p_WT").FixValue(ctx, np.asarray(p1))
    sim.Initialize()
    sim.AdvanceTo((n_switch + frac) * _H)
    source.GetInputPort("p_WT").FixValue(ctx, np.asarray(p2))
    t_a = (n_switch + n_end) * _H
    sim.AdvanceTo(t_a + frac * _H)        # the anchor tick at t_a is done
    ctx.SetTime(t_a)
    anchor = source.GetOutputPort("p_WT_desired").Eval(ctx).copy()
    for tau in np.linspace(0.0, _H, 6):
        ctx.SetTime(t_a + tau)
        v = source.GetOutputPort("v_WT_desired").Eval(ctx)
        p = source.GetOutputPort("p_WT_desired").Eval(ctx)
        assert np.linalg.norm(v) <= _VMAX + 1e-9
        assert np.linalg.norm(p - anchor) <= _VMAX * tau + 1e-12
        d = source.GetOutputPort("desired_WT").Eval(ctx)
        assert math.sqrt(d[3] ** 2 + d[4] ** 2 + d[5] ** 2) <= _VMAX + 1e-9


# ------------------------------------------------------------------ validation
def test_bad_interaction_parameters_are_refused_by_name(wam):
    plant, instance, tip = wam
    for kwargs, name in (({"free_space": {"damping": -1.0}}, "free_space.damping"),
                         ({"free_space": {"friction": -0.5}}, "free_space.friction"),
                         ({"free_space": {"friction_speed": 0.0}}, "free_space.friction_speed"),
                         ({"free_space": {"dampng": 5.0}}, "dampng"),
                         ({"energy_tank": {"capacity": 0.0}}, "energy_tank.capacity"),
                         ({"energy_tank": {"capacity": -2.0}}, "energy_tank.capacity"),
                         ({"energy_tank": {"capacity": 1.0, "initial": 2.0}},
                          "energy_tank.initial"),
                         ({"energy_tank": {"level_band": 1.5}}, "energy_tank.level_band")):
        with pytest.raises(InputError, match=name.replace(".", r"\.")):
            ImpedanceController(plant, instance, tip, **kwargs)
    with pytest.raises(InputError, match="activation"):
        check_activation("sigmoid", 1.0)
    with pytest.raises(InputError, match="activation"):
        FlowFieldSource(CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1), 0.01,
                        activation="sigmoid")
    with pytest.raises(InputError, match="activation_full"):
        check_activation("smoothstep", 0.0)
    assert FreeSpace().damping == 15.0 and 5.0 <= FreeSpace().damping <= 25.0
    assert EnergyTank().capacity == 2.0 and EnergyTank().enabled
