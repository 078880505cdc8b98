"""A live correction shown: the corrected stretch drawn in Meshcat, what the release did told.

:class:`CorrectionDisplay` draws the tip's path while a correcting grasp
holds it (the teleop's ``refining``; :mod:`drake_flowfield.robot.live`) and,
once the :class:`~drake_flowfield.robot.systems.refiner.SkillRefiner` has
taken the release, colours it by what the release did (a correction, or a
pull that left the skill as it was) and tells it in one line
(:func:`correction_message`).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import Meshcat, Rgba
from pydrake.systems.framework import LeafSystem

from drake_flowfield import _validate

__all__ = ["CORRECTION_COLORS", "CorrectionDisplay", "correction_message"]

#: The drawn path's colour while it is recorded, and after a correction, a pull or a refusal.
CORRECTION_COLORS = {"recording": Rgba(0.95, 0.55, 0.0, 1.0),
                     "correction": Rgba(0.0, 0.7, 0.3, 1.0),
                     "pull": Rgba(0.5, 0.5, 0.5, 1.0),
                     "refused": Rgba(0.5, 0.5, 0.5, 1.0)}
#: The outcomes in the order of the display's ``outcome`` state (0 while recording).
_OUTCOMES = ("recording", "correction", "pull", "refused")


def correction_message(entry: dict) -> str:
    """One line on what a release did: ``entry`` as
    :meth:`~drake_flowfield.robot.systems.refiner.SkillRefiner.corrections` lists it (kind,
    skill, arc fractions, max_shift [m], t [s], message)."""
    t0, t1 = entry["t"]
    when = f"grasp {t0:.2f}-{t1:.2f} s"
    if entry["kind"] == "correction":
        a, b = entry["arc"]
        return (f"corrected {entry['skill']} over arc {a:.2f}-{b:.2f}, up to "
                f"{1e3 * entry['max_shift']:.1f} mm ({when}); the run goes on with it")
    if entry["kind"] == "pull":
        return (f"a pull, not a correction ({when}): the grasp left the skill's region; the "
                "skill is unchanged")
    return f"correction refused ({when}): {entry['message']}"


class CorrectionDisplay(LeafSystem):
    """Draws each correcting grasp's tip path in Meshcat and tells what its release did.

    .. pydrake_system::

        name: CorrectionDisplay
        input_ports:
        - p_WT
        - refining
        - corrections

    Every ``period`` a discrete update reads the inputs into its discrete
    state (named groups: ``path`` (3 max_points) [m] and ``count``, the
    current grasp's recorded tip positions; ``grasps``, how many correcting
    grasps began; ``outcome``, the index of the path's colour key in
    :data:`CORRECTION_COLORS`, recording first; ``told``, how many of the
    refiner's entries were told; ``was``, ``refining`` at the last update):

    - when ``corrections`` holds an entry not yet told (the refiner took the
      last path's release), that path is drawn again in the outcome's colour
      (green: a correction; grey: a pull or a refusal, the skill unchanged)
      and ``on_message`` is told :func:`correction_message`;
    - while ``refining`` is 1 the tip position is appended (a rise starts a
      new path, the grasp's number ``grasps``) and the path is drawn,
      orange, as ``<prefix>/<grasps>``.

    Like the teleop's, these side effects on Meshcat are made from the
    update, where what is drawn changes; nothing else is kept outside the
    Context.

    Input ports
    -----------
    p_WT : (3,) tip position, world frame [m].
    refining : (1,) 1.0 while a correcting grasp holds the tip (the teleop's).
    corrections : (abstract) tuple of dict, a SkillRefiner's ``corrections``.

    Parameters
    ----------
    meshcat : Meshcat
    period : float, default=0.05
        Update (and drawing) period [s].
    max_points : int, default=1200
        The longest path drawn (1200 at 0.05 s: a minute); the tip is not
        recorded beyond it.
    prefix : str, default="/live/corrections"
        Meshcat path of the drawn paths.
    on_message : callable, optional
        Told of each release's outcome (one line).
    """

    def __init__(self, meshcat: Meshcat, *, period=0.05, max_points=1200,
                 prefix="/live/corrections", on_message=None):
        super().__init__()
        self._meshcat = meshcat
        self._period = _validate.positive_finite(period, "period")
        self._n = _validate.integer(max_points, "max_points", minimum=2)
        self._prefix = prefix
        self._notify = on_message or (lambda text: None)
        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._refining_port = self.DeclareVectorInputPort("refining", 1)
        self._corrections_port = self.DeclareAbstractInputPort("corrections", Value(()))
        self._path = self.DeclareDiscreteState(np.zeros(3 * self._n))
        self._state = {name: self.DeclareDiscreteState(1)
                       for name in ("count", "grasps", "outcome", "told", "was")}
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.Update)

    def Update(self, context, discrete_state):
        """Colour and tell each release's outcome; record and draw the tip while refining."""
        x = {name: int(context.get_discrete_state(index).GetAtIndex(0))
             for name, index in self._state.items()}
        path = context.get_discrete_state(self._path).get_value()
        entries = self._corrections_port.Eval(context)
        if len(entries) > x["told"]:                    # the last path's release was taken
            for entry in entries[x["told"]:]:
                self._notify(correction_message(entry))
            x["outcome"] = _OUTCOMES.index(entries[-1]["kind"])
            x["told"] = len(entries)
            self._Draw(x, path)
        on = bool(self._refining_port.Eval(context)[0] > 0.5)
        if on and not x["was"]:
            x.update(count=0, grasps=x["grasps"] + 1, outcome=0)
        p = self._p_port.Eval(context)
        if on and x["count"] < self._n and np.all(np.isfinite(p)):
            path = path.copy()
            path[3 * x["count"]:3 * x["count"] + 3] = p
            x["count"] += 1
            discrete_state.get_mutable_vector(self._path).SetFromVector(path)
            self._Draw(x, path)
        x["was"] = int(on)
        for name, index in self._state.items():
            discrete_state.get_mutable_vector(index).SetAtIndex(0, float(x[name]))

    def _Draw(self, x, path):
        """Draw grasp ``x["grasps"]``'s path (its first ``x["count"]`` points) in the colour of
        ``x["outcome"]``."""
        if x["count"] >= 2 and x["grasps"] > 0:
            points = np.ascontiguousarray(path[:3 * x["count"]].reshape(-1, 3).T)
            self._meshcat.SetLine(f"{self._prefix}/{x['grasps']}", points, 4.0,
                                  CORRECTION_COLORS[_OUTCOMES[x["outcome"]]])

    def drawn(self, root_context) -> dict:
        """What is drawn now, in the diagram's ``root_context``: ``grasps`` (correcting
        grasps begun), ``outcome`` (the last path's colour key), ``path`` (count, 3) [m]."""
        context = self.GetMyContextFromRoot(root_context)
        count = int(context.get_discrete_state(self._state["count"]).GetAtIndex(0))
        return {"grasps": int(context.get_discrete_state(self._state["grasps"]).GetAtIndex(0)),
                "outcome": _OUTCOMES[int(context.get_discrete_state(
                    self._state["outcome"]).GetAtIndex(0))],
                "path": context.get_discrete_state(self._path).get_value()[
                    :3 * count].reshape(-1, 3).copy()}
