"""The desired motion's laws between field updates, written once (docs/method.md, section 11).

What :class:`~drake_flowfield.robot.systems.ReferenceGovernor` does at every
anchor time and :class:`~drake_flowfield.robot.systems.FieldSampler` needs at
every field update: the presentation of the sampled motion (the held
velocity advancing with the held acceleration, blended into it from what was
presented before), the speed clip, eq. (7) from the position anchor, the
leash of the anchor and the reference leash with its memory and its speed
knee, and the drag of the reference by the tip. Plain Python over floats and float
arrays that numba compiles (:mod:`drake_flowfield._numba`); :func:`call` runs the compiled
version, or the same functions' ``py_func`` where numba is off or fails. No Drake import.

The arrays, all float64 and 1-D (the systems' state groups and the
sampler's ports, in this order):

- ``motion`` (9): the field's anchor ``p`` [m], the sampled velocity ``v_k``
  [m/s] and acceleration ``a_k`` [m/s^2] at the last field update;
- ``before`` (6): the velocity and acceleration presented just before the
  last update (the new motion is blended in from them);
- ``activation_pair`` (2): the activations of the update before the last and of the last;
- ``clock`` (5): the last update's time ``t_k`` [s], 1 once updated, 1 if it was a
  first one (anchored on the tip), the fault flag before it, 1 if the new motion is
  blended in from ``before`` (not after a first or a faulty update);
- ``fault`` (1): 1 while the last update was faulty;
- ``reference`` (3): the reference's anchor [m]; ``anchor`` (4): the
  position anchor [m] and its time [s]; ``leashes`` (2): the reference leash
  now [m] and the leash's factor under the speed bound [-]; ``drag`` (3) [-].

``params`` is :meth:`~drake_flowfield.robot.command_params.CommandParams.vector`.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import register_warmup
from drake_flowfield.learning.activation import activation_of_sum, weights_sum
from drake_flowfield.robot._law_kernel import _smoothstep
from drake_flowfield.robot.command_params import CommandParams, DragParams, LeashParams

__all__ = ["CommandParams", "DragParams", "LeashParams", "SAMPLE", "call",
           "command_at", "command_on_sample", "desired_at", "drag", "governor_step",
           "governor_step_on_sample", "leash_step", "leashed", "norm3", "presented",
           "sampler_commit", "sampler_reference"]

#: The sampler's arrays the governor reads, stacked in its ``sample`` input: name, size.
SAMPLE = (("motion", 9), ("before", 6), ("activation_pair", 2), ("clock", 5), ("fault", 1))
# Where each but the first starts, and the end (compile-time constants of the kernels).
_BEFORE, _ACTIVATION, _CLOCK, _FAULT, _END = (int(a) for a in np.cumsum([n for _, n in SAMPLE]))
#: A reference is fully active from here: normalised weights sum to 1 only within rounding.
FULLY_ACTIVE = 1.0 - 1e-12


# ------------------------------------------------------------------ laws
@_jit
def _two_prod(a, b):
    """a b as the exact sum of two floats (Dekker's product, no fused multiply-add)."""
    p = a * b
    t = 134217729.0 * a                     # 2^27 + 1: splits a into two 26-bit halves
    ah = t - (t - a)
    al = a - ah
    t = 134217729.0 * b
    bh = t - (t - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@_jit
def _two_sum(a, b):
    """a + b as the exact sum of two floats (Knuth's sum)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@_jit
def norm3(x, y, z):
    """``sqrt(x^2 + y^2 + z^2)`` correctly rounded in nearly all cases, as Python's
    ``math.hypot`` and ``math.dist`` (the squares summed in double-double, then one
    correction of the square root), so a threshold on it decides as they do."""
    x, y, z = abs(x), abs(y), abs(z)
    m = max(x, max(y, z))
    if not (m > 1e-150 and m < 1e150):      # zero, tiny, huge, inf or NaN: plainly
        return math.sqrt(x * x + y * y + z * z) if m == m else m
    p1, e1 = _two_prod(x, x)
    p2, e2 = _two_prod(y, y)
    p3, e3 = _two_prod(z, z)
    s, e = _two_sum(p1, p2)
    s, f = _two_sum(s, p3)
    s, e = _two_sum(s, e + f + e1 + e2 + e3)
    h = math.sqrt(s)
    hh, he = _two_prod(h, h)
    return h + (((s - hh) - he) + e) / (2.0 * h)


@_jit
def _clip_factor(max_speed, vx, vy, vz):
    """The factor that scales (vx, vy, vz) [m/s] down to ``max_speed`` [m/s] (<= 0: none)."""
    if max_speed > 0.0:
        r = math.sqrt(vx * vx + vy * vy + vz * vz)
        if r > max_speed:
            return max_speed / r
    return 1.0


@_jit
def presented(motion, before, clock, t, period, max_speed, out):
    """The velocity and acceleration presented at time t [s], into ``out[0:6]``.

    ``v_d = v_k + tau a_k + b dv`` and ``a_d = a_k + b da`` with ``tau = t -
    t_k`` clipped to [0, dt], ``b = 1 - S(tau / dt)``, S the C2 smoothstep,
    and ``[dv, da]`` what was presented before the update less ``[v_k,
    a_k]`` (zero without a blend): at the update what was presented until
    then, at the period's end the held ``v_k + dt a_k`` and ``a_k``,
    continuous with no kink. The velocity is then clipped to the bound.
    """
    tau = min(max(t - clock[0], 0.0), period)
    u = tau / period
    # 1 - S(u), the smoothstep's polynomial unbounded: just below u = 1 it rounds above 1
    # by a unit in the last place, and the golden logs (tests/test_golden.py) were recorded
    # so; bounding it changes a gated drag run beyond their tolerance.
    b = 1.0 - u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    d = np.zeros(6)
    if clock[4] != 0.0:
        for i in range(6):
            d[i] = before[i] - motion[3 + i]
    vx = motion[3] + tau * motion[6] + b * d[0]
    vy = motion[4] + tau * motion[7] + b * d[1]
    vz = motion[5] + tau * motion[8] + b * d[2]
    k = _clip_factor(max_speed, vx, vy, vz)
    if k != 1.0:
        vx, vy, vz = k * vx, k * vy, k * vz
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = motion[6] + b * d[3]
    out[4] = motion[7] + b * d[4]
    out[5] = motion[8] + b * d[5]


@_jit
def desired_at(anchor, motion, before, clock, t, params, out):
    """Eq. (7) from the position anchor at time t [s], into ``out[0:3]`` [m].

    ``p_d = p_a + tau w`` with ``w = v_a + tau a_a / 2`` (the mean velocity
    since the anchor time ``t_a``, clipped to the bound), ``[v_a, a_a]`` the
    motion presented at ``t_a`` (:func:`presented`: the sampled motion does
    not change between the anchor time and the next field update), ``tau =
    t - t_a`` clipped to [0, h].
    """
    max_speed = params[2]
    va = np.empty(6)
    presented(motion, before, clock, anchor[3], params[0], max_speed, va)
    tau = min(max(t - anchor[3], 0.0), params[1])
    t2 = 0.5 * tau
    wx = va[0] + t2 * va[3]
    wy = va[1] + t2 * va[4]
    wz = va[2] + t2 * va[5]
    k = _clip_factor(max_speed, wx, wy, wz)
    if k != 1.0:
        wx, wy, wz = k * wx, k * wy, k * wz
    out[0] = anchor[0] + tau * wx
    out[1] = anchor[1] + tau * wy
    out[2] = anchor[2] + tau * wz


@_jit
def command_at(anchor, reference, motion, before, activation, clock, fault, t, params, out):
    """The command at time t [s]: ``out`` = [p_d (3), v_d (3), a_d (3), activation, p_r (3)]
    (the reference ``p_r`` [m]: its anchor moved on as the desired position).

    A faulty field update at or after the anchor time holds the command where
    the field anchored it (the measured tip), with zero motion, until the
    next anchor time re-anchors on the tip.
    """
    held = fault[0] != 0.0 and clock[0] >= anchor[3]
    if held:
        for i in range(3):
            out[i] = motion[i]
    else:
        desired_at(anchor, motion, before, clock, t, params, out)
    va = np.empty(6)
    presented(motion, before, clock, t, params[0], params[2], va)
    for i in range(6):
        out[3 + i] = va[i]
    out[9] = _activation_now(activation, clock, t, params[0])
    r = np.empty(3)
    _reference_now(reference, anchor, out, params[11] != 0.0 and not held, r)
    for i in range(3):
        out[10 + i] = r[i]


@_jit
def _activation_now(activation, clock, t, period):
    """The activation at time t [s], interpolated over the field period from the last two."""
    tau = min(max(t - clock[0], 0.0), period)
    return activation[0] + (tau / period) * (activation[1] - activation[0])


@_jit
def _split(sample):
    """The views ``motion, before, activation, clock, fault`` of a stacked :data:`SAMPLE`."""
    return (sample[0:_BEFORE], sample[_BEFORE:_ACTIVATION], sample[_ACTIVATION:_CLOCK],
            sample[_CLOCK:_FAULT], sample[_FAULT:_END])


@_jit
def leashed(px, py, pz, qx, qy, qz, leash, out):
    """The point q [m] moved to within ``leash`` [m] of p, into ``out[0:3]``.

    q itself if it is within the leash, else the point at that distance from
    p towards q; p if q is not finite.
    """
    dx, dy, dz = qx - px, qy - py, qz - pz
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not math.isfinite(n):
        out[0], out[1], out[2] = px, py, pz
        return
    s = 1.0 if n <= leash else leash / n
    out[0], out[1], out[2] = px + s * dx, py + s * dy, pz + s * dz


@_jit
def _reference_now(reference, anchor, p_d, separate, out):
    """The reference now: its anchor moved on by what the desired position moved on from
    its own (the desired position itself where the reference is not kept apart)."""
    if separate:
        out[0] = reference[0] + p_d[0] - anchor[0]
        out[1] = reference[1] + p_d[1] - anchor[1]
        out[2] = reference[2] + p_d[2] - anchor[2]
    else:
        out[0], out[1], out[2] = p_d[0], p_d[1], p_d[2]


@_jit
def _on_tip(p, ref_leash, shrink, out):
    """``out`` = [p (3), p (3), ref_leash, shrink]: the reference and the anchor on the tip."""
    for i in range(3):
        out[i] = out[3 + i] = p[i]
    out[6], out[7] = ref_leash, shrink


@_jit
def leash_step(p, p_d, v_d, reference, anchor, ref_leash, shrink, active, faulty, params, out):
    """The leashes at an anchor time: ``out`` = [reference (3), anchor (3), reference leash,
    leash factor] for the measured tip p (finite) and the desired position and velocity
    ``p_d``, ``v_d`` presented now.

    While the last update was a fault (``faulty``) both points are the tip
    and the leashes are kept. Under a speed bound (``max_speed``) the leash's factor
    follows ``1 - (|v_d| / max_speed - knee) / (1 - knee)`` (clipped to [0, 1]) at a
    rate of at most ``h / knee_time``. The reference leash shrinks towards
    the leash at ``(reference_leash - leash) h / reference_memory`` per step
    while the tip is more than a leash off a reference that is not fully
    active (``active`` False), or the presented speed is above the knee, and
    grows back at that rate otherwise.
    """
    h, max_speed, leash, ref_leash_max = params[1], params[2], params[3], params[4]
    if faulty:
        _on_tip(p, ref_leash, shrink, out)
        return
    target = 1.0
    if max_speed > 0.0:
        knee = params[6]
        speed = norm3(v_d[0], v_d[1], v_d[2])
        excess = speed / max_speed - knee
        target = min(1.0, max(0.0, 1.0 - excess / (1.0 - knee)))
        step = h / params[7]
        shrink = min(shrink + step, max(shrink - step, target))
    tmp = np.empty(3)
    if params[11] == 0.0:
        leashed(p[0], p[1], p[2], p_d[0], p_d[1], p_d[2], leash * shrink, tmp)
        for i in range(3):
            out[i] = tmp[i]
            out[3 + i] = tmp[i]
        out[6], out[7] = ref_leash, shrink
        return
    _reference_now(reference, anchor, p_d, True, tmp)
    off = (norm3(tmp[0] - p[0], tmp[1] - p[1], tmp[2] - p[2]) > leash and not active) or \
        target < 1.0
    rate = (ref_leash_max - leash) * h / params[5]
    ref_leash = max(leash, ref_leash - rate) if off else min(ref_leash_max, ref_leash + rate)
    r = np.empty(3)
    leashed(p[0], p[1], p[2], tmp[0], tmp[1], tmp[2], ref_leash, r)
    leashed(p[0], p[1], p[2], r[0], r[1], r[2], leash * shrink, tmp)
    for i in range(3):
        out[i] = r[i]
        out[3 + i] = tmp[i]
    out[6], out[7] = ref_leash, shrink


@_jit
def drag(p, reference, reference_leash, v, onset, speed, out):
    """How hard the tip drags the reference: ``s u`` into ``out[0:3]`` [-], ``|s u| = s``.

    ``u`` is the unit vector from the reference to the tip p [m] and ``s =
    S((d / r - onset) / (1 - onset)) S(v . u / speed)``, S the C2
    smoothstep, for the tip at distance d from the reference on its leash r
    [m], moving at v [m/s]: 0 while the tip is within ``onset`` of the
    reference leash or does not move away from the reference, 1 where it
    moves away at ``speed`` or faster on the full leash. Zero for ``r <=
    0``, the tip on the reference, or a velocity that is not finite.
    """
    dx, dy, dz = p[0] - reference[0], p[1] - reference[1], p[2] - reference[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    out[0], out[1], out[2] = 0.0, 0.0, 0.0
    if not reference_leash > 0.0 or not d > 0.0:
        return
    away = (v[0] * dx + v[1] * dy + v[2] * dz) / d
    if not math.isfinite(away):
        return
    k = _smoothstep((d / reference_leash - onset) / (1.0 - onset)) * \
        _smoothstep(away / speed) / d
    out[0], out[1], out[2] = k * dx, k * dy, k * dz


@_jit
def _drag_step(p, reference, reference_leash, v, previous, params, out):
    """:func:`drag`, moved from ``previous`` (3,) by at most ``h / drag time``."""
    drag(p, reference, reference_leash, v, params[8], params[9], out)
    dx, dy, dz = out[0] - previous[0], out[1] - previous[1], out[2] - previous[2]
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    step = params[1] / params[10]
    if n > step:
        s = step / n
        out[0] = previous[0] + dx * s
        out[1] = previous[1] + dy * s
        out[2] = previous[2] + dz * s


@_jit
def governor_step(p, p_ok, v, v_connected, t, initializing, tick, motion, before, activation,
                  clock, fault, reference, anchor, leashes, drag_, params):
    """One anchor time of the reference governor, written in place.

    Reads the sampler's arrays as they were before this instant and the
    measured tip ``p``, ``v`` [m], [m/s]; updates ``reference``, ``anchor``
    ([p_a (3), t_a]), ``leashes`` and ``drag_`` (their old values on entry).
    ``tick``: the field is sampled at this instant too. The leashes put the
    reference within the reference leash of the tip and the anchor within
    the leash towards it (:func:`leash_step`); where this instant's field
    update is the first one both are the tip; without a finite tip the
    desired position runs on along its own motion (at a field update: where
    the field was last evaluated).
    """
    h, leash = params[1], params[3]
    first = tick and (clock[1] == 0.0 or not clock[0] < t)
    faulty = fault[0] != 0.0
    p_d = np.empty(3)
    desired_at(anchor, motion, before, clock, t, params, p_d)
    if p_ok:
        ref_leash, shrink = leashes[0], leashes[1]
        out = np.empty(8)
        if leash > 0.0:
            va = np.empty(6)
            presented(motion, before, clock, t, params[0], params[2], va)
            leash_step(p, p_d, va, reference, anchor, ref_leash, shrink,
                       activation[1] >= FULLY_ACTIVE, faulty, params, out)
        else:
            _on_tip(p, ref_leash, shrink, out)
        if first:        # the field anchored on the tip (no re-anchoring between updates)
            _on_tip(p, ref_leash, shrink if initializing or h == params[0] else out[7], out)
        for i in range(3):
            reference[i] = out[i]
            anchor[i] = out[3 + i]
        leashes[0], leashes[1] = out[6], out[7]
        if faulty or not v_connected or not (params[4] > leash):
            drag_[0], drag_[1], drag_[2] = 0.0, 0.0, 0.0
        else:
            previous = drag_.copy()
            _drag_step(p, reference, leashes[0], v, previous, params, drag_)
    else:
        if tick:           # a blind update: where the field was last evaluated
            for i in range(3):
                reference[i] = motion[i]
                anchor[i] = motion[i]
        else:              # a blind step: where the desired position would have been
            r = np.empty(3)
            _reference_now(reference, anchor, p_d, params[11] != 0.0, r)
            for i in range(3):
                reference[i] = r[i]
                anchor[i] = p_d[i]
        drag_[0], drag_[1], drag_[2] = 0.0, 0.0, 0.0
    anchor[3] = t


# ------------------------------------------------ the systems' updates
@_jit
def command_on_sample(anchor, reference, sample, t, params, out):
    """:func:`command_at` (``out`` (13,)) with the sampler's arrays read from ``sample``
    (23,) (:data:`SAMPLE`)."""
    motion, before, activation, clock, fault = _split(sample)
    command_at(anchor, reference, motion, before, activation, clock, fault, t, params, out)


@_jit
def governor_step_on_sample(p, v, v_connected, t, initializing, tick, sample, reference,
                            anchor, leashes, drag_, params):
    """:func:`governor_step` with the sampler's arrays read from ``sample`` (23,) and the
    tip ``p`` checked here (finite or not)."""
    motion, before, activation, clock, fault = _split(sample)
    governor_step(p, _finite(p), v, v_connected, t, initializing, tick, motion, before, activation,
                  clock, fault, reference, anchor, leashes, drag_, params)


@_jit
def sampler_reference(p, governor, motion, before, activation, clock, fault, t, params,
                      before_out, x_out):
    """Where the sampler evaluates the field at time t [s]: into ``x_out`` (3,) [m];
    ``before_out`` (6,) the motion presented just before the update (:func:`presented`).

    The tip p [m] at a first update (or without a leash), else the reference the
    governor's leashes put within reach of the tip (:func:`leash_step` on the governor's
    ``[reference (3), anchor (4), leashes (2)]`` before this instant). Returns whether
    the update is a first one.
    """
    first = clock[1] == 0.0 or not clock[0] < t
    presented(motion, before, clock, t, params[0], params[2], before_out)
    if params[3] > 0.0 and not first:
        anchor = governor[3:7]
        p_d = np.empty(3)
        desired_at(anchor, motion, before, clock, t, params, p_d)
        out = np.empty(8)
        leash_step(p, p_d, before_out, governor[0:3], anchor, governor[7], governor[8],
                   activation[1] >= FULLY_ACTIVE, fault[0] != 0.0, params, out)
        x_out[:] = out[:3]
    else:
        x_out[:] = p
    return first


@_jit
def _finite(a):
    """Every entry of ``a`` (n,) is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@_jit
def sampler_commit(x, p, p_ok, v_k, a_k, weights, evaluated, first, kind, full, t,
                   before_new, motion, before, activation, clock, fault, weights_out):
    """Write one field update into the sampler's arrays (their old values on entry).

    Good if the field was ``evaluated`` at ``x`` [m] and gave finite ``v_k``, ``a_k``,
    ``weights``: the activation is then ``activation_of_sum`` of their sum (function
    ``kind``, full at ``full``; 1 without weights). Else the update holds zero motion at
    the tip ``p`` (if ``p_ok``, else at the last anchor), zero weights and the
    activation 1 (the full gains while blind). Returns whether it was good.
    """
    good = evaluated and _finite(v_k) and _finite(a_k) and _finite(weights)
    new_activation = activation_of_sum(weights_sum(weights), kind, full) \
        if good and weights_out.shape[0] > 0 else 1.0
    old_activation, old_fault = activation[1], fault[0]
    for i in range(3):
        motion[i] = x[i] if good else (p[i] if p_ok else motion[i])
        motion[3 + i] = v_k[i] if good else 0.0
        motion[6 + i] = a_k[i] if good else 0.0
    for i in range(weights_out.shape[0]):
        weights_out[i] = weights[i] if good else 0.0
    activation[0] = new_activation if first else old_activation
    activation[1] = new_activation
    for i in range(6):
        before[i] = before_new[i]
    clock[0], clock[1], clock[2], clock[3] = t, 1.0, 1.0 if first else 0.0, old_fault
    clock[4] = 1.0 if good and not first else 0.0
    fault[0] = 0.0 if good else 1.0
    return good


# ------------------------------------------------------------ dispatch
#: name -> the pure-Python version of this module's function of that name.
PURE_PYTHON = _numba.pure_python_twins(globals(), [n for n in __all__ if n != "call"])

#: Run this module's function ``name`` compiled, or as plain Python where numba cannot
#: (as :func:`drake_flowfield.robot._law_kernel.call`).
call = _numba.module_caller(globals(), PURE_PYTHON)


@register_warmup
def _warmup():
    """Call the kernels once with the argument types their callers pass."""
    z = np.zeros
    params = CommandParams(0.01, 0.001, 0.25).vector()
    governor_step(z(3), True, z(3), True, 0.0, False, True, z(9), z(6), np.ones(2), z(5),
                  z(1), z(3), z(4), np.array([0.015, 1.0]), z(3), params)
    leash_step(z(3), z(3), z(6), z(3), z(4), 0.015, 1.0, True, False, params, z(8))
    presented(z(9), z(6), z(5), 0.0, 0.01, 0.0, z(6))
    desired_at(z(4), z(9), z(6), z(5), 0.0, params, z(3))
    command_at(z(4), z(3), z(9), z(6), np.ones(2), z(5), z(1), 0.0, params, z(13))
    command_on_sample(z(4), z(3), z(_END), 0.0, params, z(13))
    governor_step_on_sample(z(3), z(3), True, 0.0, False, True, z(_END), z(3), z(4),
                            np.array([0.015, 1.0]), z(3), params)
    sampler_reference(z(3), z(9), z(9), z(6), np.ones(2), z(5), z(1), 0.0, params, z(6), z(3))
    sampler_commit(z(3), z(3), True, z(3), z(3), z(4), True, True, 0, 1.0, 0.0, z(6), z(9),
                   z(6), z(2), z(5), z(1), z(4))
