"""Scenario descriptions: dataclasses loaded from YAML with Drake's typed loader.

A scenario names its skills (built-in letters taught in simulation, or learned
skill files), the weighting scheme, the duration, the start (a posture or a
tip position), the human's grasps and pushes, the controller gains and the
periods. See ``examples/*.yaml`` for the demo's scenario and for the pause
and resume, switch and push scenarios. Unknown keys and values of the
wrong type are refused with a message naming them
(:class:`~drake_flowfield._validate.InputError`).
"""

# No ``from __future__ import annotations``: Drake's YAML loader reads the
# dataclasses' field types, which must stay types, not strings.
import dataclasses as dc
import math
import typing
from pathlib import Path

import numpy as np

from drake_flowfield._validate import InputError, choice
from drake_flowfield.learning.activation import ACTIVATIONS
from drake_flowfield.learning.flowfield import WEIGHTINGS
from drake_flowfield.learning.safety import DEFAULT_MAX_ACCELERATION, DEFAULT_MAX_SPEED

#: How a grasp's hand moves between its waypoints (GraspSegment's interpolation).
INTERPOLATIONS = ("min_jerk", "spline")

__all__ = ["ArmSpec", "SkillConfig", "GraspConfig", "PushConfig", "GainsConfig", "TeachingConfig",
           "ScenarioConfig", "load_scenario", "parse_target", "push_direction",
           "BUILTIN_SKILLS", "PUSH_DIRECTIONS"]

#: Skills that can be named without a file: taught in simulation from the letters.
BUILTIN_SKILLS = ("A", "B")

#: The package's arms, by the names a scenario's ``arm.model`` may give (see
#: ``models/README.md``).
BUILTIN_ARMS = ("wam", "arm7")


def _builtin_arm(name: str):
    """(model URL, tip frame) of a built-in arm."""
    from drake_flowfield.robot import arm

    return {"wam": (arm.WAM_MODEL_URL, arm.WAM_TIP_FRAME),
            "arm7": (arm.ARM7_MODEL_URL, arm.ARM7_TIP_FRAME)}[name]

#: The named directions of a push (:class:`PushConfig`), unit vectors in the world
#: frame given by the WAM's board (:data:`drake_flowfield.robot.arm.WAM_BOARD`, a
#: vertical board, its surface in the plane x = surface_x, the writer in front of it at
#: x < surface_x): away from the board is its normal towards the writer (-x of W).
#: ``left`` and ``right`` are as the writer, facing the board, sees them (+y and -y of
#: W); ``up`` and ``down`` are along the board, +z and -z of W.
PUSH_DIRECTIONS = ("away_from_board", "into_board", "up", "down", "left", "right")


def push_direction(name: str) -> np.ndarray:
    """The unit vector (3,) in the world frame of a named push direction (see PUSH_DIRECTIONS)."""
    from drake_flowfield.robot.arm import WAM_BOARD

    towards_writer = np.array([np.sign(WAM_BOARD.drawing_x - WAM_BOARD.surface_x), 0.0, 0.0])
    return {"away_from_board": towards_writer, "into_board": -towards_writer,
            "up": np.array([0.0, 0.0, 1.0]), "down": np.array([0.0, 0.0, -1.0]),
            "left": np.array([0.0, 1.0, 0.0]), "right": np.array([0.0, -1.0, 0.0])}[name]


def parse_target(to: str, names=()):
    """A grasp's ``to`` as ``(kind, skill, fraction)``.

    ``"away"`` -> ``("away", "", nan)``; ``"B"`` -> ``("skill", "B", 0.0)`` (the
    skill's start point); ``"A@0.5"`` -> ``("skill", "A", 0.5)`` (the point at
    half the arc of A's mean path). A name among ``names`` is a skill name
    even if it holds an ``@``. InputError for a fraction that is not a number
    in [0, 1]; the skill name is not checked here.
    """
    if to == "away":
        return "away", "", math.nan
    name, at, fraction = to.rpartition("@")
    if not at or to in names:
        return "skill", to, 0.0
    try:
        s = float(fraction)
    except ValueError:
        raise InputError(f"to: {to!r}: the part after '@' must be an arc fraction in [0, 1]"
                         ) from None
    if not 0.0 <= s <= 1.0:
        raise InputError(f"to: {to!r}: the arc fraction must lie in [0, 1], got {s}")
    return "skill", name, s


