"""FlowFieldSource: the desired tip motion from a flow field, eq. (7) of the paper."""

from __future__ import annotations

import numbers

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["FlowFieldSource", "PRESENTATIONS", "ACCELERATION_ALONG"]

#: How the desired position is presented between two updates.
PRESENTATIONS = ("polynomial", "hold")
#: Along which velocity the field's acceleration is taken.
ACCELERATION_ALONG = ("desired", "measured")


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


class FlowFieldSource(LeafSystem):
    """The desired tip motion of a flow field, re-anchored on the measured tip.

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
        - fault
        - K_trans (gains given)
        - D_trans (gains given)

    At every update time ``t_k`` (a periodic discrete update, period ``dt``) it
    reads the MEASURED tip position ``x = p_WT(t_k)`` and computes::

        v_d = field.velocity(x)                     # eq. (1)
        a_d = field.acceleration(x, v_d)            # docs/method.md, section 4
        p_d(t_k + dt) = x + dt v_d + 0.5 dt^2 a_d    # eq. (7)

    Because the anchor is the measured position, no spring pulls the tip back
    to a stored path after a person has moved it (docs/method.md, section 5).
    Everything an update computes (anchor, v_d, a_d, weights, fault flag,
    update time and, with gains, the gains) is discrete state.

    Between two updates the desired position is presented as:

    - ``"polynomial"`` (default): the eq. (7) polynomial evaluated at the time
      since the last update, ``tau = t - t_k`` in [0, dt):
      ``p_d = x + tau v_d + 0.5 tau^2 a_d`` and ``v_d(tau) = v_d + tau a_d``.
      It is continuous within a period and equals eq. (7) at ``tau = dt``; a
      tip that moves with the field sees no position error, so the stiffness
      adds no bias.
    - ``"hold"``: eq. (7)'s ``p_d(t_k + dt)`` and ``v_d`` held for the whole
      period, as printed in the paper. The position error then averages about
      ``-dt v_d / 2``, a constant forward pull that makes the tip run slightly
      faster than the field (by ``K dt / (2 D)`` relative, for gains K, D).

    The acceleration is taken along the desired velocity by default (the
    consistent choice: the derivative of eq. (1) along the field's own flow);
    ``acceleration_along="measured"`` takes it along the measured ``v_WT``.
    The acceleration is held over the period in both presentations.

    Fail-safe: if the measurement or a field output is not finite (or the field
    raises ArithmeticError, or a ValueError other than InputError), the update
    holds zero velocity and acceleration, anchors on the measured position if
    it is finite (else on the last finite anchor), sets the weights to zero and
    raises ``fault`` to 1 until the next good update. Outputs are never
    non-finite. A field that refuses to evaluate (an
    :class:`~drake_flowfield._validate.InputError`, e.g. a FlowField whose
    weighting or gate radii were changed after its fit) is not a fault of the
    moment but of the set-up: the constructor evaluates the field once at
    ``p_WT_initial`` and raises that error, and should it arise later it
    propagates out of the simulation instead of holding the tip still.

    Input ports
    -----------
    p_WT : (3,) measured tip position in the world frame [m].
    v_WT : (3,) measured tip velocity in the world frame [m/s] (used only when
        ``acceleration_along="measured"``).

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
    fault : (1,) 1.0 while the last update was faulty, else 0.0.
    K_trans, D_trans : (9,) each, with ``gains``: see below.

    Parameters
    ----------
    field : object with the field protocol
        ``n_components_``, optional ``dim_`` (must be 3), ``velocity(x)``,
        ``acceleration(x, xdot)``, ``weights(x)``; e.g. a fitted
        :class:`drake_flowfield.FlowField` or a field of
        :mod:`drake_flowfield.learning.fields`.
    period : float, default=0.01
        Update period dt [s] (the paper's 10 ms).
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
    """

    def __init__(self, field, period=0.01, *, presentation="polynomial",
                 acceleration_along="desired", p_WT_initial=None, gains=None):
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
        p_WT_initial = np.zeros(3) if p_WT_initial is None else \
            _validate.vector(p_WT_initial, "p_WT_initial", 3)
        K = self._K
        # A field that refuses to evaluate says so here, with its own message.
        self._FieldAt(p_WT_initial, np.zeros(3))

        # Discrete state: [anchor p (3), v_d (3), a_d (3), weights (K), fault, t_k]
        # (+ [K_trans (9), D_trans (9)] with gains).
        self._i_p = slice(0, 3)
        self._i_v = slice(3, 6)
        self._i_a = slice(6, 9)
        self._i_w = slice(9, 9 + K)
        self._i_fault = 9 + K
        self._i_t = 10 + K
        # With gains: [K_trans (9), D_trans (9)] of the weights, once per update.
        n_gains = 18 if gains is not None else 0
        self._i_gains = slice(11 + K, 11 + K + n_gains)
        x0 = np.zeros(11 + K + n_gains)
        x0[self._i_p] = p_WT_initial
        if gains is not None:
            x0[self._i_gains] = self._Gains(np.zeros(K))
        self._state_index = self.DeclareDiscreteState(x0)

        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._v_port = self.DeclareVectorInputPort("v_WT", 3)

        self.DeclareInitializationDiscreteUpdateEvent(self.UpdateAnchor)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.UpdateAnchor)

        state_and_time = {self.xd_ticket(), self.time_ticket()}
        self._p_desired_port = self.DeclareVectorOutputPort(
            "p_WT_desired", 3, self.CalcDesiredPosition, prerequisites_of_calc=state_and_time)
        self._v_desired_port = self.DeclareVectorOutputPort(
            "v_WT_desired", 3, self.CalcDesiredVelocity, prerequisites_of_calc=state_and_time)
        self._a_desired_port = self.DeclareVectorOutputPort(
            "a_WT_desired", 3, self.CalcDesiredAcceleration,
            prerequisites_of_calc={self.xd_ticket()})
        self._desired_port = self.DeclareVectorOutputPort(
            "desired_WT", 9, self.CalcDesired, prerequisites_of_calc=state_and_time)
        self._weights_port = self.DeclareVectorOutputPort(
            "weights", K, self.CalcWeights, prerequisites_of_calc={self.xd_ticket()})
        self._fault_port = self.DeclareVectorOutputPort(
            "fault", 1, self.CalcFault, prerequisites_of_calc={self.xd_ticket()})
        if gains is not None:
            self.DeclareVectorOutputPort("K_trans", 9, self.CalcStiffness,
                                         prerequisites_of_calc={self.xd_ticket()})
            self.DeclareVectorOutputPort("D_trans", 9, self.CalcDamping,
                                         prerequisites_of_calc={self.xd_ticket()})

    # ----------------------------------------------------------------- info
    @property
    def period(self) -> float:
        """The update period dt [s]."""
        return self._period

    @property
    def num_weights(self) -> int:
        """K, the size of the ``weights`` output."""
        return self._K

    # --------------------------------------------------------------- update
    def _FieldAt(self, p, v_meas):
        """v_d, a_d, weights at p, or None if anything is not finite.

        A field with ``velocity_acceleration_weights(x, xdot=None)`` (e.g. a
        :class:`~drake_flowfield.FlowField`) is evaluated in one pass (the
        fast path); any other field through its three protocol calls.

        Raises
        ------
        InputError
            The field's refusal to evaluate (not a fault of the moment).
        """
        try:
            if self._fast is not None:
                along = None if self._along == "desired" else v_meas
                v_d, a_d, w = self._fast(p, along)
                v_d = np.asarray(v_d, dtype=float).reshape(3)
                a_d = np.asarray(a_d, dtype=float).reshape(3)
                w = np.asarray(w, dtype=float).reshape(self._K)
            else:
                v_d = np.asarray(self._field.velocity(p), dtype=float).reshape(3)
                along = v_d if self._along == "desired" else v_meas
                a_d = np.asarray(self._field.acceleration(p, along), dtype=float).reshape(3)
                w = np.asarray(self._field.weights(p), dtype=float).reshape(self._K)
        except _validate.InputError:
            raise
        except (ValueError, ArithmeticError):
            return None
        if not all_finite(v_d, a_d, w):
            return None
        return v_d, a_d, w

    def UpdateAnchor(self, context, discrete_state):
        """The initialisation and periodic update: anchor, v_d, a_d, weights at the measured tip.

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
        result = self._FieldAt(p, v_meas) if (p_ok and v_ok) else None
        if result is None:
            if p_ok:
                x[self._i_p] = p
            x[self._i_v] = 0.0
            x[self._i_a] = 0.0
            x[self._i_w] = 0.0
            x[self._i_fault] = 1.0
        else:
            x[self._i_p] = p
            x[self._i_v], x[self._i_a], x[self._i_w] = result
            x[self._i_fault] = 0.0
        x[self._i_t] = context.get_time()
        if self._gains is not None:
            x[self._i_gains] = self._Gains(x[self._i_w])

    def _Gains(self, weights) -> np.ndarray:
        """[K (9), D (9)] row-major from the gains object, for the state."""
        K, D = self._gains.gains(weights)
        return np.concatenate([np.ravel(K), np.ravel(D)])

    # -------------------------------------------------------------- outputs
    def _PolynomialAndTau(self, context):
        """The state's anchor p, v_d, a_d as 9 floats, and the time since the update [s]."""
        x = context.get_discrete_state(self._state_index).get_value()
        if self._presentation == "hold":
            return x[:9].tolist(), self._period
        return x[:9].tolist(), min(max(context.get_time() - x[self._i_t], 0.0), self._period)

    # Written in Python floats: for 9 entries that is several times cheaper
    # than numpy, and it runs at every control step.
    def _Desired(self, context) -> list:
        """[p_d (3), v_d (3), a_d (3)] at the context's time, as 9 floats."""
        (px, py, pz, vx, vy, vz, ax, ay, az), tau = self._PolynomialAndTau(context)
        t2 = 0.5 * tau * tau
        tv = 0.0 if self._presentation == "hold" else tau   # hold: v_d stays the update's
        return [px + tau * vx + t2 * ax, py + tau * vy + t2 * ay, pz + tau * vz + t2 * az,
                vx + tv * ax, vy + tv * ay, vz + tv * az, ax, ay, az]

    def CalcDesiredPosition(self, context, output: BasicVector):
        output.SetFromVector(self._Desired(context)[:3])

    def CalcDesiredVelocity(self, context, output: BasicVector):
        output.SetFromVector(self._Desired(context)[3:6])

    def CalcDesired(self, context, output: BasicVector):
        """[p_WT_desired; v_WT_desired; a_WT_desired] (9,), as the three ports give them."""
        output.SetFromVector(self._Desired(context))

    def CalcDesiredAcceleration(self, context, output: BasicVector):
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[self._i_a])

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
