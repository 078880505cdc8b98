"""FlowFieldSource: the desired tip motion from a flow field, eq. (7) of the paper."""

from __future__ import annotations

import math
import numbers

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.learning.activation import activation as field_activation
from drake_flowfield.learning.activation import check_activation, full_sum
from drake_flowfield.robot._law_kernel import _smoothstep
from drake_flowfield.robot.systems._checks import all_finite
from drake_flowfield.robot.systems._smoothing import SmoothingFilter

__all__ = ["FlowFieldSource", "PRESENTATIONS", "ACCELERATION_ALONG", "LEASH", "REFERENCE_LEASH",
           "REFERENCE_MEMORY", "SMOOTHING_TIME", "DRAG_ONSET", "DRAG_SPEED", "DRAG_TIME",
           "LEASH_KNEE", "LEASH_TIME", "drag", "leashed"]

#: How the desired position is presented between two updates.
PRESENTATIONS = ("polynomial", "hold")
#: Along which velocity the field's acceleration is taken.
ACCELERATION_ALONG = ("desired", "measured")
#: A delay of the desired motion's smoothing filter [s] that removes the 10 ms ripple
#: (docs/method.md, section 11); the filter is off by default.
SMOOTHING_TIME = 0.03
#: The default leash of the anchor [m] (``FlowFieldSource(leash=...)``): at the
#: WAM's 1500 N/m the stiffness pulls the tip back to its anchor with at most
#: 4.5 N (plus K h |v_d| for the desired position's advance over one anchor period
#: h), and a 10 N push for 0.2 s inside a region is undone (docs/method.md, 11).
LEASH = 0.003
#: The default leash of the reference [m] (``FlowFieldSource(reference_leash=...)``):
#: the reference runs on along the field until the tip is this far from it, so a
#: 10 N push for 0.2 s (about 14 mm on the WAM) leaves it on the path, and the
#: desired position, :data:`LEASH` from the tip towards it, brings the tip back.
REFERENCE_LEASH = 0.015
#: How long [s] the reference keeps its own way at a region's edge while the tip is
#: held off it (``FlowFieldSource(reference_memory=...)``): the reference leash then
#: shrinks to the leash at a constant rate over this time, so a hand that guides the
#: tip into a region or pulls it out soon has the reference with it; it grows back at
#: the same rate.
REFERENCE_MEMORY = 1.0
#: Where the drag begins, as a fraction of the reference leash (:func:`drag`): a
#: 10 N push for 0.2 s (about 13 mm on the WAM, under 0.8 of the 15 mm reference
#: leash) drags nothing, a hand that takes the tip the whole reference leash away does.
DRAG_ONSET = 0.8
#: The speed [m/s] at which the tip moving away from the reference drags it fully
#: (:func:`drag`): a tip held back or catching up (moving towards its reference, or
#: not at all) drags nothing, so the damping still drives it on after the reference.
DRAG_SPEED = 0.02
#: The least time [s] over which the source's drag output swings by 1 (it follows
#: :func:`drag` at a rate of at most 1 / DRAG_TIME), so that the damping it releases
#: changes over at least this time: :func:`drag` itself turns on within a few
#: millimetres per second of tip speed, and where the damping's force is large (a hand
#: that starts to move a tip the field drives at 0.25 m/s) a release from one anchor
#: period to the next jumped the joint torques by up to 6 N m.
DRAG_TIME = 0.05
#: Under a speed bound m the leash is whole up to a presented speed of LEASH_KNEE m and
#: shrinks linearly to 0 at m, so that the stiffness's pull towards the reference adds
#: no speed at the bound: a leash l ahead of the tip drives it at most ``K l / D``
#: faster than commanded (0.0375 m/s at the WAM's 1500 N/m and 120 N s/m), less than
#: ``(1 - LEASH_KNEE) m`` (0.05 m/s at 0.25 m/s). Above the knee the reference leash
#: also shrinks to the leash, over the reference memory (as at a region's edge), so a
#: field that runs at the bound keeps its reference near the tip (a fault restarts the
#: reference on the tip: with a 15 mm lead at 0.24 m/s that cost the paper's fit of A
#: 10.6 mm). Below the knee a bounded skill recovers a push as an unbounded one does.
LEASH_KNEE = 0.8
#: The least time [s] over which the leash's factor under a speed bound swings from 1
#: to 0 or back (it follows the presented speed at a rate of at most 1 / LEASH_TIME),
#: so that a presented speed that jumps about the knee (gmm weights far from the
#: data, saturated at the bound) moves the anchor, and the stiffness's force, smoothly.
LEASH_TIME = 0.2


def _check_field(field) -> int:
    """Validate the field protocol; return K."""
    for name in ("velocity", "acceleration", "weights"):
        if not callable(getattr(field, name, None)):
            raise _validate.InputError(
                f"field: {type(field).__name__} has no callable '{name}' "
                "(the field protocol needs velocity(x), acceleration(x, xdot), weights(x))")
    K = getattr(field, "n_components_", None)
    if K is None:
        raise _validate.InputError(f"field: {type(field).__name__} has no 'n_components_' "
                                   "(is the FlowField fitted?)")
    if not isinstance(K, numbers.Integral) or K < 0:
        raise _validate.InputError(f"field: n_components_ must be an integer >= 0, got {K!r}")
    d = getattr(field, "dim_", 3)
    if d != 3:
        raise _validate.InputError(
            f"field: the task space of the arm is 3-D, but field.dim_ = {d}")
    return int(K)