@dc.dataclass
class ArmSpec:
    """The arm of a scenario (all empty: the WAM).

    ``model`` is one of the package's arms by name (``wam``, ``arm7``), a
    ``package://`` URL, or a URDF/SDFormat file (a relative path is relative
    to the scenario file). ``tip_frame`` names the frame T that follows the
    field (a built-in arm's own by default: ``pen_tip``, ``tool_tip``; needed
    for a file). ``q0`` is the initial posture [rad], one angle per joint;
    empty: the posture that puts T at the start point with T's z axis along
    the world's +x (the pen level), solved from the arm's drawing posture
    (zeros for a file). The built-in letters are taught on the same arm.
    ``board`` adds the WAM's writing board to the scene.
    """

    model: str = ""
    tip_frame: str = ""
    q0: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    board: bool = True

    def resolved(self):
        """(model URL or absolute path, tip frame name)."""
        if not self.model or self.model.lower() in BUILTIN_ARMS:
            url, tip = _builtin_arm(self.model.lower() or "wam")
            return url, self.tip_frame or tip
        return self.model, self.tip_frame

    def label(self) -> str:
        """A short name: ``wam``, ``arm7`` or the model file's name."""
        if not self.model:
            return "wam"
        if self.model.lower() in BUILTIN_ARMS:
            return self.model.lower()
        return Path(self.model.split("://")[-1]).name

    def check(self, source: str = "scenario"):
        """Load the model once: the file, the tip frame and q0's size (InputError naming them)."""
        from pydrake.multibody.plant import MultibodyPlant

        from drake_flowfield.robot.arm import AddArm

        model, tip = self.resolved()
        if not tip:
            raise InputError(f"{source}: arm.tip_frame: needed with arm.model {self.model!r}")
        plant = MultibodyPlant(0.0)
        try:
            instance = AddArm(plant, model)
        except FileNotFoundError as err:
            raise InputError(f"{source}: arm.model: {err}") from None
        except InputError as err:
            raise InputError(f"{source}: arm.model: {err}") from None
        except RuntimeError as err:       # the parser's errors
            raise InputError(f"{source}: arm.model: {' '.join(str(err).split())[:300]}") from None
        plant.Finalize()
        if not plant.HasFrameNamed(tip, instance):
            raise InputError(f"{source}: arm.tip_frame: the model has no frame named {tip!r}")
        nq = plant.num_positions(instance)
        q0 = np.asarray(self.q0, dtype=float).reshape(-1)
        if q0.size and q0.size != nq:
            raise InputError(f"{source}: arm.q0: the arm has {nq} joints; got {q0.size} angles")
        return self


@dc.dataclass
class SkillConfig:
    """One skill of the scenario.

    ``name`` is a built-in letter (``A`` or ``B``), taught in simulation, or
    any label when ``file`` names a learned skill (.json, see
    ``drake-flowfield learn``).
    """

    name: str = "A"
    file: str = ""


@dc.dataclass
class GraspConfig:
    """A grasp of the human hand on the pen tip.

    ``waypoints`` (M, 3) are hand positions in the world frame [m]; with
    ``from_tip`` the hand first closes on the tip where it is at ``t_start``
    and then moves through the waypoints (evenly timed, minimum jerk) in the
    first 80 % of the grasp and holds the last one until ``t_end``. A special
    last target, after the waypoints, is given by ``to``:

    - ``"away"``: a point ``away_distance`` from every skill, towards the robot;
    - a skill name, e.g. ``"B"``: that skill's start point (the mean first
      point of its demonstrations);
    - ``"<skill>@<s>"``, e.g. ``"A@0.5"``: the point at the fraction s in
      [0, 1] of the arc of the skill's mean path, i.e. the mean over its
      demonstrations of each one's point at the fraction s of its own arc
      length (``A@0`` is A's start point, ``A@1`` its end). For a skill given
      as a file, the path through its start point, its component means and
      its end point stands for the demonstrations.

    With ``refine: true`` the grasp is a correction (the paper's incremental
    refinement, docs/method.md, section 12): the tip's path while the hand
    holds it is recorded, and at the release the skill whose region it stayed
    in is refined by it (:meth:`drake_flowfield.FlowField.refine`) and the run
    goes on with the refined field; a path that leaves the region is a pull
    and changes nothing. ``run`` writes each refined skill as
    ``<skill>_refined.json``.
    """

    t_start: float = 0.0
    t_end: float = 1.0
    waypoints: np.ndarray = dc.field(default_factory=lambda: np.zeros((0, 3)))
    to: str = ""
    from_tip: bool = True
    stiffness: float = 500.0
    damping: float = 30.0
    max_force: float = 0.0
    # How the hand moves between waypoints: min_jerk (at rest at each) | spline (through
    # them, at rest at the first and last only; GraspSegment's interpolation).
    interpolation: str = "min_jerk"
    refine: bool = False


