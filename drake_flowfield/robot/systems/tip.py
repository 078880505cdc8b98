"""Point kinematics from the plant state, and a sampled tip-velocity estimator."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot.systems._at_state import declare_plant_context_at
from drake_flowfield.robot.systems._checks import resolve_frame

__all__ = ["TipStateSource", "TipVelocityEstimator"]


class TipStateSource(LeafSystem):
    """Position and velocity of a point fixed on a frame of the plant (exact kinematics).

    .. pydrake_system::

        name: TipStateSource
        input_ports:
        - state
        output_ports:
        - p_WT
        - v_WT

    The point (T by default, the tool tip) is ``p_FT`` in frame F (the tool-tip
    frame, with ``p_FT = 0``; or any frame, e.g. an elbow link's, for the point
    H a hand pushes). ``point`` is its monogram letter, which names the
    outputs: ``p_WH`` and ``v_WH`` for ``point="H"``. The plant context the
    kinematics are computed in is a cache entry of this system's context.

    Input ports
    -----------
    state : (nq + nv,) the full plant state [q; v] (``plant.get_state_output_port()``).

    Output ports
    ------------
    p_WT : (3,) position of the point in the world frame [m] (NaN if the state is not
        finite, so that downstream systems take their fail-safe path).
    v_WT : (3,) its translational velocity in the world frame [m/s] (NaN likewise).

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
    frame : Frame or str
        Frame F (a frame of ``plant``, or its name).
    p_FT : array, shape (3,), default zeros
        The point in frame F [m].
    point : str, default="T"
        The point's monogram letter (the output ports are ``p_W<point>``,
        ``v_W<point>``).
    """

    def __init__(self, plant, frame, p_FT=(0.0, 0.0, 0.0), *, point="T"):
        super().__init__()
        if not plant.is_finalized():
            raise _validate.InputError("plant: must be finalized")
        if not (isinstance(point, str) and point.isidentifier()):
            raise _validate.InputError(f"point: expected a monogram letter, got {point!r}")
        self._plant = plant
        self._frame = resolve_frame(plant, frame)
        self._p_FT = _validate.vector(p_FT, "p_FT", 3)     # (a copy: not the caller's array)
        self._p_FT.setflags(write=False)
        self._at_origin = not np.any(self._p_FT)
        self._world = plant.world_frame()
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        state_ticket = {self.input_port_ticket(self._state_port.get_index())}
        self._plant_context_entry = declare_plant_context_at(
            self, "plant_context_at_state", plant, self._state_port)
        self._p_port = self.DeclareVectorOutputPort(
            f"p_W{point}", 3, self.CalcPosition, prerequisites_of_calc=state_ticket)
        self._v_port = self.DeclareVectorOutputPort(
            f"v_W{point}", 3, self.CalcVelocity, prerequisites_of_calc=state_ticket)

    @property
    def frame(self):
        return self._frame

    def _PlantContext(self, context):
        """The plant context at the input state, or None if that state is not finite."""
        at = self._plant_context_entry.Eval(context)
        return at.context if at.finite else None

    def CalcPosition(self, context, output: BasicVector):
        plant_context = self._PlantContext(context)
        if plant_context is None:
            output.SetFromVector(np.full(3, np.nan))
            return
        p = self._plant.CalcPointsPositions(plant_context, self._frame, self._p_FT, self._world)
        output.SetFromVector(p.reshape(3))

    def CalcVelocity(self, context, output: BasicVector):
        plant_context = self._PlantContext(context)
        if plant_context is None:
            output.SetFromVector(np.full(3, np.nan))
            return
        if self._at_origin:   # the frame's own origin: one kinematics call
            output.SetFromVector(
                self._frame.CalcSpatialVelocityInWorld(plant_context).translational())
            return
        Jv = self._plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, self._frame, self._p_FT,
            self._world, self._world)
        output.SetFromVector(Jv @ self._plant.GetVelocities(plant_context))


class TipVelocityEstimator(LeafSystem):
    """Tip velocity from sampled positions, as on the real arm (the paper, section IV.A).

    .. pydrake_system::

        name: TipVelocityEstimator
        input_ports:
        - p_WT
        output_ports:
        - v_WT_estimated

    Every ``period`` it samples ``p_WT``, takes the backward difference
    ``v_raw = (p_k - p_{k-1}) / period`` and low-pass filters it with a
    first-order filter of cutoff ``cutoff_hz``::

        v_k = v_{k-1} + alpha (v_raw - v_{k-1}),   alpha = 1 - exp(-2 pi f_c T)

    (the exact discretisation of ``tau dv/dt = v_raw - v`` with
    ``tau = 1 / (2 pi f_c)`` for a piecewise-constant input). The estimate lags
    the true velocity by about ``T / 2 + tau`` for slow signals; a constant
    velocity is reproduced exactly in steady state. At initialisation the
    previous sample is the current position and the estimate is zero.
    Non-finite samples are skipped (the estimate is held). The last sample
    and the estimate are discrete state.

    Input ports
    -----------
    p_WT : (3,) tip position in the world frame [m].

    Output ports
    ------------
    v_WT_estimated : (3,) filtered velocity estimate in the world frame [m/s].

    Parameters
    ----------
    period : float, default=0.001
        Sampling period T [s].
    cutoff_hz : float, default=30.0
        Cutoff frequency f_c of the first-order low-pass [Hz].
    """

    def __init__(self, period=0.001, cutoff_hz=30.0):
        super().__init__()
        self._period = _validate.positive_finite(period, "period")
        self._cutoff = _validate.positive_finite(cutoff_hz, "cutoff_hz")
        self._alpha = 1.0 - np.exp(-2.0 * np.pi * self._cutoff * self._period)
        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        # State: [p_prev (3), v_filtered (3)].
        self._state_index = self.DeclareDiscreteState(6)
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._Update)
        self.DeclareVectorOutputPort("v_WT_estimated", 3, self.CalcVelocity,
                                     prerequisites_of_calc={self.xd_ticket()})

    @property
    def alpha(self) -> float:
        """The filter coefficient alpha [-]."""
        return self._alpha

    def _Initialize(self, context, discrete_state):
        p = np.asarray(self._p_port.Eval(context), dtype=float)
        x = np.zeros(6)
        if np.all(np.isfinite(p)):
            x[:3] = p
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

    def _Update(self, context, discrete_state):
        x = context.get_discrete_state(self._state_index).get_value().copy()
        p = np.asarray(self._p_port.Eval(context), dtype=float)
        if np.all(np.isfinite(p)):
            v_raw = (p - x[:3]) / self._period
            x[3:] += self._alpha * (v_raw - x[3:])
            x[:3] = p
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)

    def CalcVelocity(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._state_index).get_value()[3:])
