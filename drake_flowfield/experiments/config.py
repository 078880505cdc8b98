"""Scenario descriptions: dataclasses loaded from YAML with Drake's typed loader.

A scenario names its skills (built-in letters taught in simulation, or learned
skill files), the weighting scheme, the duration, the start (a posture or a
tip position), the human's grasps, the controller gains and the periods. See
``examples/*.yaml`` for the demo's scenarios. Unknown keys and values of the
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

from drake_flowfield._validate import InputError
from drake_flowfield.learning.flowfield import WEIGHTINGS

__all__ = ["SkillConfig", "GraspConfig", "GainsConfig", "TeachingConfig", "ScenarioConfig",
           "load_scenario", "BUILTIN_SKILLS"]

#: Skills that can be named without a file: taught in simulation from the letters.
BUILTIN_SKILLS = ("A", "B")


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
    and then moves through the waypoints (evenly timed, minimum jerk). Special
    targets, instead of coordinates, are given by ``to``: ``"away"`` (a point
    ``away_distance`` from every skill, towards the robot) or a skill name
    (that skill's start point).
    """

    t_start: float = 0.0
    t_end: float = 1.0
    waypoints: np.ndarray = dc.field(default_factory=lambda: np.zeros((0, 3)))
    to: str = ""
    from_tip: bool = True
    stiffness: float = 500.0
    damping: float = 30.0
    max_force: float = 0.0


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


@dc.dataclass
class TeachingConfig:
    """Kinesthetic teaching in simulation of the built-in letters."""

    demonstrations: int = 5
    letter_height: float = 0.16
    time_scale: float = 4.0
    n_components: int = 9


@dc.dataclass
class ScenarioConfig:
    """One scenario (a YAML file maps onto this)."""

    name: str = "scenario"
    skills: typing.List[SkillConfig] = dc.field(default_factory=lambda: [SkillConfig("A")])
    weighting: str = "independent"
    duration: float = 10.0
    start_skill: str = "A"
    q0: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    p0: np.ndarray = dc.field(default_factory=lambda: np.zeros(0))
    grasps: typing.List[GraspConfig] = dc.field(default_factory=list)
    gains: GainsConfig = dc.field(default_factory=GainsConfig)
    teaching: TeachingConfig = dc.field(default_factory=TeachingConfig)
    field_period: float = 0.01
    time_step: float = 0.001
    torque_period: float = 0.001
    away_distance: float = 0.30
    # Safety envelope (drake_flowfield.learning.safety.BoundedField): bounds on the
    # commanded tip speed [m/s] and acceleration [m/s^2]; 0 leaves the field
    # unbounded, as in the paper's experiment.
    max_speed: float = 0.0
    max_acceleration: float = 0.0
    away_direction: typing.List[float] = dc.field(default_factory=lambda: [-1.0, 0.0, 1.2])

    def validate(self, source: str = "scenario") -> "ScenarioConfig":
        """Check values and cross-references; raise InputError naming the field."""
        def positive(name, value):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{source}: {name} must be a number > 0, got {value!r}")

        if self.weighting not in WEIGHTINGS:
            raise InputError(f"{source}: weighting: unknown scheme {self.weighting!r}; "
                             f"choose one of {', '.join(WEIGHTINGS)}")
        for name in ("duration", "field_period", "time_step", "torque_period", "away_distance"):
            positive(name, getattr(self, name))
        for name in ("max_speed", "max_acceleration"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{source}: {name} must be >= 0 (0: no bound), got {v!r}")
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
        if self.start_skill and self.start_skill not in names:
            raise InputError(f"{source}: start_skill {self.start_skill!r} is not among the skills")
        for vec, n, label in ((self.q0, None, "q0"), (self.p0, 3, "p0")):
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
            if g.to and g.to != "away" and g.to not in names:
                raise InputError(f"{where}: to: {g.to!r} is neither 'away' nor a skill name")
            if not wp.size and not g.to:
                raise InputError(f"{where}: give waypoints or to:")
            for name in ("stiffness", "damping", "max_force"):
                v = getattr(g, name)
                if not (math.isfinite(v) and v >= 0):
                    raise InputError(f"{where}: {name} must be >= 0, got {v}")
        for name, v in dc.asdict(self.gains).items():
            vals = np.asarray(v, dtype=float).reshape(-1)
            if name in ("K_rot", "D_rot") and vals.size != 3:
                raise InputError(f"{source}: gains.{name} must have 3 values (tip frame x, y, z)")
            if not (np.all(np.isfinite(vals)) and np.all(vals >= 0)):
                raise InputError(f"{source}: gains.{name} must be >= 0, got {v}")
        if self.gains.from_covariances and not (0 < self.gains.k_min <= self.gains.k_max):
            raise InputError(f"{source}: gains.k_min must be > 0 and <= gains.k_max, got "
                             f"{self.gains.k_min} and {self.gains.k_max}")
        t = self.teaching
        if t.demonstrations < 1 or t.n_components < 1:
            raise InputError(f"{source}: teaching.demonstrations and n_components must be >= 1")
        positive("teaching.letter_height", t.letter_height)
        positive("teaching.time_scale", t.time_scale)
        return self


def load_scenario(path) -> ScenarioConfig:
    """Load and validate a scenario YAML file.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    InputError
        For YAML syntax errors, unknown keys, values of the wrong type and
        invalid values, naming the file and the problem.
    """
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
    except Exception as err:  # Drake's loader raises RuntimeError, TypeError, ValueError, yaml errors
        message = " ".join(str(err).split())
        raise InputError(f"{path}: invalid scenario ({type(err).__name__}: {message[:300]})") from None
    # Relative skill files are relative to the scenario file.
    for s in scenario.skills:
        if s.file and not Path(s.file).is_absolute():
            s.file = str((path.parent / s.file).resolve())
    return scenario.validate(str(path))