@dc.dataclass
class PushConfig:
    """A push on the pen tip: a force independent of the arm's motion.

    The force is ``force`` (3,) [N] in the world frame, or ``magnitude`` [N]
    along a named ``direction`` (one of :data:`PUSH_DIRECTIONS`:
    ``away_from_board`` (the board's normal towards the writer), ``into_board``,
    ``up``, ``down``, ``left``, ``right``), during ``[t_start, t_end)`` [s];
    give one of ``force`` and ``direction``. With ``ramp`` [s] > 0 it rises
    linearly from zero over the first ``ramp`` seconds and falls back over the
    last ones, inside the interval (at most half of it); 0 is a step. A push
    may not overlap a grasp or another push (the scripted hand does one thing
    at a time). It becomes a
    :class:`~drake_flowfield.robot.systems.PushSegment` of the scripted hand.
    """

    t_start: float = 0.0
    t_end: float = 0.2
    force: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    direction: str = ""
    magnitude: float = 0.0
    ramp: float = 0.0

    def force_W(self) -> np.ndarray:
        """The push's full force (3,) in the world frame [N]."""
        if self.direction:
            return self.magnitude * push_direction(self.direction)
        return np.asarray(self.force, dtype=float).reshape(3)


@dc.dataclass
class GainsConfig:
    """Impedance gains (see :class:`drake_flowfield.robot.systems.ImpedanceController`)."""

    K_trans: float = 1500.0       # translational stiffness [N/m]
    D_trans: float = 120.0        # translational damping [N s/m]
    K_rot: typing.List[float] = dc.field(default_factory=lambda: [400.0, 400.0, 40.0])  # [N m/rad], tip frame
    D_rot: typing.List[float] = dc.field(default_factory=lambda: [2.5, 2.5, 0.25])      # [N m s/rad]
    null_damping: float = 50.0    # null-space damping [1/s], mass-weighted
    # Translational stiffness and damping from the covariances of the active
    # components (drake_flowfield.learning.stiffness.CovarianceGains), K_trans and
    # D_trans where none is active; off by default, as in the paper.
    from_covariances: bool = False
    k_min: float = 500.0          # softest component stiffness [N/m]
    k_max: float = 3000.0         # stiffest component stiffness [N/m]
    # Where no skill is active the translational gains fade to these (docs/method.md,
    # section 11; drake_flowfield.robot.systems.FreeSpace).
    free_space_damping: float = 15.0    # [N s/m]
    free_space_friction: float = 1.0    # [N], a damping below 5 mm/s
    # The energy tank bounding what the driving part of the command injects
    # (drake_flowfield.robot.systems.EnergyTank); false: the gate open, the books kept.
    energy_tank: bool = True
    tank_capacity: float = 2.0          # [J]
    # The activation of the weights that schedules the gains: smoothstep | linear | constant
    # (constant: the paper's constant gains everywhere; drake_flowfield.learning.activation).
    activation: str = "smoothstep"
    # The leash of the desired position's anchor [m] (FlowFieldSource(leash=...),
    # docs/method.md, section 11; its LEASH): a push inside a region is undone by the
    # stiffness; 0: anchored on the measured tip, as in the paper.
    leash: float = 0.003
    # The leash of the reference the field is evaluated at [m]
    # (FlowFieldSource(reference_leash=...), its REFERENCE_LEASH): the reference runs
    # on along the field while a push moves the tip less than this; <= leash: the
    # reference is the desired position.
    reference_leash: float = 0.015
    # [s] (> 0): how long the reference keeps its own way while the tip is held off it
    # (FlowFieldSource(reference_memory=...), its REFERENCE_MEMORY).
    reference_memory: float = 1.0
    # Along a drag of the reference (a hand that moves the tip its reference leash away,
    # FlowFieldSource's drag output) the translational damping is the free-space damping
    # (ImpedanceController's drag input, docs/method.md, section 11); false: D
    # everywhere in a region.
    drag_release: bool = True