def _checked_anchor_period(anchor_period, period, presentation):
    """(h [s], field periods per h) with h = ``period`` / n for a whole number n >= 1."""
    if anchor_period is None:
        return period, 1
    h = _validate.positive_finite(anchor_period, "anchor_period")
    n = round(period / h)
    if n < 1 or abs(n * h - period) > 1e-9 * period:
        raise _validate.InputError(
            f"anchor_period: {h} s must divide the field period {period} s into a "
            "whole number of anchor periods")
    if presentation == "hold" and n != 1:
        raise _validate.InputError("anchor_period: the 'hold' presentation re-anchors at "
                                   "the field period only")
    return period / n, int(n)


# Written in Python floats: for a few entries that is several times cheaper than numpy,
# and they run at every control step.
def _clipped(m, vx, vy, vz) -> list:
    """The velocity [vx, vy, vz] [m/s] scaled down to ``m`` [m/s] if it is faster (m None:
    as is)."""
    if m is not None:
        r = math.sqrt(vx * vx + vy * vy + vz * vz)
        if r > m:
            k = m / r
            return [k * vx, k * vy, k * vz]
    return [vx, vy, vz]


def _advanced(m, px, py, pz, vx, vy, vz, ax, ay, az, tau) -> list:
    """``p + tau w`` (3 floats) [m] with ``w = v + tau a / 2``, the mean velocity over tau [s].

    With a bound ``m`` [m/s], w is clipped to it: the desired position then never
    leaves its anchor faster than the bound, the integration term ``tau a``
    included (m None: eq. (7)'s ``p + tau v + tau^2 a / 2``).
    """
    t2 = 0.5 * tau
    w = _clipped(m, vx + t2 * ax, vy + t2 * ay, vz + t2 * az)
    return [px + tau * w[0], py + tau * w[1], pz + tau * w[2]]


def drag(p_WT, p_reference, reference_leash: float, v_WT) -> list:
    """How hard the tip drags the reference: ``s u`` (3 floats) [-], ``|s u| = s`` in [0, 1].

    ``u`` is the unit vector from the reference to the tip and ``s = S((d / m -
    DRAG_ONSET) / (1 - DRAG_ONSET)) S(v_WT . u / DRAG_SPEED)``, S the C2
    smoothstep clipped to [0, 1], for the tip at distance d from the reference
    on its leash m, moving at ``v_WT``: 0 while the tip is within
    :data:`DRAG_ONSET` of the reference leash or does not move away from the
    reference (held back, or catching up), 1 where a hand moves the tip away
    at :data:`DRAG_SPEED` or faster with the reference on its full leash
    behind. Zero for ``m <= 0``, the tip on the reference or a velocity that
    is not finite.

    Parameters
    ----------
    p_WT, p_reference : array, shape (3,)
        The measured tip and the reference [m] (finite).
    reference_leash : float
        m [m].
    v_WT : array, shape (3,)
        The measured tip velocity [m/s].
    """
    dx, dy, dz = (float(p_WT[i]) - float(p_reference[i]) for i in range(3))
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not reference_leash > 0 or not d > 0:
        return [0.0, 0.0, 0.0]
    away = (float(v_WT[0]) * dx + float(v_WT[1]) * dy + float(v_WT[2]) * dz) / d
    if not math.isfinite(away):
        return [0.0, 0.0, 0.0]
    k = _smoothstep((d / reference_leash - DRAG_ONSET) / (1.0 - DRAG_ONSET)) * \
        _smoothstep(away / DRAG_SPEED) / d
    return [k * dx, k * dy, k * dz]


def leashed(p_WT, p_desired, leash: float) -> np.ndarray:
    """The anchor of a leashed source: ``p_desired`` moved to within ``leash`` of the tip.

    Parameters
    ----------
    p_WT : array, shape (3,)
        The measured tip position [m] (finite).
    p_desired : array, shape (3,)
        Where the held command carried the desired position [m].
    leash : float
        The largest distance of the anchor from the tip [m], >= 0.

    Returns
    -------
    ndarray, shape (3,)
        ``p_desired`` if it is within ``leash`` of ``p_WT``, else the point at
        distance ``leash`` from ``p_WT`` towards it; ``p_WT`` if ``p_desired``
        is not finite.
    """
    px, py, pz = (float(c) for c in p_WT)
    dx, dy, dz = float(p_desired[0]) - px, float(p_desired[1]) - py, float(p_desired[2]) - pz
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not math.isfinite(n):
        return np.array([px, py, pz])
    s = 1.0 if n <= leash else leash / n
    return np.array([px + s * dx, py + s * dy, pz + s * dz])


def _field_at(field, fast, K, along_desired, p, v_meas):
    """v_d (3,), a_d (3,), weights (K,) of ``field`` at p, or None if anything is not finite.

    A field with ``velocity_acceleration_weights(x, xdot=None)`` (``fast``, e.g. a
    :class:`~drake_flowfield.FlowField`) is evaluated in one pass; any other field
    through its three protocol calls. The acceleration is taken along the desired
    velocity, or along ``v_meas`` (``along_desired`` False).

    Raises
    ------
    InputError
        The field's refusal to evaluate (not a fault of the moment).
    """
    try:
        if fast is not None:
            v_d, a_d, w = fast(p, None if along_desired else v_meas)
            v_d = np.asarray(v_d, dtype=float).reshape(3)
            a_d = np.asarray(a_d, dtype=float).reshape(3)
            w = np.asarray(w, dtype=float).reshape(K)
        else:
            v_d = np.asarray(field.velocity(p), dtype=float).reshape(3)
            along = v_d if along_desired else v_meas
            a_d = np.asarray(field.acceleration(p, along), dtype=float).reshape(3)
            w = np.asarray(field.weights(p), dtype=float).reshape(K)
    except _validate.InputError:
        raise
    except (ValueError, ArithmeticError):
        return None
    if not all_finite(v_d, a_d, w):
        return None
    return v_d, a_d, w


