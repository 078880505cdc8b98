"""The desired motion's smoothing filter (FlowFieldSource ``smoothing_time``, docs/method.md 11).

- the filter has unit gain, no overshoot, and lags a ramp by its delay;
- in a FlowFieldSource it removes the ripple the 10 ms field updates put into
  the presented velocity while a hand moves the tip across a fast-changing
  field (gmm weights far from the data): the RMS of its second difference at
  the 1 ms anchor period drops at least tenfold, while on a constant command
  it presents the field's velocity exactly;
- a fault still holds zero velocity at once; bad parameters are refused by name.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_flowfield import InputError
from drake_flowfield.experiments.letters import letters_field
from drake_flowfield.learning.fields import ConstantField
from drake_flowfield.robot.systems import FlowFieldSource
from drake_flowfield.robot.systems._smoothing import SmoothingFilter

_H, _DT = 1e-3, 0.01
_KEEP = []      # Python systems with events are not freed: keep their simulators


@pytest.mark.parametrize("order", [1, 3, 4])
def test_filter_has_unit_gain_no_overshoot_and_lags_a_ramp_by_its_delay(order):
    f = SmoothingFilter(0.03, order, _H)
    z = f.reset(np.zeros(3), np.zeros(3))
    step = np.array([1.0, -2.0, 0.5])
    out = []
    for _ in range(1500):                      # a step of the velocity and the acceleration
        z = f.step(z, step, np.zeros(3), step)
        out.append(f.output(z, step, step, 0.0))
    out = np.array(out)
    np.testing.assert_allclose(out[-1], np.concatenate([step, step]), rtol=1e-9)
    u = out[:, 0]
    assert np.all(np.diff(u) >= -1e-15) and u.max() <= 1.0 + 1e-12   # monotone, no overshoot
    # A ramp r t (v = r t, its rate r) comes out r (t - delay) once the transient is gone.
    r = np.array([0.2, 0.0, -0.1])
    z = f.reset(np.zeros(3), r)
    for k in range(600):
        z = f.step(z, k * _H * r, r, r)
    np.testing.assert_allclose(f.output(z, 600 * _H * r, r, 0.0)[:3], (600 * _H - 0.03) * r,
                               atol=1e-9)


def _run(source, path, n):
    """Presented velocities (n, 3) at the 1 ms ticks with the tip following ``path(t)``."""
    sim = Simulator(source)
    _KEEP.append(sim)
    ctx = sim.get_mutable_context()
    source.GetInputPort("v_WT").FixValue(ctx, np.zeros(3))
    source.GetInputPort("p_WT").FixValue(ctx, path(0.0))
    sim.Initialize()
    out = []
    for k in range(1, n + 1):
        t = k * _H
        source.GetInputPort("p_WT").FixValue(ctx, path(t - _H))
        sim.AdvanceTo(t)
        out.append(source.GetOutputPort("v_WT_desired").Eval(ctx).copy())
    return np.array(out)


def test_smoothing_removes_the_ripple_of_the_field_updates():
    gmm, _ = letters_field(weighting="gmm")
    start, end = np.array([0.95, -0.1, 0.55]), np.array([0.95, 0.15, 0.35])

    def path(t):                     # a hand's straight 0.2 m/s sweep, away from the letters
        return start + min(t / 1.6, 1.0) * (end - start)

    raw = _run(FlowFieldSource(gmm, _DT, anchor_period=_H, smoothing_time=None), path, 1500)
    smooth = _run(FlowFieldSource(gmm, _DT, anchor_period=_H, smoothing_time=0.03), path, 1500)
    d2 = [np.sqrt(np.mean(np.diff(v[100:], 2, axis=0) ** 2)) for v in (raw, smooth)]
    print(f"\nRMS 2nd difference of v_d: held {d2[0]:.2e}, smoothed {d2[1]:.2e} m/s "
          f"(ratio {d2[0] / d2[1]:.0f}); |v_d| up to {np.linalg.norm(raw, axis=1).max():.2f} m/s")
    assert np.linalg.norm(raw, axis=1).max() > 0.1        # the field does command here
    assert d2[1] * 10.0 <= d2[0]
    # A constant command comes through exactly, from the first update on.
    v = np.array([0.05, -0.02, 0.01])
    const = _run(FlowFieldSource(ConstantField(v), _DT, anchor_period=_H, smoothing_time=0.03),
                 path, 50)
    np.testing.assert_allclose(const, np.tile(v, (50, 1)), atol=1e-15)


def test_a_fault_holds_zero_velocity_at_once_with_smoothing():
    v = np.array([0.05, -0.02, 0.01])
    source = FlowFieldSource(ConstantField(v), _DT, anchor_period=_H, smoothing_time=0.03)
    bad = np.array([np.nan, 0.0, 0.0])
    out = _run(source, lambda t: np.array([0.8, 0.0, 0.4]) if t < 0.0195 else bad, 40)
    np.testing.assert_allclose(out[15], v, atol=1e-15)
    assert source.GetOutputPort("fault").Eval(_KEEP[-1].get_context())[0] == 1.0
    np.testing.assert_array_equal(out[-1], np.zeros(3))    # the update at 30 ms saw NaN


@pytest.mark.parametrize("kwargs, name", [
    (dict(smoothing_time=-0.01), "smoothing_time"),
    (dict(smoothing_time=np.nan), "smoothing_time"),
    (dict(smoothing_time=0.03, smoothing_order=0), "smoothing_order"),
    (dict(smoothing_time=0.03, smoothing_order=2.5), "smoothing_order"),
    (dict(smoothing_time=0.03, presentation="hold"), "smoothing_time"),
])
def test_bad_smoothing_parameters_are_refused_by_name(kwargs, name):
    with pytest.raises(InputError, match=name):
        FlowFieldSource(ConstantField([0.0, 0.0, 0.0]), _DT, **kwargs)