@dc.dataclass
class TeachingConfig:
    """Kinesthetic teaching in simulation of the built-in letters."""

    demonstrations: int = 5
    letter_height: float = 0.16
    time_scale: float = 4.0
    # Gaussians per letter: an int, "bic" or "auto" (FlowField's n_components).
    n_components: typing.Union[int, str] = "auto"


@dc.dataclass
class ScenarioConfig:
    """One scenario (a YAML file maps onto this)."""

    name: str = "scenario"
    arm: ArmSpec = dc.field(default_factory=ArmSpec)
    skills: typing.List[SkillConfig] = dc.field(default_factory=lambda: [SkillConfig("A")])
    # "" (not set): each skill file runs under the scheme it was learned with, the
    # built-in letters alone under "independent" (resolved by validate()).
    weighting: str = ""
    duration: float = 10.0
    start_skill: str = "A"
    q0: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    p0: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    grasps: typing.List[GraspConfig] = dc.field(default_factory=list)
    pushes: typing.List[PushConfig] = dc.field(default_factory=list)
    gains: GainsConfig = dc.field(default_factory=GainsConfig)
    teaching: TeachingConfig = dc.field(default_factory=TeachingConfig)
    field_period: float = 0.01
    time_step: float = 0.001
    torque_period: float = 0.001
    away_distance: float = 0.30
    # Safety envelope (drake_flowfield.learning.safety.BoundedField): bounds on the
    # commanded tip speed [m/s] (default ISO 10218-1's reduced speed, 0.25) and
    # acceleration [m/s^2] (default 2); max_speed 0 leaves the field unbounded, as in
    # the paper's experiment (examples/stop_and_switch_unbounded.yaml).
    max_speed: float = DEFAULT_MAX_SPEED
    max_acceleration: float = DEFAULT_MAX_ACCELERATION
    away_direction: typing.List[float] = dc.field(default_factory=lambda: [-1.0, 0.0, 1.2])

    def validate(self, source: str = "scenario") -> "ScenarioConfig":
        """Check values and cross-references; raise InputError naming the field."""
        def positive(name, value):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{source}: {name} must be a number > 0, got {value!r}")

        if self.weighting and self.weighting not in WEIGHTINGS:
            raise InputError(f"{source}: weighting: unknown scheme {self.weighting!r}; "
                             f"choose one of {', '.join(WEIGHTINGS)}")
        for name in ("duration", "field_period", "time_step", "torque_period", "away_distance"):
            positive(name, getattr(self, name))
        for name, zero in (("max_speed", "no bound"),
                           ("max_acceleration", f"{DEFAULT_MAX_ACCELERATION:g} m/s^2")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"{source}: {name} must be >= 0 (0: {zero}), got {v!r}")
        if not self.skills:
            raise InputError(f"{source}: skills: at least one skill is needed")
        names = [s.name for s in self.skills]
        if len(set(names)) != len(names):
            raise InputError(f"{source}: skills: duplicate skill names {names}")
        for s in self.skills:
            if s.file:
                if not Path(s.file).is_file():
                    raise InputError(f"{source}: skills: skill file {s.file!r} does not exist")
            elif s.name not in BUILTIN_SKILLS:
                raise InputError(f"{source}: skills: unknown skill {s.name!r} (built-in: "
                                 f"{', '.join(BUILTIN_SKILLS)}; otherwise give file:)")
        self._resolve_weighting(source)
        if self.start_skill and self.start_skill not in names:
            raise InputError(f"{source}: start_skill {self.start_skill!r} is not among the skills")
        if np.asarray(self.q0).size and np.asarray(self.arm.q0).size:
            raise InputError(f"{source}: give the initial posture once: q0 or arm.q0")
        for vec, n, label in ((self.q0, None, "q0"), (self.p0, 3, "p0"),
                              (self.arm.q0, None, "arm.q0")):
            arr = np.asarray(vec, dtype=float).reshape(-1)
            if arr.size and (not np.all(np.isfinite(arr)) or (n is not None and arr.size != n)):
                raise InputError(f"{source}: {label} must be empty or {n or 'nq'} finite numbers")
        for i, g in enumerate(self.grasps):
            where = f"{source}: grasps[{i}]"
            if not (math.isfinite(g.t_start) and math.isfinite(g.t_end) and g.t_end > g.t_start >= 0):
                raise InputError(f"{where}: needs 0 <= t_start < t_end, got {g.t_start}, {g.t_end}")
            wp = np.asarray(g.waypoints, dtype=float)
            if wp.size and (wp.ndim != 2 or wp.shape[1] != 3 or not np.all(np.isfinite(wp))):
                raise InputError(f"{where}: waypoints must be a list of finite [x, y, z] [m]")
            if g.to:
                try:
                    kind, skill, _ = parse_target(g.to, names)
                except InputError as err:
                    raise InputError(f"{where}: {err}") from None
                if kind == "skill" and skill not in names:
                    raise InputError(f"{where}: to: {g.to!r} is neither 'away' nor a skill name "
                                     "(optionally with @fraction, e.g. 'A@0.5')")
            if not wp.size and not g.to:
                raise InputError(f"{where}: give waypoints or to:")
            choice(g.interpolation, f"{where}: interpolation", INTERPOLATIONS,
                   "interpolation")
            for name in ("stiffness", "damping", "max_force"):
                v = getattr(g, name)
                if not (math.isfinite(v) and v >= 0):
                    raise InputError(f"{where}: {name} must be >= 0, got {v}")
        refining = sorted((g.t_start, g.t_end, i) for i, g in enumerate(self.grasps) if g.refine)
        for (a0, b0, i0), (a1, _, i1) in zip(refining, refining[1:]):
            if a1 < b0:
                raise InputError(f"{source}: grasps[{i1}]: overlaps grasps[{i0}]; two "
                                 "corrections cannot run at once")
        self._validate_pushes(source)
        for name, v in dc.asdict(self.gains).items():
            if isinstance(v, (bool, str)):
                continue
            vals = np.asarray(v, dtype=float).reshape(-1)
            if name in ("K_rot", "D_rot") and vals.size != 3:
                raise InputError(f"{source}: gains.{name} must have 3 values (tip frame x, y, z)")
            if not (np.all(np.isfinite(vals)) and np.all(vals >= 0)):
                raise InputError(f"{source}: gains.{name} must be >= 0, got {v}")
        choice(self.gains.activation, f"{source}: gains.activation", ACTIVATIONS,
               "activation function")
        if not self.gains.tank_capacity > 0:
            raise InputError(f"{source}: gains.tank_capacity must be > 0 [J], got "
                             f"{self.gains.tank_capacity}")
        if self.gains.from_covariances and not (0 < self.gains.k_min <= self.gains.k_max):
            raise InputError(f"{source}: gains.k_min must be > 0 and <= gains.k_max, got "
                             f"{self.gains.k_min} and {self.gains.k_max}")
        t = self.teaching
        if t.demonstrations < 1:
            raise InputError(f"{source}: teaching.demonstrations must be >= 1")
        k = t.n_components.lower() if isinstance(t.n_components, str) else t.n_components
        if not (k in ("auto", "bic") or (isinstance(k, int) and k >= 1)):
            raise InputError(f"{source}: teaching.n_components must be an int >= 1, 'auto' or "
                             f"'bic', got {t.n_components!r}")
        t.n_components = k
        positive("teaching.letter_height", t.letter_height)
        positive("teaching.time_scale", t.time_scale)
        return self

    def _resolve_weighting(self, source):
        """Check the skill files (3 coordinates) and set ``weighting`` where it is not given:
        the scheme the files were learned with, ``"independent"`` for the built-in letters
        alone; files of different schemes, or a scheme asked for that a file was not learned
        with, are refused naming ``weighting:``."""
        from drake_flowfield.learning.flowfield import FlowField

        schemes = {}
        for s in self.skills:
            if not s.file:
                continue
            field = FlowField.load(s.file)
            d = field.means_.shape[1]
            if d != 3:
                raise InputError(f"{source}: skills: skill file {Path(s.file).name!r} has {d} "
                                 "coordinates; a skill of the arm needs 3 (learn it from x, y, z "
                                 "demonstrations [m])")
            schemes[Path(s.file).name] = field.weighting_
        if not self.weighting:
            distinct = sorted(set(schemes.values()))
            if len(distinct) > 1:
                learned = ", ".join(f"{n}: {w}" for n, w in schemes.items())
                raise InputError(f"{source}: weighting: not set, and the skill files were "
                                 f"learned under different schemes ({learned}); set "
                                 "weighting: to one and learn the others under it "
                                 "(drake-flowfield learn --weighting ...)")
            self.weighting = distinct[0] if distinct else "independent"
            return
        for name, scheme in schemes.items():
            if scheme != self.weighting:
                raise InputError(f"{source}: weighting: {self.weighting!r} is set, but skill "
                                 f"file {name!r} was learned under {scheme!r} weights; remove "
                                 f"weighting: (each file then runs under its own scheme), set "
                                 f"it to {scheme!r}, or learn the file again with "
                                 f"--weighting {self.weighting}")

    def _validate_pushes(self, source):
        """Check ``pushes``: times, force or direction and magnitude, ramp, no overlaps."""
        busy = [(g.t_start, g.t_end, f"grasps[{i}]") for i, g in enumerate(self.grasps)]
        for i, push in enumerate(self.pushes):
            where = f"{source}: pushes[{i}]"
            t0, t1 = push.t_start, push.t_end
            if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0 >= 0):
                raise InputError(f"{where}: needs 0 <= t_start < t_end [s], got {t0}, {t1}")
            if t0 >= self.duration:
                raise InputError(f"{where}: t_start {t0} s is not before the end of the "
                                 f"scenario (duration {self.duration} s)")
            force = np.asarray(push.force, dtype=float).reshape(-1)
            if push.direction:
                if push.direction not in PUSH_DIRECTIONS:
                    raise InputError(f"{where}: direction: unknown direction "
                                     f"{push.direction!r}; choose one of "
                                     f"{', '.join(PUSH_DIRECTIONS)}")
                if force.size:
                    raise InputError(f"{where}: give either force or direction, not both")
                if not (math.isfinite(push.magnitude) and push.magnitude > 0):
                    raise InputError(f"{where}: magnitude must be a number > 0 [N] with "
                                     f"direction, got {push.magnitude!r}")
            else:
                if not force.size:
                    raise InputError(f"{where}: give force: [fx, fy, fz] [N] or direction: "
                                     "with magnitude:")
                if force.size != 3 or not np.all(np.isfinite(force)):
                    raise InputError(f"{where}: force must be 3 finite numbers [N] in the world "
                                     f"frame, got {force.tolist()}")
                if push.magnitude:
                    raise InputError(f"{where}: magnitude goes with direction; with force the "
                                     "force vector is the push")
            if not (math.isfinite(push.ramp) and 0 <= push.ramp <= 0.5 * (t1 - t0)):
                raise InputError(f"{where}: ramp must lie in [0, (t_end - t_start) / 2] = "
                                 f"[0, {0.5 * (t1 - t0):g}] s, got {push.ramp!r}")
            for b0, b1, other in busy:
                if t0 < b1 and b0 < t1:
                    raise InputError(f"{where}: [{t0:g}, {t1:g}) s overlaps {other} "
                                     f"[{b0:g}, {b1:g}) s; the scripted hand does one thing "
                                     "at a time")
            busy.append((t0, t1, f"pushes[{i}]"))


