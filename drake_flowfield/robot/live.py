"""A person in the loop through Meshcat: the hand's controls and what is drawn live.

:class:`MeshcatHandTeleop` reads the browser's controls (three sliders for
the hand's target, with keys; Grasp, Release, Correct and Stop buttons; a
gamepad where one is connected) and watches the browser's connection: with no
browser connected the hand lets go. Its ``command`` output drives a
:class:`~drake_flowfield.robot.systems.LiveHand`. :class:`LiveDisplay` draws
the hand, its target and the tip's trail and shows the weights' sum and the
commanded speed; :func:`draw_skills` draws the demonstrations and the
regions once.

Meshcat is the one that ships with Drake (``pydrake.geometry.Meshcat``);
everything here is a side effect on it, made from discrete-update events
(the controls: what they read is state) and publish events (the drawing,
which only observes).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Ellipsoid, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_flowfield import _validate

__all__ = ["BUTTONS", "SLIDERS", "READOUTS", "MeshcatHandTeleop", "LiveDisplay", "draw_skills",
           "region_axes"]

#: The target sliders: (name, world axis, decrement key, increment key). Keys are
#: JavaScript key codes; each press moves the slider by its step. x points into the
#: board, y to the left and z up, as a writer facing the board sees them.
SLIDERS = (("hand x [m]", 0, "KeyS", "KeyW"),
           ("hand y [m]", 1, "ArrowRight", "ArrowLeft"),
           ("hand z [m]", 2, "ArrowDown", "ArrowUp"))
#: The buttons: (name, key).
BUTTONS = {"grasp": ("Grasp (G)", "KeyG"), "release": ("Release (R)", "KeyR"),
           "correct": ("Correct (C)", "KeyC"), "stop": ("Stop", "")}
#: Read-only sliders that show values (a user's drag is overwritten at the next update).
READOUTS = {"weights": ("sum of weights", 0.0, 2.0),
            "speed": ("speed cmd [m/s]", 0.0, 0.5)}
#: A gamepad's (standard mapping) buttons: grasp, release, correct.
GAMEPAD_GRASP, GAMEPAD_RELEASE, GAMEPAD_CORRECT = 0, 1, 2
#: The gamepad's buttons by the teleop's names.
_PAD = {"grasp": GAMEPAD_GRASP, "release": GAMEPAD_RELEASE, "correct": GAMEPAD_CORRECT}


class MeshcatHandTeleop(LeafSystem):
    """The live hand's command from the Meshcat controls; Correct; Stop; the connection watch.

    .. pydrake_system::

        name: MeshcatHandTeleop
        input_ports:
        - p_WH
        output_ports:
        - command
        - refining
        - stop

    Every ``period`` it reads the controls into its discrete state, in named
    groups: ``target`` (3) [m], ``sliders`` (3) [m] (their values last seen),
    ``grasp``, ``armed``, ``refining``, ``stop`` (flags), the click count of
    each button and the gamepad's buttons last seen (``clicks_<button>``,
    ``pad_<button>``):

    - the target [m] (world frame) follows the sliders (keys move them by
      one step): an axis whose slider moved takes the slider's value; a
      gamepad's left stick moves y and z, its right stick x, at up to
      ``gamepad_speed``, and the sliders show it, rounded to their step;
    - Grasp (a click, its key, or gamepad button 0) sets grasp and moves the
      target (and the sliders) to the grasped point ``p_WH``, so that the
      hand closes on the point where it is and moves on from there (a Grasp
      while holding closes it again where it is: a new grasp); Release
      (or button 1) clears grasp;
    - Correct (or button 2) arms the next grasp: the grasp that starts
      after it sets ``refining`` (and disarms) until its release, so the
      skill it guides is refined then (a SkillRefiner's ``refining``
      input); the grasp after that is a plain one again;
    - Stop raises ``stop`` (the caller ends the simulation);
    - with no browser connected (Meshcat's ``GetNumActiveConnections()`` is
      0) grasp is cleared: a lost connection lets go of the arm (and ends a
      correction).

    ``on_message(text)``, if given, is told of grasps, releases, Correct, a
    lost connection and Stop.

    Input ports
    -----------
    p_WH : (3,) the grasped point's position in the world frame [m].

    Output ports
    ------------
    command : (4,) ``[target (3) [m], grasp]`` for a LiveHand.
    refining : (1,) 1.0 while a grasp made after Correct holds the arm.
    stop : (1,) 1.0 once Stop was pressed.

    Parameters
    ----------
    meshcat : Meshcat
    p_target_initial : array, shape (3,)
        The sliders' initial values [m].
    lower, upper : array, shape (3,)
        The sliders' ranges [m].
    step : float, default=0.005
        Slider (and key) step [m].
    period : float, default=0.02
        How often the controls are read [s].
    gamepad_speed : float, default=0.2
        The target's speed at a full stick [m/s].
    on_message : callable, optional
    """

    def __init__(self, meshcat: Meshcat, p_target_initial, lower, upper, *, step=0.005,
                 period=0.02, gamepad_speed=0.2, on_message=None):
        super().__init__()
        self._meshcat = meshcat
        p0 = _validate.vector(p_target_initial, "p_target_initial", 3)
        lower = _validate.vector(lower, "lower", 3)
        upper = _validate.vector(upper, "upper", 3)
        if not np.all(lower < upper):
            raise _validate.InputError(f"lower, upper: expected lower < upper, got {lower}, "
                                       f"{upper}")
        self._step = _validate.positive_finite(step, "step")
        self._period = _validate.positive_finite(period, "period")
        self._pad_speed = _validate.nonnegative_finite(gamepad_speed, "gamepad_speed")
        self._notify = on_message or (lambda text: None)
        self._lower, self._upper = lower, upper
        for name, axis, down, up in SLIDERS:
            meshcat.AddSlider(name, lower[axis], upper[axis], self._step,
                              float(np.clip(p0[axis], lower[axis], upper[axis])), down, up)
        for name, key in BUTTONS.values():
            meshcat.AddButton(name, key)
        sliders = self._Sliders()
        self._target = self.DeclareDiscreteState(sliders)
        self._sliders = self.DeclareDiscreteState(sliders)
        self._flags = {name: self.DeclareDiscreteState(1)
                       for name in ("grasp", "armed", "refining", "stop")}
        self._clicks = {key: self.DeclareDiscreteState(1) for key in BUTTONS}
        self._pad = {key: self.DeclareDiscreteState(1) for key in _PAD}
        self._p_port = self.DeclareVectorInputPort("p_WH", 3)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.ReadControls)
        self.DeclareVectorOutputPort("command", 4, self.CalcCommand,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareStateOutputPort("refining", self._flags["refining"])
        self.DeclareStateOutputPort("stop", self._flags["stop"])

    def _Sliders(self) -> np.ndarray:
        return np.array([self._meshcat.GetSliderValue(name) for name, *_ in SLIDERS])

    def _SetSliders(self, p) -> np.ndarray:
        """Move the sliders to ``p`` (Meshcat clips to their ranges and rounds to their
        step); their new values."""
        for (name, axis, *_), value in zip(SLIDERS, p):
            self._meshcat.SetSliderValue(name, float(value))
        return self._Sliders()

    def _Gamepad(self, connected):
        """The gamepad's stick motion of the target [m] over one period, and its buttons
        (name -> held); zeros and None without a gamepad or a browser (Meshcat keeps the
        last state a browser sent: a button held then is no press when one connects)."""
        pad = self._meshcat.GetGamepad()
        if pad.index is None or not connected:
            return np.zeros(3), None
        axes = list(pad.axes) + [0.0] * 4
        buttons = list(pad.button_values) + [0.0] * (max(_PAD.values()) + 1)
        stick = np.array([-axes[3], -axes[0], -axes[1]])
        stick[np.abs(stick) < 0.1] = 0.0           # dead zone
        held = {key: buttons[i] > 0.5 for key, i in _PAD.items()}
        return stick * self._pad_speed * self._period, held

    def ReadControls(self, context, discrete_state):
        """Read the controls and the connection into the state."""
        meshcat, t = self._meshcat, context.get_time()

        def get(index):
            return context.get_discrete_state(index).get_value()

        def put(index, value):
            discrete_state.get_mutable_vector(index).SetFromVector(np.atleast_1d(value))
        flag = {name: bool(get(index)[0] > 0.5) for name, index in self._flags.items()}
        pressed = {}
        for key, index in self._clicks.items():
            clicks = meshcat.GetButtonClicks(BUTTONS[key][0])
            pressed[key] = clicks > get(index)[0]
            put(index, clicks)
        connected = meshcat.GetNumActiveConnections() > 0
        motion, held = self._Gamepad(connected)
        for key, index in self._pad.items():          # a gamepad button's press: its edge
            if held is not None:
                pressed[key] = pressed[key] or (held[key] and get(index)[0] < 0.5)
                put(index, float(held[key]))
        # A slider that a person moved gives its axis of the target; the others keep the
        # target's own value, which the sliders show rounded to their step.
        sliders = self._Sliders()
        target = np.where(sliders != get(self._sliders), sliders, get(self._target))
        if np.any(motion):
            target = np.clip(target + motion, self._lower, self._upper)
            sliders = self._SetSliders(target)
        if pressed["correct"]:
            flag["armed"] = True
            self._notify(f"Correct at t = {t:.2f} s: the next grasp corrects the skill")
        if pressed["grasp"]:
            p_WH = self._p_port.Eval(context)
            if np.all(np.isfinite(p_WH)):
                target = np.clip(p_WH, self._lower, self._upper)
                sliders = self._SetSliders(target)
                flag["grasp"] = True
                if flag["armed"]:
                    flag["armed"], flag["refining"] = False, True
                self._notify(f"grasp at t = {t:.2f} s" + (
                    ", a correction: guide the tip along the skill" if flag["refining"]
                    else ""))
        if pressed["release"] and flag["grasp"]:
            flag["grasp"] = False
            self._notify(f"release at t = {t:.2f} s")
        if flag["grasp"] and not connected:
            flag["grasp"] = False
            self._notify(f"no browser connected at t = {t:.2f} s: the hand lets go")
        flag["refining"] = flag["refining"] and flag["grasp"]
        if pressed["stop"] and not flag["stop"]:
            flag["stop"] = True
            self._notify(f"Stop at t = {t:.2f} s")
        put(self._target, target)
        put(self._sliders, sliders)
        for name, index in self._flags.items():
            put(index, float(flag[name]))

    def CalcCommand(self, context, output: BasicVector):
        output.SetFromVector(np.concatenate([
            context.get_discrete_state(self._target).get_value(),
            context.get_discrete_state(self._flags["grasp"]).get_value()]))


#: Colours of the drawing.
HAND_OPEN = Rgba(0.95, 0.75, 0.6, 0.5)
HAND_CLOSED = Rgba(0.95, 0.45, 0.1, 1.0)
TARGET = Rgba(0.2, 0.2, 0.2, 0.6)
TRAIL = Rgba(0.1, 0.4, 0.9, 1.0)
SKILL_COLORS = (Rgba(0.85, 0.2, 0.2, 0.25), Rgba(0.2, 0.65, 0.25, 0.25),
                Rgba(0.55, 0.3, 0.8, 0.25), Rgba(0.9, 0.6, 0.1, 0.25))
DEMO = Rgba(0.55, 0.55, 0.55, 0.8)


class LiveDisplay(LeafSystem):
    """Draws the live hand, its target and the tip's trail, and shows the weights' sum
    and the commanded speed (as read-only sliders), in Meshcat.

    .. pydrake_system::

        name: LiveDisplay
        input_ports:
        - p_WT
        - desired_WT
        - weights
        - p_hand
        - grasping
        - command

    Every ``period`` a discrete update appends the tip position to the
    trail (the last ``trail_points`` positions, discrete state ``[count,
    p (3 trail_points)]``) and a publish event draws. What was last sent to
    Meshcat is remembered only to send nothing that did not change.

    Input ports
    -----------
    p_WT : (3,) tip position, world frame [m].
    desired_WT : (9,) ``[p; v; a]`` desired by the FlowFieldSource.
    weights : (K,) the field's weights.
    p_hand : (3,) the hand's position, world frame [m].
    grasping : (1,) 1.0 while the hand grasps.
    command : (4,) the hand's target [m] and grasp.

    Parameters
    ----------
    meshcat : Meshcat
    n_weights : int
        K, the number of weights.
    period : float, default=0.1
        Drawing period [s].
    trail_points : int, default=600
        Length of the trail (600 at 0.1 s: the last minute).
    prefix : str, default="/live"
        Meshcat path of what is drawn.
    """

    def __init__(self, meshcat: Meshcat, n_weights: int, *, period=0.1, trail_points=600,
                 prefix="/live"):
        super().__init__()
        self._meshcat = meshcat
        self._period = _validate.positive_finite(period, "period")
        self._n = _validate.integer(trail_points, "trail_points", minimum=2)
        self._prefix = prefix
        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._desired_port = self.DeclareVectorInputPort("desired_WT", 9)
        self._weights_port = self.DeclareVectorInputPort("weights", int(n_weights))
        self._hand_port = self.DeclareVectorInputPort("p_hand", 3)
        self._grasping_port = self.DeclareVectorInputPort("grasping", 1)
        self._command_port = self.DeclareVectorInputPort("command", 4)
        self._trail = self.DeclareDiscreteState(np.zeros(1 + 3 * self._n))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.UpdateTrail)
        self.DeclarePeriodicPublishEvent(self._period, 0.0, self.Draw)
        self.DeclareForcedPublishEvent(self.Draw)
        meshcat.SetObject(f"{prefix}/hand/open", Sphere(0.03), HAND_OPEN)
        meshcat.SetObject(f"{prefix}/hand/closed", Sphere(0.03), HAND_CLOSED)
        meshcat.SetObject(f"{prefix}/target", Sphere(0.008), TARGET)
        for name, low, high in READOUTS.values():
            meshcat.AddSlider(name, low, high, 0.001, low)
        self._sent = {}

    def UpdateTrail(self, context, discrete_state):
        x = context.get_discrete_state(self._trail).get_value()
        p = self._p_port.Eval(context)
        if not np.all(np.isfinite(p)):
            return
        count = int(x[0])
        y = x.copy()
        if count < self._n:
            y[1 + 3 * count:4 + 3 * count] = p
            y[0] = count + 1
        else:
            y[1:-3] = x[4:]
            y[-3:] = p
        discrete_state.get_mutable_vector(self._trail).SetFromVector(y)

    def _Send(self, key, value, send, tolerance=0.0):
        """Call ``send(value)`` unless ``value`` is within ``tolerance`` of what was sent."""
        last = self._sent.get(key)
        if last is not None and np.shape(last) == np.shape(value) and \
                np.all(np.abs(np.asarray(last) - value) <= tolerance):
            return
        self._sent[key] = np.array(value, copy=True)
        send(value)

    def Draw(self, context):
        meshcat, prefix = self._meshcat, self._prefix
        x = context.get_discrete_state(self._trail).get_value()
        count = int(x[0])
        if count >= 2:
            points = x[1:1 + 3 * count].reshape(count, 3)
            self._Send("trail", points[-1], lambda p: meshcat.SetLine(
                f"{prefix}/trail", np.ascontiguousarray(points.T), 3.0, TRAIL), 2e-4)
        grasping = bool(self._grasping_port.Eval(context)[0] > 0.5)
        self._Send("grasping", float(grasping), lambda g: (
            meshcat.SetProperty(f"{prefix}/hand/closed", "visible", bool(g)),
            meshcat.SetProperty(f"{prefix}/hand/open", "visible", not g)))
        hand = self._hand_port.Eval(context)
        if np.all(np.isfinite(hand)):
            self._Send("hand", hand, lambda p: meshcat.SetTransform(
                f"{prefix}/hand", RigidTransform(p)), 1e-4)
        target = self._command_port.Eval(context)[:3]
        if np.all(np.isfinite(target)):
            self._Send("target", target, lambda p: meshcat.SetTransform(
                f"{prefix}/target", RigidTransform(p)), 1e-4)
        weights = float(np.sum(self._weights_port.Eval(context)))
        speed = float(np.linalg.norm(self._desired_port.Eval(context)[3:6]))
        for key, value in (("weights", weights), ("speed", speed)):
            name, low, high = READOUTS[key]
            if math.isfinite(value):
                self._Send(key, value, lambda v, name=name, low=low, high=high:
                           meshcat.SetSliderValue(name, min(max(v, low), high)), 5e-4)
        return EventStatus.Succeeded()


def region_axes(covariance, sd: float = 2.0):
    """The semi-axes [m] and the proper rotation (3, 3) of the ellipsoid ``sd`` standard
    deviations wide of a (3, 3) covariance [m^2] (the axes are the rotation's columns)."""
    values, vectors = np.linalg.eigh(np.asarray(covariance, dtype=float))
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    return sd * np.sqrt(np.maximum(values, 1e-12)), vectors


def draw_skills(meshcat: Meshcat, field, demos_by_skill: dict, *, sd: float = 2.0,
                prefix: str = "/live") -> int:
    """Draw the demonstrations (grey lines) and the regions (each component's ellipsoid
    ``sd`` standard deviations wide, translucent, one colour per skill).

    Parameters
    ----------
    meshcat : Meshcat
    field : FlowField
        ``means_`` (K, 3) [m], ``covariances_`` (K, 3, 3) [m^2], and optionally
        ``component_skill_`` (K,) and ``skill_names_``.
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        Tip positions [m], world frame.

    Returns
    -------
    int
        The number of regions drawn.
    """
    for skill, demos in demos_by_skill.items():
        for i, d in enumerate(demos):
            d = np.asarray(d, dtype=float)
            d = d[np.all(np.isfinite(d), axis=1)]
            if len(d) >= 2:
                meshcat.SetLine(f"{prefix}/demos/{skill}/{i}", np.ascontiguousarray(d.T), 1.0,
                                DEMO)
    owner = getattr(field, "component_skill_", np.zeros(field.n_components_, dtype=int))
    names = list(getattr(field, "skill_names_", [])) or ["skill"]
    for k, (mean, cov) in enumerate(zip(field.means_, field.covariances_)):
        axes, R = region_axes(cov, sd)
        skill = names[int(owner[k])] if int(owner[k]) < len(names) else "skill"
        path = f"{prefix}/regions/{skill}/{k}"
        meshcat.SetObject(path, Ellipsoid(*axes), SKILL_COLORS[int(owner[k]) % len(SKILL_COLORS)])
        meshcat.SetTransform(path, RigidTransform(RotationMatrix(R), mean))
    return field.n_components_
