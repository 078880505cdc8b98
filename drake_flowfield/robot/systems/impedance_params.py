"""The impedance controller's parameters, checked: gains, free space, energy tank.

:class:`ImpedanceGains` (the law's K and D), :class:`FreeSpace` (how the arm
feels where no skill is active) and :class:`EnergyTank` (what the driving
part of the command may inject), each a frozen dataclass validated at
construction (a bad value is an :class:`~drake_flowfield._validate.InputError`
naming it). docs/method.md, sections 6 and 11.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_flowfield import _validate
from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["EnergyTank", "FreeSpace", "ImpedanceGains", "with_translational_gains"]


@dataclass(frozen=True)
class ImpedanceGains:
    """The controller's gains, checked: symmetric positive definite (3, 3) blocks and rates.

    Attributes
    ----------
    K_trans, D_trans : ndarray, shape (3, 3)
        Translational stiffness [N/m] and damping [N s/m], world frame.
    K_rot, D_rot : ndarray, shape (3, 3)
        Rotational stiffness [N m/rad] and damping [N m s/rad], tip frame T.
    damping_ratio : float
        > 0: critical damping of that ratio replaces D (0: the constant D).
    null_damping : float
        Null-space damping rate [1/s].
    singular_damping : float
        Damping of the normalised eigenvalues of ``J M^-1 J^T``.
    """

    K_trans: np.ndarray
    D_trans: np.ndarray
    K_rot: np.ndarray
    D_rot: np.ndarray
    damping_ratio: float
    null_damping: float
    singular_damping: float

    @classmethod
    def checked(cls, K_trans, D_trans, K_rot, D_rot, damping_ratio, null_damping,
                singular_damping) -> "ImpedanceGains":
        """The gains from the controller's arguments (``damping_ratio=None``: constant D)."""
        return cls(
            K_trans=_validate.spd_matrix(K_trans, "K_trans", 3),
            D_trans=_validate.spd_matrix(D_trans, "D_trans", 3),
            K_rot=_validate.spd_matrix(K_rot, "K_rot", 3),
            D_rot=_validate.spd_matrix(D_rot, "D_rot", 3),
            damping_ratio=0.0 if damping_ratio is None else
            _validate.positive_finite(damping_ratio, "damping_ratio"),
            null_damping=_validate.nonnegative_finite(null_damping, "null_damping"),
            singular_damping=_validate.nonnegative_finite(singular_damping, "singular_damping"))

    def stacked(self, task: str) -> np.ndarray:
        """``[K_T D_T]`` (m, 2m): rotational rows (tip frame) over translational.

        m = 6 for ``task="pose"``, 3 for ``"position"``; applied to ``[e; dV]`` at once.
        """
        if task == "pose":
            Z = np.zeros((3, 3))
            K_T = np.block([[self.K_rot, Z], [Z, self.K_trans]])
            D_T = np.block([[self.D_rot, Z], [Z, self.D_trans]])
        else:
            K_T, D_T = self.K_trans, self.D_trans
        return np.hstack([K_T, D_T])