def _yaml_syntax_message(path, err) -> str:
    """One line for a YAML syntax error: ``FILE:LINE:COLUMN: scenario YAML syntax error: ...``.

    ``err`` is a :class:`yaml.MarkedYAMLError`; its marks count from 0, the message
    from 1, as editors do.
    """
    mark = err.problem_mark or err.context_mark
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
    what = "; ".join(" ".join(str(part).split()) for part in (err.context, err.problem) if part)
    return f"{where}: scenario YAML syntax error: {what or type(err).__name__}"


def load_scenario(path) -> ScenarioConfig:
    """Load and validate a scenario YAML file.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    InputError
        For YAML syntax errors (one line: file, line and column), unknown keys, values of the wrong type and
        invalid values, naming the file and the problem.
    """
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario: no file at {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text YAML file") from None
    try:
        scenario = yaml_load_typed(schema=ScenarioConfig, data=text)
    except yaml.MarkedYAMLError as err:   # a syntax error: one line, with where it is
        raise InputError(_yaml_syntax_message(path, err)) from None
    except Exception as err:  # Drake's loader raises RuntimeError, TypeError, ValueError, yaml errors
        message = " ".join(str(err).split())
        raise InputError(f"{path}: invalid scenario ({type(err).__name__}: {message[:300]})") from None
    # Relative skill and model files are relative to the scenario file.
    for s in scenario.skills:
        if s.file and not Path(s.file).is_absolute():
            s.file = str((path.parent / s.file).resolve())
    model = scenario.arm.model
    if model and model.lower() not in BUILTIN_ARMS and "://" not in model \
            and not Path(model).is_absolute():
        scenario.arm.model = str((path.parent / model).resolve())
    scenario.validate(str(path))
    scenario.arm.check(str(path))
    return scenario