class FlowFieldSource(LeafSystem):
    """The desired tip motion of a flow field, anchored on the measured tip within a leash.

    .. pydrake_system::

        name: FlowFieldSource
        input_ports:
        - p_WT
        - v_WT
        output_ports:
        - p_WT_desired
        - v_WT_desired
        - a_WT_desired
        - desired_WT
        - weights
        - activation
        - fault
        - K_trans (gains given)
        - D_trans (gains given)

    At every field update ``t_k`` (a periodic discrete update, period ``dt``)
    it reads the measured tip position ``p_WT(t_k)``, takes the anchor ``x``
    and computes::

        v_k = field.velocity(x)                     # eq. (1)
        a_k = field.acceleration(x, v_k)            # docs/method.md, section 4
        a   = activation(field.weights(x))          # drake_flowfield.learning.activation

    The anchor ``x`` is the reference: where the held command carried it to
    ``t_k``, moved to within the ``reference_leash`` r of the measured tip
    (:func:`leashed`; default :data:`REFERENCE_LEASH`, 15 mm). The desired
    position is anchored within the ``leash`` l of the tip towards the
    reference (default :data:`LEASH`, 3 mm). So the reference runs on the
    field's own flow, a push that moves the tip less than r from it is
    undone by the stiffness, which pulls the tip back towards the reference
    with at most ``K (l + h |v_d|)`` (h the anchor period, less where the
    gains fade with the activation), and a hand that moves the tip farther
    drags the reference r behind (docs/method.md, section 11). With
    ``reference_leash <= leash`` the reference is the desired position
    itself; with ``leash=0`` the anchor is the measured tip, the paper's
    eq. (7): no spring then pulls the tip back to where the field was taking
    it (docs/method.md, section 5). After a faulty update the anchor is the
    measured tip until a good one.
    Everything an update computes (anchor, v_k, a_k, weights, activation,
    fault flag, update time and, with gains, the gains) is discrete state.

    Between two field updates the desired motion is presented as:

    - ``"polynomial"`` (default): the held velocity advances with the held
      acceleration, ``v_d(t) = v_k + (t - t_k) a_k``, and the desired position
      follows eq. (7) at the anchor period ``h`` (``anchor_period``, default
      ``dt``): at every anchor time ``t_j`` (a multiple of h) the source
      re-anchors (on the tip, within the leash) at ``p_a(t_j)`` and presents
      ``p_d(t) = p_a(t_j) + (t - t_j) v_d(t_j) + 0.5 (t - t_j)^2 a_k``.
      With ``h = dt`` this is the eq. (7) polynomial evaluated at the time
      since the update (equal to eq. (7) at ``t - t_k = dt``); with h the
      controller's period (what :func:`~drake_flowfield.robot.diagram.BuildArmDiagram`
      sets) the desired position moves on by at most one torque period of
      velocity between anchors, with no jump at the field updates
      (docs/method.md, section 11).
    - ``"hold"``: eq. (7)'s ``p_d(t_k + dt) = x + dt v_k + 0.5 dt^2 a_k`` and
      ``v_k`` held for the whole period, as printed in the paper. Anchored on
      the tip (``leash=0``), the position error then averages about
      ``-dt v_d / 2``, a constant forward pull that makes the tip run slightly
      faster than the field (by ``K dt / (2 D)`` relative, for gains K, D).
      Only with ``h = dt``.

    The activation is presented continuous in time, one field period late:
    ``a(t) = a_{k-1} + (t - t_k) / dt (a_k - a_{k-1})``. The presented
    velocity is at most ``max_speed`` in magnitude (radially clipped: the
    held acceleration would otherwise carry a bounded field's velocity over
    its bound between updates), and so is the mean velocity at which the
    desired position leaves its anchor, ``|p_d(t) - p_a(t_j)| <= max_speed
    (t - t_j)`` (the ``tau^2 a / 2`` of eq. (7) included; docs/method.md,
    section 11); under the bound the leash is whole up to
    :data:`LEASH_KNEE` (0.8) of it and shrinks linearly to 0 at it, its
    factor following the presented speed over at least :data:`LEASH_TIME`
    (0.2 s), so that catching up with the reference adds no speed at the
    bound, and above the knee the reference leash shrinks to the leash over
    ``reference_memory``.

    The acceleration is taken along the desired velocity by default (the
    consistent choice: the derivative of eq. (1) along the field's own flow);
    ``acceleration_along="measured"`` takes it along the measured ``v_WT``
    (at the anchor, which with a leash is not the tip: the derivative then
    mixes the reference's position with the tip's velocity).
    The acceleration is held over the period in both presentations.

    Fail-safe: if the measurement or a field output is not finite (or the field
    raises ArithmeticError, or a ValueError other than InputError), the update
    holds zero velocity and acceleration, anchors on the measured position if
    it is finite (not leashed; else on the last finite anchor), sets the
    weights to zero,
    the activation to 1 (the full gains: the arm is held damped while the
    source is blind) and raises ``fault`` to 1 until the next good update.
    Outputs are never non-finite. A field that refuses to evaluate (an
    :class:`~drake_flowfield._validate.InputError`, e.g. a FlowField whose
    weighting or gate radii were changed after its fit) is not a fault of the
    moment but of the set-up: the constructor evaluates the field once at
    ``p_WT_initial`` and raises that error, and should it arise later it
    propagates out of the simulation instead of holding the tip still.

    Input ports
    -----------
    p_WT : (3,) measured tip position in the world frame [m].
    v_WT : (3,) measured tip velocity in the world frame [m/s] (used when
        ``acceleration_along="measured"``, and for the ``drag``: not
        connected, the source drags nothing).

    Output ports
    ------------
    p_WT_desired : (3,) desired tip position, world frame [m].
    v_WT_desired : (3,) desired tip velocity, world frame [m/s].
    a_WT_desired : (3,) desired tip acceleration, world frame [m/s^2].
    desired_WT : (9,) the three above stacked, ``[p; v; a]``, from one
        evaluation (for an ImpedanceController built with
        ``desired_input="stacked"``: one port read per control step instead
        of three).
    weights : (K,) the field's weights at the anchor [-] (K may be 0).
    activation : (1,) the field's activation in [0, 1] [-], for an
        ImpedanceController built with ``activation_input=True``.
    fault : (1,) 1.0 while the last update was faulty, else 0.0.
    drag : (3,) how hard the tip drags the reference, :func:`drag` [-] (at the
        last anchor time, eased in and out over at least :data:`DRAG_TIME`;
        zero at once without a reference leash, after a faulty update and
        while blind), for an ImpedanceController built with
        ``drag_input=True``: along it the controller damps the tip no more
        than in free space, so a hand that moves the arm within a region is
        not held back by the damping (docs/method.md, section 11).
    K_trans, D_trans : (9,) each, with ``gains``: see below.

    Parameters
    ----------
    field : object with the field protocol
        ``n_components_``, optional ``dim_`` (must be 3), ``velocity(x)``,
        ``acceleration(x, xdot)``, ``weights(x)``; e.g. a fitted
        :class:`drake_flowfield.FlowField` or a field of
        :mod:`drake_flowfield.learning.fields`.
    period : float, default=0.01
        Field update period dt [s] (the paper's 10 ms).
    presentation : {"polynomial", "hold"}, default="polynomial"
    acceleration_along : {"desired", "measured"}, default="desired"
    p_WT_initial : array, shape (3,), optional
        Anchor used before the first update if the measurement is not finite,
        and where the constructor probes the field; default the origin.
    gains : CovarianceGains, optional
        Adds the outputs ``K_trans`` and ``D_trans`` (9 each: 3 x 3 row-major,
        world frame [N/m], [N s/m]): the translational stiffness and damping
        from the covariances of the active components
        (:class:`drake_flowfield.learning.stiffness.CovarianceGains`), for the
        inputs of the same names of an :class:`ImpedanceController` built with
        ``variable_gains=True``.
    anchor_period : float, optional
        The period h [s] at which the desired position is re-anchored on the
        measured tip (within the leash); ``dt`` divided by a whole number
        (default ``dt``).
    activation : {"smoothstep", "linear", "constant"}, default="smoothstep"
        The activation function of the weights
        (:mod:`drake_flowfield.learning.activation`).
    activation_full : float or "auto", default="auto"
        The sum of the weights at and above which the activation is 1
        ("auto": :func:`~drake_flowfield.learning.activation.full_sum` of the
        field, 0.25 for independent weights, else 1).
    max_speed : float, optional
        Bound on the presented speed [m/s]; default the field's own
        ``max_speed`` (a :class:`~drake_flowfield.learning.safety.BoundedField`),
        else none.
    smoothing_time, smoothing_order : float, optional; int, default=3
        A delay T [s] (None or 0: off, the default; e.g. :data:`SMOOTHING_TIME`): the
        held velocity and acceleration are presented through ``smoothing_order``
        (1 to 6) equal lags of rate ``smoothing_order / T``
        (:class:`~drake_flowfield.robot.systems._smoothing.SmoothingFilter`;
        docs/method.md, section 11). A fault still holds zero at once.
    leash : float, default=:data:`LEASH`
        The largest distance [m] of the anchor from the measured tip (above;
        under ``max_speed`` it shrinks with the presented speed above
        :data:`LEASH_KNEE` of it). 0 or None:
        the paper's eq. (7), anchored on the tip at every anchor period.
    reference_leash : float, default=:data:`REFERENCE_LEASH`
        The largest distance [m] of the reference from the measured tip
        (above; under ``max_speed`` it shrinks to ``leash`` above
        :data:`LEASH_KNEE` of it). The field is evaluated at the
        reference, which runs on along the field while a push moves the tip
        less than this; the desired position stays within ``leash`` of the
        tip towards it, so the stiffness pulls the tip back to the path with
        no more force than the leash allows. At most ``leash`` (or None): the
        reference is the desired position. Only with ``presentation="polynomial"``
        and a leash.
    reference_memory : float, default=:data:`REFERENCE_MEMORY`
        [s] (> 0): while the tip is more than ``leash`` from a reference
        whose activation is below 1 (at a region's edge), the reference
        leash shrinks to the leash at a constant rate over this time (and
        grows back at the same rate otherwise), so that a hand that guides
        the tip into a region or pulls it out soon has the reference with
        it; inside a region it stays.
    """

    def __init__(self, field, period=0.01, *, presentation="polynomial",
                 acceleration_along="desired", p_WT_initial=None, gains=None,
                 anchor_period=None, activation="smoothstep", activation_full="auto",
                 max_speed=None, smoothing_time=None, smoothing_order=3, leash=LEASH,
                 reference_leash=REFERENCE_LEASH, reference_memory=REFERENCE_MEMORY):
        super().__init__()
        self._K = _check_field(field)
        if gains is not None:
            if not callable(getattr(gains, "gains", None)) or \
                    getattr(gains, "n_components", None) != self._K:
                raise _validate.InputError(
                    "gains: expected an object with gains(weights) -> (K, D) and n_components "
                    f"equal to the field's ({self._K}), e.g. a CovarianceGains of this field")
        self._gains = gains
        self._field = field
        fast = getattr(field, "velocity_acceleration_weights", None)
        self._fast = fast if callable(fast) else None
        self._period = _validate.positive_finite(period, "period")
        self._presentation = _validate.choice(presentation, "presentation", PRESENTATIONS)
        self._along = _validate.choice(acceleration_along, "acceleration_along",
                                       ACCELERATION_ALONG)
        self._anchor_period, self._ticks_per_update = _checked_anchor_period(
            anchor_period, self._period, self._presentation)
        if isinstance(activation_full, str) and activation_full == "auto":
            activation_full = full_sum(field)
        self._activation, self._activation_full = check_activation(activation, activation_full)
        if max_speed is None:
            max_speed = getattr(field, "max_speed", None)
        self._max_speed = None if max_speed is None else \
            _validate.positive_finite(max_speed, "max_speed")
        self._leash = 0.0 if leash is None else _validate.nonnegative_finite(leash, "leash")
        memory = 0.0 if reference_leash is None else \
            _validate.nonnegative_finite(reference_leash, "reference_leash")
        # Without a leash (the paper's eq. 7) or with the held presentation (whose
        # desired position is the field's anchor itself) the reference is the
        # desired position.
        self._memory = max(memory, self._leash) \
            if self._leash > 0 and self._presentation == "polynomial" else self._leash
        self._memory_time = _validate.positive_finite(reference_memory, "reference_memory")
        p_WT_initial = np.zeros(3) if p_WT_initial is None else \
            _validate.vector(p_WT_initial, "p_WT_initial", 3)
        K = self._K
        # A field that refuses to evaluate says so here, with its own message.
        self._FieldAt(p_WT_initial, np.zeros(3))

        # Discrete state: [field anchor p (3), v_k (3), a_k (3), weights (K), fault, t_k,
        # activation, previous activation, position anchor p (3), the velocity (3) and
        # acceleration (3) presented then, its time, the blend of the velocity (3) and
        # of the acceleration (3), updated flag] (+ [K_trans (9), D_trans (9)] with gains).
        self._i_p = slice(0, 3)
        self._i_v = slice(3, 6)
        self._i_a = slice(6, 9)
        self._i_w = slice(9, 9 + K)
        self._i_fault = 9 + K
        self._i_t = 10 + K
        self._i_act = 11 + K
        self._i_act_prev = 12 + K
        self._i_pa = slice(13 + K, 16 + K)
        self._i_va = slice(16 + K, 19 + K)
        self._i_aa = slice(19 + K, 22 + K)
        self._i_ta = 22 + K
        self._i_blend = slice(23 + K, 29 + K)          # [delta_v (3), delta_a (3)]
        self._i_updated = 29 + K                       # 0 until the first update
        # With gains: [K_trans (9), D_trans (9)] of the weights, once per update.
        n_gains = 18 if gains is not None else 0
        self._i_gains = slice(30 + K, 30 + K + n_gains)
        # With smoothing: the filter's stages, then the time of its last step.
        self._filter = None
        if smoothing_time is not None and smoothing_time != 0:
            if self._presentation != "polynomial":
                raise _validate.InputError("smoothing_time: needs presentation='polynomial'")
            self._filter = SmoothingFilter(smoothing_time, smoothing_order, self._anchor_period)
        i0, n_filter = 30 + K + n_gains, 0 if self._filter is None else self._filter.size
        self._i_filter = slice(i0, i0 + n_filter)
        self._i_tf = i0 + n_filter if self._filter is not None else None
        # Then the reference's anchor (3): where the field is evaluated, within the
        # reference leash of the tip (the position anchor is within the leash of the
        # tip towards it; both advance from their anchor time with the same motion),
        # and the reference leash now (1), between the leash and reference_leash.
        i1 = i0 + n_filter + (self._filter is not None)
        self._i_pr = slice(i1, i1 + 3)
        self._i_mem = i1 + 3
        # Then the drag (3) of the reference by the tip at the last anchor time (:func:`drag`).
        self._i_drag = slice(i1 + 4, i1 + 7)
        # Then the leash's factor under a speed bound (1) (:meth:`_Leashed`).
        self._i_shrink = i1 + 7
        x0 = np.zeros(i1 + 8)                                        # the filter rests on 0
        x0[self._i_shrink] = 1.0
        x0[self._i_p] = p_WT_initial
        x0[self._i_pa] = p_WT_initial
        x0[self._i_pr] = p_WT_initial
        x0[self._i_mem] = self._memory
        x0[self._i_act] = x0[self._i_act_prev] = 1.0
        if gains is not None:
            x0[self._i_gains] = self._Gains(np.zeros(K))
        self._state_index = self.DeclareDiscreteState(x0)

        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._v_port = self.DeclareVectorInputPort("v_WT", 3)

        self.DeclareInitializationDiscreteUpdateEvent(self.UpdateAnchor)
        self.DeclarePeriodicDiscreteUpdateEvent(self._anchor_period, 0.0, self._Tick)

        state_and_time = {self.xd_ticket(), self.time_ticket()}
        self._p_desired_port = self.DeclareVectorOutputPort(
            "p_WT_desired", 3, self.CalcDesiredPosition, prerequisites_of_calc=state_and_time)
        self._v_desired_port = self.DeclareVectorOutputPort(
            "v_WT_desired", 3, self.CalcDesiredVelocity, prerequisites_of_calc=state_and_time)
        self._a_desired_port = self.DeclareVectorOutputPort(
            "a_WT_desired", 3, self.CalcDesiredAcceleration, prerequisites_of_calc=state_and_time)
        self._desired_port = self.DeclareVectorOutputPort(
            "desired_WT", 9, self.CalcDesired, prerequisites_of_calc=state_and_time)
        self._weights_port = self.DeclareVectorOutputPort(
            "weights", K, self.CalcWeights, prerequisites_of_calc={self.xd_ticket()})
        self._activation_port = self.DeclareVectorOutputPort(
            "activation", 1, self.CalcActivation, prerequisites_of_calc=state_and_time)
        self._fault_port = self.DeclareVectorOutputPort(
            "fault", 1, self.CalcFault, prerequisites_of_calc={self.xd_ticket()})
        self._drag_port = self.DeclareVectorOutputPort(
            "drag", 3, self.CalcDrag, prerequisites_of_calc={self.xd_ticket()})
        if gains is not None:
            self.DeclareVectorOutputPort("K_trans", 9, self.CalcStiffness,
                                         prerequisites_of_calc={self.xd_ticket()})
            self.DeclareVectorOutputPort("D_trans", 9, self.CalcDamping,
                                         prerequisites_of_calc={self.xd_ticket()})

    # ----------------------------------------------------------------- info
    @property
    def period(self) -> float:
        """The field update period dt [s]."""
        return self._period

    @property
    def anchor_period(self) -> float:
        """The period h [s] at which the desired position is re-anchored."""
        return self._anchor_period

    @property
    def num_weights(self) -> int:
        """K, the size of the ``weights`` output."""
        return self._K

    @property
    def max_speed(self):
        """The bound on the presented speed [m/s], or None."""
        return self._max_speed

    @property
    def leash(self) -> float:
        """The largest distance of the anchor from the measured tip [m] (0: on the tip)."""
        return self._leash

    @property
    def reference_leash(self) -> float:
        """The largest distance of the reference from the measured tip [m] (the leash
        if the reference is the desired position)."""
        return self._memory

    def reference(self, context) -> np.ndarray:
        """The reference (3,) [m] in this system's ``context``: where the field was last
        evaluated, advanced with the presented motion (the desired position itself when
        the reference is not kept apart, ``reference_leash <= leash``)."""
        desired = self._Desired(context)
        return np.array(self._Reference(context, desired))

    # --------------------------------------------------------------- update
    def _FieldAt(self, p, v_meas):
        """v_d, a_d, weights at p, or None if anything is not finite (:func:`_field_at`)."""
        return _field_at(self._field, self._fast, self._K, self._along == "desired", p, v_meas)

    def UpdateAnchor(self, context, discrete_state):
        """The initialisation and field update: anchor (the tip, within the leash), v_d, a_d, weights.

        Written in place into ``discrete_state`` (Drake starts it as a copy
        of the context's). A subclass may override it (e.g. to model a
        skipped update by leaving the state as it is).
        """
        x = discrete_state.get_mutable_vector(self._state_index).get_mutable_value()
        p = self._p_port.Eval(context)
        p_ok = all_finite(p)
        if self._along == "desired":
            v_meas, v_ok = None, True    # not needed: the tip velocity is not evaluated
        else:
            v_meas = self._v_port.Eval(context)
            v_ok = all_finite(v_meas)
        t = context.get_time()
        old = context.get_discrete_state(self._state_index)
        # The first update (or a repeated one at the same time): nothing presented before.
        first = old.GetAtIndex(self._i_updated) == 0.0 or not old.GetAtIndex(self._i_t) < t
        desired = self._Desired(context)         # what was presented until now
        p_meas = p
        p_anchor = p
        memory = old.GetAtIndex(self._i_mem)
        if p_ok and self._leash > 0 and not first:
            p, p_anchor, memory, x[self._i_shrink] = self._Leashed(context, p, desired)
        result = self._FieldAt(p, v_meas) if (p_ok and v_ok) else None
        x[self._i_act_prev] = x[self._i_act]
        x[self._i_updated] = 1.0
        before = desired[3:9]
        if result is None:
            p_anchor = p_meas if p_ok else x[self._i_p]
            if p_ok:
                x[self._i_p] = p_meas           # a fault anchors on the tip, leash or not
            x[self._i_v] = 0.0
            x[self._i_a] = 0.0
            x[self._i_w] = 0.0
            x[self._i_fault] = 1.0
            x[self._i_act] = 1.0
        else:
            x[self._i_p] = p
            x[self._i_v], x[self._i_a], x[self._i_w] = result
            x[self._i_fault] = 0.0
            x[self._i_act] = field_activation(x[self._i_w], self._activation,
                                              self._activation_full)
        if first:                                      # nothing was presented before
            x[self._i_act_prev] = x[self._i_act]
        # The velocity and acceleration start where they were and join the new ones by
        # the period's end (smoothly, :meth:`_Presented`).
        blend = result is not None and not first and self._presentation == "polynomial" \
            and self._filter is None
        for i in range(6):
            x[self._i_blend.start + i] = before[i] - x[3 + i] if blend else 0.0
        if self._filter is not None and (first or result is None):
            # At rest on the new command (a fault's zero at once: no smoothing into a hold).
            x[self._i_filter] = self._filter.reset(x[self._i_v], x[self._i_a])
            x[self._i_tf] = t
        x[self._i_t] = t
        x[self._i_pr] = x[self._i_p]
        x[self._i_pa] = p_anchor
        x[self._i_mem] = memory
        x[self._i_drag] = self._Drag(context, p_meas, x[self._i_pr], memory,
                                     old.get_value()[self._i_drag]) \
            if p_ok and result is not None else 0.0
        x[self._i_ta] = t
        x[self._i_va.start:self._i_aa.stop] = self._Presented(x, t)
        if self._gains is not None:
            x[self._i_gains] = self._Gains(x[self._i_w])

    def _Reference(self, context, desired) -> list:
        """The reference now (3 floats) [m]: its anchor moved on by what the desired
        position (``desired``, :meth:`_Desired`) moved on from its own anchor, the two
        advancing with the same presented motion since the same anchor time."""
        if self._memory == self._leash:
            return desired[:3]
        x = context.get_discrete_state(self._state_index).get_value()
        rx, ry, rz, ax, ay, az = x[self._i_pr].tolist() + x[self._i_pa].tolist()
        return [rx + desired[0] - ax, ry + desired[1] - ay, rz + desired[2] - az]

    def _Leashed(self, context, p, desired=None):
        """The reference and the position anchor (3,) each for the measured tip p, the
        reference leash after this anchor period [m] and the leash's factor [-].

        The reference (where the field is evaluated) is the one presented now
        within the reference leash m of p; the anchor of the desired position
        is within ``leash`` l of p towards it. m shrinks towards l at the rate
        ``(reference_leash - l) / reference_memory`` while the tip is more
        than l from a reference that is not fully active (its activation
        below 1: at a region's edge, where a hand guides the tip in or pulls
        it out), and grows back at that rate otherwise. Under a speed bound
        l is multiplied by a factor that follows ``1 - (|v_d| / m_speed -
        LEASH_KNEE) / (1 - LEASH_KNEE)`` (clipped to [0, 1]) at a rate of at
        most 1 / :data:`LEASH_TIME`: the stiffness's pull back to the
        reference then adds no speed where the command stays at the bound.
        m shrinks towards l, as at a region's edge, while the presented speed
        is above ``LEASH_KNEE m_speed``; below, a push at a fast part of a
        skill leaves the reference on the path as at a slow one. While the last field
        update was a fault (a blind measurement, a field that failed, or none
        finite yet) both points are the tip itself: the reference restarts on
        the tip instead of keeping a stale lag. ``desired``: :meth:`_Desired`
        of the context, if the caller has it already.
        """
        state = context.get_discrete_state(self._state_index)
        memory = state.GetAtIndex(self._i_mem)
        shrink = state.GetAtIndex(self._i_shrink)
        if state.GetAtIndex(self._i_fault) != 0.0:
            return p, p, memory, shrink
        if desired is None:
            desired = self._Desired(context)
        target = 1.0
        if self._max_speed is not None:
            excess = math.hypot(*desired[3:6]) / self._max_speed - LEASH_KNEE
            target = min(1.0, max(0.0, 1.0 - excess / (1.0 - LEASH_KNEE)))
            step = self._anchor_period / LEASH_TIME
            shrink = min(shrink + step, max(shrink - step, target))
        if self._memory == self._leash:
            anchor = leashed(p, desired[:3], self._leash * shrink)
            return anchor, anchor, memory, shrink
        r = self._Reference(context, desired)
        # Held off a reference that is not fully active (at a region's edge: a hand that
        # guides the tip in or pulls it out), or presented above the speed bound's knee:
        # the reference leash shrinks.
        off = math.dist(r, p) > self._leash and state.GetAtIndex(self._i_act) < 1.0 \
            or target < 1.0
        rate = (self._memory - self._leash) * self._anchor_period / self._memory_time
        memory = max(self._leash, memory - rate) if off else min(self._memory, memory + rate)
        reference = leashed(p, r, memory)
        return reference, leashed(p, reference, self._leash * shrink), memory, shrink

    def Reanchor(self, context, discrete_state):
        """Eq. (7) at the anchor period: the desired position anchored on the measured tip
        (within the leash), with the velocity presented now (written in place, as
        :meth:`UpdateAnchor`)."""
        x = discrete_state.get_mutable_vector(self._state_index).get_mutable_value()
        p = self._p_port.Eval(context)
        if all_finite(p):
            if self._leash == 0:
                x[self._i_pa] = x[self._i_pr] = p
            else:
                x[self._i_pr], x[self._i_pa], x[self._i_mem], x[self._i_shrink] = \
                    self._Leashed(context, p)
            x[self._i_drag] = self._Drag(context, p, x[self._i_pr], x[self._i_mem],
                                         x[self._i_drag]) \
                if x[self._i_fault] == 0.0 else 0.0
        else:           # a blind step: where the desired position would have been
            desired = self._Desired(context)
            x[self._i_pr] = self._Reference(context, desired)
            x[self._i_pa] = desired[:3]
            x[self._i_drag] = 0.0
        x[self._i_va.start:self._i_aa.stop] = self._Presented(x, context.get_time())
        x[self._i_ta] = context.get_time()

    def _Drag(self, context, p, reference, memory, previous) -> list:
        """:func:`drag` of the reference by the tip p moving at the measured v_WT, moved
        from the ``previous`` drag (3,) by at most ``anchor_period / DRAG_TIME``; zero
        without a reference leash or with ``v_WT`` not connected."""
        if not self._memory > self._leash or not self._v_port.HasValue(context):
            return [0.0, 0.0, 0.0]
        w = drag(p, reference, memory, self._v_port.Eval(context))
        d = [w[i] - float(previous[i]) for i in range(3)]
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        step = self._anchor_period / DRAG_TIME
        if n > step:
            w = [float(previous[i]) + d[i] * (step / n) for i in range(3)]
        return w

    def _StepFilter(self, context, discrete_state):
        """The smoothing filter advanced to the context's time on the held command."""
        x = discrete_state.get_mutable_vector(self._state_index).get_mutable_value()
        t = context.get_time()
        if not t > x[self._i_tf]:
            return
        x[self._i_filter] = self._filter.advance(x[self._i_filter], x[self._i_v], x[self._i_a],
                                                 x[self._i_tf] - x[self._i_t], self._period)
        x[self._i_tf] = t

    def _Tick(self, context, discrete_state):
        """The periodic update at the anchor period: filter, re-anchor; every dt the field."""
        if self._filter is not None:
            self._StepFilter(context, discrete_state)
        if self._ticks_per_update > 1:
            self.Reanchor(context, discrete_state)
            n = round(context.get_time() / self._anchor_period)
            if n % self._ticks_per_update:
                return
        self.UpdateAnchor(context, discrete_state)

    def _Gains(self, weights) -> np.ndarray:
        """[K (9), D (9)] row-major from the gains object, for the state."""
        K, D = self._gains.gains(weights)
        return np.concatenate([np.ravel(K), np.ravel(D)])

    # -------------------------------------------------------------- outputs
    def _Presented(self, x, t) -> list:
        """The velocity and acceleration [v_d (3), a_d (3)] presented at time t for the state x.

        ``v_d = v_k + tau a_k + b dv`` and ``a_d = a_k + b da`` with
        ``b = 1 - S(tau / dt)``, S the C2 smoothstep: at the update (tau = 0)
        the velocity and acceleration presented until then (``v_k + dv``,
        ``a_k + da``), at the period's end the held ``v_k + dt a_k`` and
        ``a_k``; both continuous in time, with no kink at the updates (a
        linear blend, whose slope jumps at every update, put a spike in the
        second difference of the torque there). The velocity is then clipped
        to ``max_speed``.
        """
        vx, vy, vz, ax, ay, az = x[3:9].tolist()
        tau = min(max(t - x[self._i_t], 0.0), self._period)
        if self._filter is not None:
            s = min(max(t - x[self._i_tf], 0.0), self._anchor_period)
            va = self._filter.output(x[self._i_filter], [vx + tau * ax, vy + tau * ay,
                                                         vz + tau * az], [ax, ay, az], s)
            return _clipped(self._max_speed, *va[:3]) + va[3:]
        dvx, dvy, dvz, dax, day, daz = x[self._i_blend].tolist()
        u = tau / self._period
        b = 1.0 - u * u * u * (10.0 + u * (-15.0 + 6.0 * u))     # 1 - smoothstep(u)
        v = _clipped(self._max_speed, vx + tau * ax + b * dvx, vy + tau * ay + b * dvy,
                     vz + tau * az + b * dvz)
        return [v[0], v[1], v[2], ax + b * dax, ay + b * day, az + b * daz]

    def _Desired(self, context) -> list:
        """[p_d (3), v_d (3), a_d (3)] at the context's time, as 9 floats.

        ``p_d = p_a + tau_a v_a + 0.5 tau_a^2 a_a``: the position anchor and the
        velocity and acceleration presented at its time, ``tau_a`` since then.
        """
        x = context.get_discrete_state(self._state_index).get_value()
        if self._presentation == "hold":
            px, py, pz, vx, vy, vz, ax, ay, az = x[:9].tolist()
            m = self._max_speed
            return _advanced(m, px, py, pz, vx, vy, vz, ax, ay, az, self._period) + \
                [*_clipped(m, vx, vy, vz), ax, ay, az]
        t = context.get_time()
        va = self._Presented(x, t)
        px, py, pz, ux, uy, uz, bx, by, bz = x[self._i_pa.start:self._i_aa.stop].tolist()
        tau = min(max(t - x[self._i_ta], 0.0), self._anchor_period)
        return _advanced(self._max_speed, px, py, pz, ux, uy, uz, bx, by, bz, tau) + va

    def _Activation(self, context) -> float:
        """The activation at the context's time, interpolated one field period late."""
        x = context.get_discrete_state(self._state_index).get_value()
        a, a_prev = x[self._i_act], x[self._i_act_prev]
        tau = min(max(context.get_time() - x[self._i_t], 0.0), self._period)
        return a_prev + (tau / self._period) * (a - a_prev)

    def CalcDesiredPosition(self, context, output: BasicVector):
        output.SetFromVector(self._Desired(context)[:3])

    def CalcDesiredVelocity(self, context, output: BasicVector):
        output.SetFromVector(self._Desired(context)[3:6])

    def CalcDesired(self, context, output: BasicVector):
        """[p_WT_desired; v_WT_desired; a_WT_desired] (9,), as the three ports give them."""
        output.SetFromVector(self._Desired(context))

    def CalcActivation(self, context, output: BasicVector):
        """The activation (1,) in [0, 1], continuous in time."""
        output.SetFromVector([self._Activation(context)])

    def CalcDesiredAcceleration(self, context, output: BasicVector):
        output.SetFromVector(self._Desired(context)[6:])

    def CalcWeights(self, context, output: BasicVector):
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._i_w])

    def CalcStiffness(self, context, output: BasicVector):
        """K (3, 3) [N/m], row-major, from the weights of the last update (``gains`` only)."""
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._i_gains][:9])

    def CalcDamping(self, context, output: BasicVector):
        """D (3, 3) [N s/m], row-major, from the weights of the last update (``gains`` only)."""
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._i_gains][9:])

    def CalcFault(self, context, output: BasicVector):
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector([x[self._i_fault]])

    def CalcDrag(self, context, output: BasicVector):
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._i_drag])
