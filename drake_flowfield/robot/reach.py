"""Where an arm reaches with its tip frame held as in the drawing postures (pen along W's +x).

A point is reachable when :func:`~drake_flowfield.robot.ik.SolveTipIK` puts
the tip frame there with the orientation :data:`~drake_flowfield.robot.arm.R_WT_PEN_FORWARD`
and every joint at least :data:`JOINT_MARGIN` inside its limits (a solution
pinned at a limit leaves the impedance controller no room to follow the
skill: the arm stalls there). The points of a path are solved in order, each
from the last solution (then from the drawing posture), as the arm follows
it.

:func:`reach_box` scans from the drawing posture's tip along each world axis
in steps of :data:`BOX_STEP` until the first unreachable point: the box it
bounds is where a skill can be placed (the axes through the drawing point,
not a proof that all of the box is reachable). :func:`check_reach` refuses,
naming the first unreachable point and that box, a skill the arm cannot
follow.
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_flowfield._validate import InputError
from drake_flowfield.robot.arm import R_WT_PEN_FORWARD, AddArm, TipIKError, arm_limits
from drake_flowfield.robot.ik import SolveTipIK, drawing_posture

__all__ = ["BOX_STEP", "JOINT_MARGIN", "ReachModel", "check_reach", "reach_box",
           "skill_points"]

#: Least distance of every joint to its limits at a reachable point [rad].
JOINT_MARGIN = 0.05
#: Step of the scan of :func:`reach_box` [m].
BOX_STEP = 0.01
#: Furthest the scan goes from the drawing point along an axis [m].
_BOX_SPAN = 1.5


class ReachModel:
    """One arm's plant, its limits and its drawing posture, for repeated reach checks."""

    def __init__(self, model, tip_frame: str):
        self.plant = MultibodyPlant(0.0)
        instance = AddArm(self.plant, model)
        self.plant.Finalize()
        if not self.plant.HasFrameNamed(tip_frame, instance):
            raise InputError(f"tip_frame: the model has no frame named {tip_frame!r}")
        self.context = self.plant.CreateDefaultContext()
        self.frame = self.plant.GetFrameByName(tip_frame, instance)
        limits = arm_limits(self.plant, instance)
        self.lower, self.upper = np.asarray(limits.q_lower), np.asarray(limits.q_upper)
        self.names = limits.joint_names
        self.q_draw = drawing_posture(model, self.plant.num_positions(instance))
        self.plant.SetPositions(self.context, instance, self.q_draw)
        self.p_draw = self.frame.CalcPoseInWorld(self.context).translation().copy()

    def solve(self, p_WT, q_guess=None):
        """Joint angles (n,) [rad] that hold the tip at ``p_WT`` (3,) [m] pen-forward with
        every joint :data:`JOINT_MARGIN` inside its limits, or None."""
        for guess in ([q_guess] if q_guess is not None else []) + [self.q_draw]:
            try:
                q = SolveTipIK(self.plant, self.context, self.frame, p_WT, R_WT_PEN_FORWARD,
                               q_guess=guess)
            except TipIKError:
                continue
            if np.all(q >= self.lower + JOINT_MARGIN) and np.all(q <= self.upper - JOINT_MARGIN):
                return q
        return None


@functools.lru_cache(maxsize=8)
def _box(model, tip_frame: str):
    arm = ReachModel(model, tip_frame)
    lo, hi = arm.p_draw.copy(), arm.p_draw.copy()
    for axis in range(3):
        for sign, bound in ((-1.0, lo), (1.0, hi)):
            q = arm.q_draw
            for k in range(1, int(_BOX_SPAN / BOX_STEP) + 1):
                p = arm.p_draw.copy()
                p[axis] += sign * k * BOX_STEP
                q = arm.solve(p, q)
                if q is None:
                    break
                bound[axis] = p[axis]
    return tuple(lo), tuple(hi), tuple(arm.p_draw)


def reach_box(model, tip_frame: str):
    """The box where ``model`` reaches pen-forward, scanned along the axes through its drawing
    point (module docstring).

    Returns
    -------
    lo, hi : ndarray, shape (3,)
        Its corners in W [m].
    center : ndarray, shape (3,)
        The drawing posture's tip position in W [m].
    """
    lo, hi, center = _box(str(model), tip_frame)
    return np.array(lo), np.array(hi), np.array(center)


def skill_points(field, skill: int = 0):
    """The points of a skill that are checked: its start, its component means along the
    path, its end (rows of NaN left out), with a label each.

    Returns
    -------
    points : ndarray, shape (n, 3)
    labels : list of str
    """
    mine = np.flatnonzero(np.asarray(field.component_skill_) == skill)
    rows = [("start", field.start_points_[skill])]
    rows += [(f"component {int(k)}", field.means_[k]) for k in mine]
    rows.append(("end", field.end_points_[skill]))
    rows = [(label, np.asarray(p, float)) for label, p in rows if np.all(np.isfinite(p))]
    return np.array([p for _, p in rows]), [label for label, _ in rows]


def _box_text(model, tip_frame):
    lo, hi, _ = reach_box(model, tip_frame)
    return ", ".join(f"{c} {a:.2f}..{b:.2f}" for c, a, b in zip("xyz", lo, hi)) + " m"


def check_reach(points, labels, model, tip_frame: str, what: str = "skill"):
    """Refuse points the arm cannot hold pen-forward (module docstring), in one line naming
    the first one and the reachable box.

    Parameters
    ----------
    points : array, shape (n, 3)
        In W [m], in the order the arm passes them.
    labels : sequence of str
        What each point is (``"start"``, ``"component 3"``, ...).
    model, tip_frame :
        The arm (URL or path, and its tip frame's name).
    what : str
        What the points belong to, for the message (e.g. ``"skill 'A' (a.json)"``).

    Raises
    ------
    InputError
        At the first unreachable point.
    """
    arm = ReachModel(model, tip_frame)
    q = None
    for p, label in zip(np.asarray(points, float), labels):
        q = arm.solve(p, q)
        if q is None:
            raise InputError(
                f"{what}: the arm cannot hold its tip at the {label} "
                f"{np.round(p, 3).tolist()} m with the pen along +x and every joint "
                f"{JOINT_MARGIN:g} rad inside its limits; it reaches {_box_text(model, tip_frame)} "
                "(along the axes through its drawing point): move the demonstrations there")
