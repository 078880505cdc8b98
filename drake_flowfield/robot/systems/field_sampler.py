"""FieldSampler: the flow field sampled at the reference every field period (eq. 1, 7)."""

from __future__ import annotations

import numbers

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_flowfield import _validate
from drake_flowfield.learning.activation import ACTIVATIONS, check_activation, full_sum
from drake_flowfield.robot import _command_kernel as kernel
from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["FieldSampler", "HeldField", "check_field"]

_NO_MOTION = (np.zeros(0),) * 3     # (v_k, a_k, weights: not read where not evaluated)


def check_field(field) -> int:
    """Validate the field protocol; return its number of components K."""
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


class HeldField:
    """A field as the value of a Context's abstract port or state.

    Copies of a Context share the field (``copy.deepcopy`` returns this
    holder): a field is never changed in place once it drives a diagram; a
    refined skill is a new field in a new holder, so a cloned or reset
    Context replays what it held.
    """

    __slots__ = ("field",)

    def __init__(self, field):
        self.field = field

    def __deepcopy__(self, memo):
        return self

    def __copy__(self):
        return self


def _field_at(field, fast, K, p):
    """v_d (3,), a_d (3,) and the weights (K,) of ``field`` at p [m], as float arrays, or None
    if the field raises ArithmeticError, or a ValueError other than InputError (their
    finiteness is checked by the kernel that commits them).

    The acceleration is taken along the field's own velocity. A field with
    ``velocity_acceleration_weights(x, xdot=None)`` (``fast``, e.g. a
    FlowField) is evaluated in one pass, any other through its three calls.
    """
    try:
        if fast is not None:
            v_d, a_d, w = fast(p, None)
        else:
            v_d = field.velocity(p)
            a_d = field.acceleration(p, np.asarray(v_d, dtype=float).reshape(3))
            w = field.weights(p)
        return (np.asarray(v_d, dtype=float).reshape(3), np.asarray(a_d, dtype=float).reshape(3),
                np.asarray(w, dtype=float).reshape(K))
    except _validate.InputError:
        raise
    except (ValueError, ArithmeticError):
        return None


