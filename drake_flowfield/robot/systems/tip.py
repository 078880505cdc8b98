"""Tip state: exact tip kinematics from the plant state, and a sampled velocity estimator."""

from __future__ import annotations


import numpy as np
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["TipStateSource", "TipVelocityEstimator"]


def _point3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite (3,) array, got {value!r}")
    return arr


class TipStateSource(LeafSystem):
    """Position and velocity of a point fixed on a frame of the plant (exact kinematics).

    The point T is ``p_FT`` in frame F (the tool-tip frame by default, with
    ``p_FT = 0``; any frame, e.g. an elbow link's, for a push on the elbow).

    Input ports
    -----------
    state : (nq + nv,) the full plant state [q; v] (``plant.get_state_output_port()``).

    Output ports
    ------------
    p_WT : (3,) position of T in the world frame [m].
    v_WT : (3,) translational velocity of T in the world frame [m/s].

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
        The plant; this system keeps a context of its own.
    frame : Frame or str
        Frame F (a frame of ``plant``, or its name).
    p_FT : array, shape (3,), default zeros
        The point T in frame F [m].
    """

    def __init__(self, plant, frame, p_FT=(0.0, 0.0, 0.0)):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant: must be finalized")
        if isinstance(frame, str):
            if not plant.HasFrameNamed(frame):
                raise ValueError(f"frame: the plant has no frame named {frame!r}")
            frame = plant.GetFrameByName(frame)
        if not isinstance(frame, Frame):
            raise ValueError(f"frame: expected a Frame or a frame name, got {frame!r}")
        self._plant = plant
        self._frame = frame
        self._p_FT = _point3(p_FT, "p_FT")
        self._at_origin = not np.any(self._p_FT)
        self._plant_context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        self._p_port = self.DeclareVectorOutputPort(
            "p_WT", 3, self.CalcPosition,
            prerequisites_of_calc={self.input_port_ticket(self._state_port.get_index())})
        self._v_port = self.DeclareVectorOutputPort(
            "v_WT", 3, self.CalcVelocity,
            prerequisites_of_calc={self.input_port_ticket(self._state_port.get_index())})

    @property
    def frame(self):
        return self._frame

    def _SetState(self, context) -> bool:
        """Copy the state into the private plant context; False if it is not finite."""
        x = self._state_port.Eval(context)
        if not all_finite(x):
            # Drake refuses a non-finite state; report NaN so downstream systems
            # (FlowFieldSource, HumanForceScript) take their fail-safe path.
            return False
        self._plant.SetPositionsAndVelocities(self._plant_context, x)
        return True

    def CalcPosition(self, context, output: BasicVector):
        if not self._SetState(context):
            output.SetFromVector(np.full(3, np.nan))
            return
        p = self._plant.CalcPointsPositions(self._plant_context, self._frame,
                                            self._p_FT, self._world)
        output.SetFromVector(p.reshape(3))

    def CalcVelocity(self, context, output: BasicVector):
        if not self._SetState(context):
            output.SetFromVector(np.full(3, np.nan))
            return
        if self._at_origin:   # the frame's own origin: one kinematics call
            output.SetFromVector(
                self._frame.CalcSpatialVelocityInWorld(self._plant_context).translational())
            return
        Jv = self._plant.CalcJacobianTranslationalVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._frame, self._p_FT,
            self._world, self._world)
        output.SetFromVector(Jv @ self._plant.GetVelocities(self._plant_context))


class TipVelocityEstimator(LeafSystem):
    """Tip velocity from sampled positions, as on the real arm (section IV.A).

    Every ``period`` it samples ``p_WT``, takes the backward difference
    ``v_raw = (p_k - p_{k-1}) / period`` and low-pass filters it with a
    first-order filter of cutoff ``cutoff_hz``::

        v_k = v_{k-1} + alpha (v_raw - v_{k-1}),   alpha = 1 - exp(-2 pi f_c T)

    (the exact discretisation of ``tau dv/dt = v_raw - v`` with
    ``tau = 1 / (2 pi f_c)`` for a piecewise-constant input). The estimate lags
    the true velocity by about ``T / 2 + tau`` for slow signals; a constant
    velocity is reproduced exactly in steady state. At initialisation the
    previous sample is the current position and the estimate is zero.
    Non-finite samples are skipped (the estimate is held).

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
        for name, val in (("period", period), ("cutoff_hz", cutoff_hz)):
            if not (isinstance(val, (int, float, np.floating)) and np.isfinite(val) and val > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {val!r}")
        self._period = float(period)
        self._cutoff = float(cutoff_hz)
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