@dataclass(frozen=True)
class FreeSpace:
    """How the arm feels where no skill is active (docs/method.md, section 11).

    The translational stiffness and damping are scheduled by the field's
    activation a in [0, 1] (the ``activation`` input, a FlowFieldSource's
    output): ``K(a) = a K_trans`` and
    ``D(a) = a D_trans + (1 - a) (damping + friction tanh(s / friction_speed) / s) I``
    with ``s = |v_WT - v_WT_desired|``. Orientation hold and null-space
    damping are not scheduled.

    Attributes
    ----------
    damping : float, default=15.0
        Free-space translational damping [N s/m] (>= 0): light enough that a
        hand moves the arm freely outside the regions (docs/method.md,
        section 11).
    friction : float, default=1.0
        Smooth Coulomb-like friction [N] (>= 0): at most ``friction`` while
        the tip moves, a damping ``friction / friction_speed`` as it comes to
        rest, so a coasting tip stops, in the heavy directions of the arm
        too (the simulated WAM has no joint friction of its own).
    friction_speed : float, default=0.005
        Speed [m/s] (> 0) below which the friction acts as a damping.
    """

    damping: float = 15.0
    friction: float = 1.0
    friction_speed: float = 0.005

    def __post_init__(self):
        object.__setattr__(self, "damping",
                           _validate.nonnegative_finite(self.damping, "free_space.damping"))
        object.__setattr__(self, "friction",
                           _validate.nonnegative_finite(self.friction, "free_space.friction"))
        object.__setattr__(self, "friction_speed", _validate.positive_finite(
            self.friction_speed, "free_space.friction_speed"))

    @classmethod
    def of(cls, value, name="free_space") -> "FreeSpace":
        """A FreeSpace from a FreeSpace, a dict of its fields or None (the default)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {f for f in cls.__dataclass_fields__}
            if unknown:
                raise _validate.InputError(f"{name}: unknown keys {sorted(unknown)}")
            return cls(**value)
        raise _validate.InputError(f"{name}: expected a FreeSpace or a dict of its fields, "
                                   f"got {value!r}")


@dataclass(frozen=True)
class EnergyTank:
    """An energy tank bounding what the driving part of the command injects (Kronander and
    Billard, RA-L 2016; docs/method.md, section 11).

    The command splits into a dissipative part (the damping and the
    null-space damping, which take energy out of the arm) and a driving part
    (everything else but gravity compensation: the field's desired velocity
    and acceleration, the stiffness on its moving anchor, the inertia
    shaping, the orientation hold). The driving part is multiplied by
    :func:`~drake_flowfield.robot._law_kernel.tank_gate`'s beta, which
    closes as the tank empties. The tank holds ``level`` [J] and is debited
    by the controller's net power ``P = (tau + tau_g) . v``::

        level(t + h) = min(capacity, level(t) - h P)

    so the damping's dissipation refills it and the driving part spends it:
    the net energy the controller injects over any interval is at most the
    tank's level at its start, at most ``capacity``.

    Attributes
    ----------
    capacity : float, default=2.0
        [J], > 0: the most the controller can inject net at any time (the
        kinetic energy ``Lambda |v|^2 / 2`` of the tip at the fastest speed it
        may reach from rest).
    initial : float, optional
        Initial level [J], in [0, capacity]; default the capacity.
    level_band : float, default=0.5
        Fraction of the capacity over which the gate closes as the tank
        empties (smoothly; 0: a switch at empty).
    enabled : bool, default=True
        False: the gate stays open (the accounting is still done, as a
        diagnostic: the level a tank would have had).
    """

    capacity: float = 2.0
    initial: float | None = None
    level_band: float = 0.5
    enabled: bool = True

    def __post_init__(self):
        capacity = _validate.positive_finite(self.capacity, "energy_tank.capacity")
        initial = capacity if self.initial is None else \
            _validate.nonnegative_finite(self.initial, "energy_tank.initial")
        if initial > capacity:
            raise _validate.InputError(f"energy_tank.initial: {initial} J exceeds the "
                                       f"capacity {capacity} J")
        band = _validate.nonnegative_finite(self.level_band, "energy_tank.level_band")
        if band > 1.0:
            raise _validate.InputError(f"energy_tank.level_band: a fraction of the capacity in "
                                       f"[0, 1], got {band}")
        for name, value in (("capacity", capacity), ("initial", initial), ("level_band", band),
                            ("enabled", bool(self.enabled))):
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, value, name="energy_tank") -> "EnergyTank":
        """An EnergyTank from an EnergyTank, a dict of its fields, True (the default) or
        False / None (disabled)."""
        if isinstance(value, cls):
            return value
        if value is True:
            return cls()
        if value is False or value is None:
            return cls(enabled=False)
        if isinstance(value, dict):
            unknown = set(value) - {f for f in cls.__dataclass_fields__}
            if unknown:
                raise _validate.InputError(f"{name}: unknown keys {sorted(unknown)}")
            return cls(**value)
        raise _validate.InputError(f"{name}: expected an EnergyTank, a dict of its fields, "
                                   f"True or False, got {value!r}")


def with_translational_gains(KD, K, D):
    """``[K_T D_T]`` (m, 2m) with the translational stiffness K and damping D (3, 3) [N/m],
    [N s/m] in its translational block; None if either is not finite, not symmetric or not
    positive definite."""
    for G in (K, D):
        if not all_finite(G) or not np.allclose(G, G.T, rtol=1e-9, atol=1e-9):
            return None
        try:
            np.linalg.cholesky(G)
        except np.linalg.LinAlgError:
            return None
    m = KD.shape[0]
    KD = KD.copy()
    KD[m - 3:, m - 3:m] = K
    KD[m - 3:, 2 * m - 3:] = D
    return KD
