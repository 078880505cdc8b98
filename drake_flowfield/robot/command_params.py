"""The frozen parameters of the desired motion's laws: the leashes, the drag, the periods."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_flowfield import _validate
from drake_flowfield.learning.safety import DEFAULT_KNEE

__all__ = ["CommandParams", "DragParams", "LeashParams", "N_PARAMS"]


@dataclasses.dataclass(frozen=True)
class LeashParams:
    """The leashes of the desired position and of the reference (docs/method.md, section 11).

    Parameters
    ----------
    leash : float, default=0.003
        The largest distance [m] of the desired position's anchor from the
        measured tip (0: the paper's eq. (7), anchored on the tip). At the
        WAM's 1500 N/m the stiffness then pulls the tip back to its anchor
        with at most ``K (leash + h |v_d|)``.
    reference_leash : float, default=0.015
        The largest distance [m] of the reference (where the field is
        evaluated) from the tip; at most ``leash``: the reference is the
        desired position itself.
    reference_memory : float, default=1.0
        [s] (> 0): while the tip is held more than ``leash`` off a reference
        that is not fully active (at a region's edge), or the presented speed
        is above the knee, the reference leash shrinks to the leash at a
        constant rate over this time, and grows back at that rate otherwise.
    speed_knee : float, default=DEFAULT_KNEE (0.8)
        Under a speed bound m the leash is whole up to a presented speed of
        ``speed_knee m`` and shrinks linearly to 0 at m: the knee of the
        bound, the one a BoundedField saturates above
        (:data:`drake_flowfield.learning.safety.DEFAULT_KNEE`; a
        FlowFieldSource takes its field's).
    knee_time : float, default=0.2
        The least time [s] over which the leash's factor swings from 1 to 0.
    """

    leash: float = 0.003
    reference_leash: float = 0.015
    reference_memory: float = 1.0
    speed_knee: float = DEFAULT_KNEE
    knee_time: float = 0.2

    def __post_init__(self):
        _validate.nonnegative_finite(self.leash, "leash")
        _validate.nonnegative_finite(self.reference_leash, "reference_leash")
        _validate.positive_finite(self.reference_memory, "reference_memory")
        if not 0.0 < _validate.positive_finite(self.speed_knee, "speed_knee") < 1.0:
            raise _validate.InputError(f"speed_knee: must be in (0, 1), got {self.speed_knee}")
        _validate.positive_finite(self.knee_time, "knee_time")

    @property
    def separate(self) -> bool:
        """Whether the reference is kept apart from the desired position."""
        return self.leash > 0 and self.reference_leash > self.leash

    @property
    def effective_reference_leash(self) -> float:
        """The reference leash [m] in force: the leash where the reference is not apart."""
        return self.reference_leash if self.separate else self.leash


@dataclasses.dataclass(frozen=True)
class DragParams:
    """How hard the tip drags its reference (:func:`drag`).

    Parameters
    ----------
    onset : float, default=0.8
        Where the drag begins, as a fraction of the reference leash: a push
        that moves the tip less than this off the reference drags nothing.
    speed : float, default=0.02
        The speed [m/s] of the tip away from the reference at which it drags
        fully; a tip held back or catching up drags nothing.
    time : float, default=0.05
        The least time [s] over which the drag output swings by 1, so the
        damping it releases changes over at least this time.
    """

    onset: float = 0.8
    speed: float = 0.02
    time: float = 0.05

    def __post_init__(self):
        if not 0.0 <= _validate.nonnegative_finite(self.onset, "drag onset") < 1.0:
            raise _validate.InputError(f"drag onset: must be in [0, 1), got {self.onset}")
        _validate.positive_finite(self.speed, "drag speed")
        _validate.positive_finite(self.time, "drag time")


#: The length of :meth:`CommandParams.vector`.
N_PARAMS = 12


@dataclasses.dataclass(frozen=True)
class CommandParams:
    """Everything the governor's step reads besides its state and inputs.

    ``period`` is the field period dt [s], ``anchor_period`` h [s] (dt
    divided by a whole number), ``max_speed`` the bound on the presented
    speed [m/s] (None: none).
    """

    period: float
    anchor_period: float
    max_speed: float = None
    leash: LeashParams = LeashParams()
    drag: DragParams = DragParams()

    def vector(self) -> np.ndarray:
        """(N_PARAMS,) the kernels' parameter vector."""
        L, D = self.leash, self.drag
        return np.array([self.period, self.anchor_period,
                         0.0 if self.max_speed is None else self.max_speed,
                         L.leash, L.effective_reference_leash, L.reference_memory,
                         L.speed_knee, L.knee_time, D.onset, D.speed, D.time,
                         1.0 if L.separate else 0.0])