class FieldSampler(LeafSystem):
    """The flow field sampled at the reference, every field period dt.

    .. pydrake_system::

        name: FieldSampler
        input_ports:
        - p_WT
        - governor_state
        - field
        output_ports:
        - motion
        - before
        - activation_pair
        - clock
        - fault
        - weights
        - K_trans (gains given)
        - D_trans (gains given)

    At every update ``t_k`` (a periodic discrete update) it finds the
    reference where the governor's leashes put it
    for the measured tip ``p_WT(t_k)``
    (:func:`~drake_flowfield.robot._command_kernel.leash_step` on the
    governor's state before the instant; the tip itself at the first update)
    and evaluates there::

        v_k = field.velocity(x)                     # eq. (1)
        a_k = field.acceleration(x, v_k)            # docs/method.md, section 4
        a   = activation(field.weights(x))          # drake_flowfield.learning.activation

    Fail-safe: if the measurement or a field output is not finite (or the
    field raises ArithmeticError, or a ValueError other than InputError), the
    update holds zero velocity and acceleration at the measured tip (if
    finite, else at the last anchor), zero weights, the activation 1 (the
    full gains: the arm is held damped while the source is blind) and
    ``fault = 1`` until the next good update. A field that refuses to
    evaluate (an InputError) is a fault of the set-up: the constructor
    evaluates the field once at ``p_WT_initial`` and raises it.

    Its state, in named groups, is served on the outputs of the same names
    (the arrays of :mod:`drake_flowfield.robot._command_kernel`): ``motion``
    (9) ``[x, v_k, a_k]``, ``before`` (6) the velocity and acceleration
    presented just before the update, ``activation_pair`` (2) the previous
    and the last activation, ``clock`` (5), ``fault`` (1), ``weights`` (K)
    the field's weights at x [-], and with ``gains`` the ``K_trans``,
    ``D_trans`` (9 each, 3 x 3 row-major, world frame, [N/m], [N s/m]) of
    the weights (:class:`~drake_flowfield.learning.stiffness.CovarianceGains`).

    Input ports
    -----------
    p_WT : (3,) measured tip position in the world frame [m].
    governor_state : (9,) the governor's ``[reference (3), anchor (4),
        leashes (2)]``.
    field : (abstract) a :class:`HeldField`: the field evaluated at each
        update (a :class:`~drake_flowfield.robot.systems.FlowFieldSource`
        connects a constant one, or exports it for a system that refines the
        skill). Its field has the K components of ``field`` and the field
        protocol; a field of another K is a fault of the set-up (InputError).

    Parameters
    ----------
    field : object with the field protocol
        ``n_components_``, optional ``dim_`` (must be 3), ``velocity(x)``,
        ``acceleration(x, xdot)``, ``weights(x)``.
    params : CommandParams
        The periods, the speed bound and the leashes.
    p_WT_initial : array, shape (3,), optional
        The anchor before the first update (default the origin).
    gains : CovarianceGains, optional
    activation : {"smoothstep", "linear", "constant"}, default="smoothstep"
    activation_full : float or "auto", default="auto"
    """

    def __init__(self, field, params, *, p_WT_initial=None, gains=None,
                 activation="smoothstep", activation_full="auto"):
        super().__init__()
        self._n_components = K = check_field(field)
        if gains is not None and (not callable(getattr(gains, "gains", None)) or
                                  getattr(gains, "n_components", None) != K):
            raise _validate.InputError(
                "gains: expected an object with gains(weights) -> (K, D) and n_components "
                f"equal to the field's ({K}), e.g. a CovarianceGains of this field")
        self._gains = gains
        self._auto_full = isinstance(activation_full, str) and activation_full == "auto"
        self._activation, self._activation_full = check_activation(
            activation, full_sum(field) if self._auto_full else activation_full)
        self._activation_code = ACTIVATIONS.index(self._activation)
        self._known = None                      # (field, fast, activation_full) last seen
        fast = self._Known(field)[1]
        self._params = params
        self._vector = params.vector()
        p0 = np.zeros(3) if p_WT_initial is None else \
            _validate.vector(p_WT_initial, "p_WT_initial", 3)
        _field_at(field, fast, K, p0)    # a field that refuses says so here

        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._governor_port = self.DeclareVectorInputPort("governor_state", 9)
        self._field_port = self.DeclareAbstractInputPort(
            "field", AbstractValue.Make(HeldField(field)))
        groups = [("motion", np.concatenate([p0, np.zeros(6)])), ("before", np.zeros(6)),
                  ("activation_pair", np.ones(2)), ("clock", np.zeros(5)),
                  ("fault", np.zeros(1)), ("weights", np.zeros(K))]
        if gains is not None:
            K0, D0 = gains.gains(np.zeros(K))
            groups += [("K_trans", np.ravel(K0)), ("D_trans", np.ravel(D0))]
        self._groups = {}
        for name, x0 in groups:
            self._groups[name] = index = self.DeclareDiscreteState(x0)
            self.DeclareStateOutputPort(name, index)
        self._group_indices = list(self._groups.values())
        self.DeclareInitializationDiscreteUpdateEvent(self.Update)
        self.DeclarePeriodicDiscreteUpdateEvent(params.period, 0.0, self.Update)

    @property
    def num_weights(self) -> int:
        """K, the size of the ``weights`` output."""
        return self._n_components

    def _Known(self, field):
        """``(field, fast, activation_full)`` of ``field``, recomputed when the field changes."""
        known = self._known
        if known is None or known[0] is not field:
            if known is not None:
                K = check_field(field)
                if K != self._n_components:
                    raise _validate.InputError(
                        f"field: the held field has {K} components, the sampler "
                        f"{self._n_components} "
                        "(its weights output has a fixed size)")
            fast = getattr(field, "velocity_acceleration_weights", None)
            full = full_sum(field) if self._auto_full else self._activation_full
            self._known = known = (field, fast if callable(fast) else None, full)
        return known

    def Update(self, context, discrete):
        """The field update, written into ``discrete`` (which starts as the context's).

        A subclass may override it (e.g. to model a skipped update by
        returning without a change).
        """
        p = self._p_port.Eval(context)
        p_ok = all_finite(p)
        t = context.get_time()
        groups = self._group_indices
        state = [discrete.get_mutable_value(i) for i in groups]
        motion, before, activation, clock, fault, weights = state[:6]
        before_new, x = np.empty(6), np.empty(3)
        first = kernel.call("sampler_reference", p, self._governor_port.Eval(context), motion,
                            before, activation, clock, fault, t, self._vector, before_new, x)
        field, fast, full = self._Known(self._field_port.Eval(context).field)
        result = _field_at(field, fast, self._n_components, x) if p_ok else None
        v_k, a_k, w = _NO_MOTION if result is None else result
        kernel.call("sampler_commit", x, p, p_ok, v_k, a_k, w, result is not None, first,
                    self._activation_code, full, t, before_new, motion, before, activation,
                    clock, fault, weights)
        if self._gains is not None:
            K_trans, D_trans = self._gains.gains(weights)
            state[6][:] = np.ravel(K_trans)
            state[7][:] = np.ravel(D_trans)
