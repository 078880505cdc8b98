"""The law of a hand that holds a point of the arm: a spring-damper from the hand to the point.

One law for the scripted grasps (:class:`~drake_flowfield.robot.systems.GraspSegment`)
and the live hand (:class:`~drake_flowfield.robot.systems.LiveHand`). numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hand_force"]


def hand_force(p_hand, v_hand, p_WH, v_WH, K_h, D_h, f_max=None) -> np.ndarray:
    """The force of a hand that holds the point H: a spring-damper to the hand.

    ``F_W = K_h (p_hand - p_WH) + D_h (v_hand - v_WH)``, scaled down to
    ``f_max`` in magnitude if that bound is given. The one hand law of the
    scripted hand (:class:`~drake_flowfield.robot.systems.GraspSegment`) and of the
    live hand (:class:`~drake_flowfield.robot.systems.LiveHand`).

    Parameters
    ----------
    p_hand, v_hand : array, shape (3,)
        The hand's position [m] and velocity [m/s], world frame.
    p_WH, v_WH : array, shape (3,)
        The grasped point's position [m] and velocity [m/s], world frame.
    K_h : float
        Hand stiffness [N/m].
    D_h : float
        Hand damping [N s/m].
    f_max : float, optional
        Bound on the force's magnitude [N]; None: no bound.

    Returns
    -------
    ndarray, shape (3,)
        The force on H in the world frame [N].
    """
    F = K_h * (np.asarray(p_hand) - p_WH) + D_h * (np.asarray(v_hand) - v_WH)
    if f_max is not None:
        norm = np.linalg.norm(F)
        if norm > f_max:
            F = F * (f_max / norm)
    return F
