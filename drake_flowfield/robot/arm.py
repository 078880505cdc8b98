"""The robot arms and the writing board: loading them into a MultibodyPlant.

Frames (monogram notation): W is the world frame, whose origin is the arm's
mounting point (z up, x forward, towards the board); B is an arm's base (root)
body frame; T is the tip frame (``pen_tip`` on the WAM, ``tool_tip`` on arm7).
All quantities are SI (m, rad, kg, N m, s).

The models live in the package ``drake_flowfield_models`` (the top-level
``models/`` folder, found through :func:`drake_flowfield.resources.models_dir`),
so ``package://drake_flowfield_models/...`` URLs resolve offline once a parser
is configured with :func:`ConfigureParser`. Their numbers and the reasons for
them are in ``models/README.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

from drake_flowfield._validate import InputError
from drake_flowfield.resources import models_dir

PACKAGE_NAME = "drake_flowfield_models"

WAM_MODEL_URL = "package://drake_flowfield_models/wam7/wam7.urdf"
WAM_TIP_FRAME = "pen_tip"
WAM_TOOL_PLATE_FRAME = "tool_plate"
WAM_BASE_TO_SHOULDER = 0.346
"""Height of the WAM shoulder centre above its mounting plane [m]."""
WAM_PEN_LENGTH = 0.12
"""Tool plate to pen tip, along the tool plate's +z axis [m]."""
WAM_PEN_MASS = 0.020
"""Mass of the pen welded to the WAM's tool plate [kg]."""

ARM7_MODEL_URL = "package://drake_flowfield_models/arm7/arm7.urdf"
ARM7_TIP_FRAME = "tool_tip"

DRAWING_STANDOFF = 0.005
"""Distance of the drawing plane in front of the board surface [m]."""

# Drawing postures: J1 = J3 = J5 = J7 = 0 and J2 + J4 + J6 = pi/2, so the
# pen points exactly along +x; J2 and J4 were solved (SolveTipIK) for the
# pen tip at WAM_BOARD.center projected onto the drawing plane.
_WAM_Q2 = 0.8821666707313173
_WAM_Q4 = 1.7489586374375534
WAM_DRAWING_POSTURE = np.array(
    [0.0, _WAM_Q2, 0.0, _WAM_Q4, 0.0, np.pi / 2 - _WAM_Q2 - _WAM_Q4, 0.0])
WAM_DRAWING_POSTURE.flags.writeable = False

# arm7 (S-R-S, axes z y z y z y z): the same planar construction, tip at
# ARM7_DRAWING_TIP.
ARM7_DRAWING_TIP = np.array([0.85, 0.0, 0.45])
"""Tip position p_WT of ARM7_DRAWING_POSTURE [m]: 0.55 m in front of and
0.15 m above arm7's shoulder."""
ARM7_DRAWING_TIP.flags.writeable = False
_ARM7_Q2 = 0.7207592415986965
_ARM7_Q4 = 1.339574847337548
ARM7_DRAWING_POSTURE = np.array(
    [0.0, _ARM7_Q2, 0.0, _ARM7_Q4, 0.0, np.pi / 2 - _ARM7_Q2 - _ARM7_Q4, 0.0])
ARM7_DRAWING_POSTURE.flags.writeable = False


@dataclass(frozen=True, eq=False)
class WritingBoard:
    """A vertical board in the plane x = ``surface_x`` of the world frame.

    Attributes
    ----------
    surface_x : float
        x of the writing surface (the board's front face) in W [m].
    drawing_x : float
        x of the drawing plane in W [m]; ``surface_x - DRAWING_STANDOFF`` for
        the boards made here, i.e. in front of the surface (towards the arm),
        so the pen does not touch the board while drawing normally.
    center : ndarray, shape (3,)
        Centre of the writing surface, p_WC in W [m]; ``center[0] == surface_x``.
    width : float
        Extent of the board along W's y axis [m].
    height : float
        Extent of the board along W's z axis [m].
    thickness : float
        Extent behind the surface, along +x [m].
    """

    surface_x: float
    drawing_x: float
    center: np.ndarray
    width: float
    height: float
    thickness: float = 0.02

    def __post_init__(self):
        center = np.array(self.center, dtype=float)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise InputError(
                f"center must be a finite (3,) position [m], got {self.center!r}")
        for name in ("surface_x", "drawing_x", "width", "height", "thickness"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"{name} must be finite, got {getattr(self, name)!r}")
        for name in ("width", "height", "thickness"):
            if getattr(self, name) <= 0:
                raise InputError(f"{name} must be positive, got {getattr(self, name)!r}")
        if abs(center[0] - self.surface_x) > 1e-12:
            raise InputError(
                f"center[0] ({center[0]}) must equal surface_x ({self.surface_x})")
        if not self.drawing_x < self.surface_x:
            raise InputError(
                f"drawing_x ({self.drawing_x}) must be in front of (less than) "
                f"surface_x ({self.surface_x})")
        center.flags.writeable = False
        object.__setattr__(self, "center", center)


WAM_BOARD = WritingBoard(
    surface_x=0.825,
    drawing_x=0.825 - DRAWING_STANDOFF,
    center=np.array([0.825, 0.0, WAM_BASE_TO_SHOULDER + 0.075]),
    width=0.60,
    height=0.50,
)
"""The WAM's board: the letter region y in [-0.12, 0.12] m, z in
WAM_BASE_TO_SHOULDER + [-0.10, 0.25] m on the drawing plane is reachable with
the pen along +x (tool plate at x = 0.70 m). ``models/wam7/writing_board.sdf``
describes the same board."""

WAM_LETTER_REGION_Y = (-0.12, 0.12)
"""y range of the letter region on the WAM's drawing plane, in W [m]."""
WAM_LETTER_REGION_Z = (WAM_BASE_TO_SHOULDER - 0.10, WAM_BASE_TO_SHOULDER + 0.25)
"""z range of the letter region on the WAM's drawing plane, in W [m]."""

R_WT_PEN_FORWARD = RotationMatrix.MakeYRotation(np.pi / 2)
"""Tip orientation of the drawing postures: tip z along W's +x, tip x along
W's -z (what the planar postures of both arms give)."""


@dataclass(frozen=True, eq=False)
class ArmLimits:
    """Joint limits of one arm, ordered like the arm's velocities.

    Attributes
    ----------
    joint_names : tuple of str
        Names of the arm's 1-dof joints.
    q_lower, q_upper : ndarray, shape (n,)
        Position limits [rad].
    v_max : ndarray, shape (n,)
        Speed limits (the upper velocity limits) [rad/s].
    effort : ndarray, shape (n,)
        Actuator effort limits [N m].
    """

    joint_names: tuple
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    effort: np.ndarray


class TipIKError(InputError):
    """SolveTipIK did not reach its target within tolerance.

    An :class:`~drake_flowfield._validate.InputError` (hence a ValueError): the
    target the caller gave is out of reach (or needs another start), so the
    command line reports it in one line (exit 2), not as a bug.
    """


def ConfigureParser(parser: Parser) -> None:
    """Register the package ``drake_flowfield_models`` with ``parser``."""
    package_xml = models_dir() / "package.xml"
    package_map = parser.package_map()
    if package_map.Contains(PACKAGE_NAME):
        if Path(package_map.GetPath(PACKAGE_NAME)).resolve() == package_xml.parent.resolve():
            return
    package_map.AddPackageXml(str(package_xml))


def resolve_model(model: str | os.PathLike) -> str:
    """Return the absolute path of a model file given as a URL or a path.

    Parameters
    ----------
    model : str or path-like
        A ``package://drake_flowfield_models/...`` (or ``file://``) URL, or
        a path to a ``.urdf`` or ``.sdf`` file.

    Raises
    ------
    InputError
        If the URL's package is unknown, or the file type is not URDF/SDFormat.
    FileNotFoundError
        If the file does not exist, is not a regular file, or is unreadable.
    """
    if not isinstance(model, (str, os.PathLike)):
        raise InputError(f"model must be a URL or a path, got {type(model).__name__}")
    text = os.fspath(model)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if "://" in text:
        package_map = PackageMap()
        package_map.AddPackageXml(str(models_dir() / "package.xml"))
        try:
            path = Path(package_map.ResolveUrl(text))
        except RuntimeError as err:
            if "does not exist" in str(err) or "not found" in str(err).lower():
                raise FileNotFoundError(f"model {text!r}: {err}") from err
            raise InputError(f"model URL {text!r} cannot be resolved: {err}") from err
    else:
        path = Path(text)
    path = path.expanduser().resolve()
    if path.suffix.lower() not in (".urdf", ".sdf"):
        raise InputError(f"model {str(path)!r} is neither a .urdf nor a .sdf file")
    if not path.exists():
        raise FileNotFoundError(f"model file {str(path)!r} does not exist")
    if not path.is_file():
        raise FileNotFoundError(f"model {str(path)!r} is not a regular file")
    if not os.access(path, os.R_OK):
        raise FileNotFoundError(f"model file {str(path)!r} is not readable")
    return str(path)


def _instance_actuators(plant: MultibodyPlant, instance):
    """The joint actuators of ``instance`` (works before Finalize, unlike
    ``GetJointActuatorIndices(instance)``, which returns [] there)."""
    actuators = (plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices())
    return [a for a in actuators if a.model_instance() == instance]


def _root_bodies(plant: MultibodyPlant, instance):
    """Bodies of ``instance`` that are no joint's child (the tree roots)."""
    children = {plant.get_joint(j).child_body().index()
                for j in plant.GetJointIndices(instance)}
    return [plant.get_body(b) for b in plant.GetBodyIndices(instance)
            if b not in children]


def AddArm(plant: MultibodyPlant, model: str | os.PathLike = WAM_MODEL_URL, *,
           X_WB: RigidTransform | None = None, name: str | None = None):
    """Parse an arm model, weld its root body to the world and filter its
    self-collisions.

    Parameters
    ----------
    plant : MultibodyPlant
        Not finalized. If it is registered with a SceneGraph (e.g. made by
        AddMultibodyPlantSceneGraph), all collisions between the arm's own
        geometries are excluded.
    model : str or path-like
        URL or path of a URDF/SDFormat file holding one model (see
        :func:`resolve_model`).
    X_WB : RigidTransform, optional
        Pose of the root body frame B in the world W (identity by default).
    name : str, optional
        New name of the model instance (default: the name in the file).

    Returns
    -------
    ModelInstanceIndex
        The arm's model instance.

    Raises
    ------
    InputError
        If the plant is finalized, the file does not parse, holds no or several
        models, is not a single tree, has joints other than 1-dof ones, or
        leaves a joint without an actuator.
    FileNotFoundError
        If the file is missing or unreadable.
    """
    if plant.is_finalized():
        raise InputError("plant is finalized; AddArm needs a plant under construction")
    X_WB = RigidTransform() if X_WB is None else X_WB
    if not isinstance(X_WB, RigidTransform):
        raise InputError(f"X_WB must be a RigidTransform, got {type(X_WB).__name__}")
    path = resolve_model(model)
    parser = Parser(plant)
    ConfigureParser(parser)
    try:
        instances = parser.AddModels(file_name=path)
    except RuntimeError as err:
        raise InputError(f"model file {path!r} could not be parsed: {err}") from err
    if len(instances) != 1:
        raise InputError(f"model file {path!r} holds {len(instances)} models, expected one arm")
    instance = instances[0]
    if name is not None:
        try:
            plant.RenameModelInstance(instance, name)
        except RuntimeError as err:
            raise InputError(f"name {name!r} cannot be used for the arm: {err}") from err

    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    moving = [j for j in joints if j.num_velocities() > 0]
    if not moving:
        raise InputError(f"model file {path!r} has no movable joint")
    bad = [j.name() for j in moving
           if j.num_velocities() != 1 or j.num_positions() != 1]
    if bad:
        raise InputError(f"model file {path!r}: joints {bad} are not 1-dof joints")
    actuated = {a.joint().index() for a in _instance_actuators(plant, instance)}
    if not actuated:
        raise InputError(f"model file {path!r} has no actuators (transmissions)")
    unactuated = [j.name() for j in moving if j.index() not in actuated]
    if unactuated:
        raise InputError(f"model file {path!r}: joints {unactuated} have no actuator")

    roots = _root_bodies(plant, instance)
    world = plant.world_body()
    welded_in_file = any(j.parent_body().index() == world.index() for j in joints)
    if welded_in_file:
        if roots or not X_WB.IsExactlyIdentity():
            raise InputError(
                f"model file {path!r} attaches itself to the world; it cannot be "
                "placed with X_WB")
    elif len(roots) != 1:
        raise InputError(
            f"model file {path!r} is not a single tree: root bodies "
            f"{[b.name() for b in roots]}")
    else:
        plant.WeldFrames(world.body_frame(), roots[0].body_frame(), X_WB)

    scene_graph = parser.scene_graph()
    if scene_graph is not None:
        bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
        geometries = plant.CollectRegisteredGeometries(bodies)
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(geometries))
    return instance


def AddWritingBoard(plant: MultibodyPlant, board: WritingBoard = WAM_BOARD):
    """Add the board as a box welded to the world, front face at x = surface_x.

    The body frame (named ``writing_board``) is at ``board.center`` with W's
    axes; the box extends from the surface towards +x by ``board.thickness``.

    Returns
    -------
    RigidBody
        The board body (model instance ``writing_board``).
    """
    if plant.is_finalized():
        raise InputError("plant is finalized; AddWritingBoard needs a plant under construction")
    if not isinstance(board, WritingBoard):
        raise InputError(f"board must be a WritingBoard, got {type(board).__name__}")
    instance = plant.AddModelInstance("writing_board")
    body = plant.AddRigidBody(
        "writing_board", instance,
        SpatialInertia.SolidBoxWithMass(2.0, board.thickness, board.width, board.height)
        .Shift([-board.thickness / 2, 0.0, 0.0]))  # about the body origin (COM at +x t/2)
    X_BG = RigidTransform([board.thickness / 2, 0.0, 0.0])
    box = Box(board.thickness, board.width, board.height)
    if plant.geometry_source_is_registered():
        plant.RegisterCollisionGeometry(body, X_BG, box, "writing_board_collision",
                                        CoulombFriction(0.5, 0.4))
        plant.RegisterVisualGeometry(body, X_BG, box, "writing_board_visual",
                                     np.array([0.95, 0.95, 0.9, 1.0]))
    plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform(board.center))
    return body


def _instance_velocity_indices(plant, instance):
    return plant.GetVelocitiesFromArray(
        instance, np.arange(plant.num_velocities(), dtype=float)).astype(int)


def arm_limits(plant: MultibodyPlant, instance) -> ArmLimits:
    """Read an arm's joint limits from the plant (see :class:`ArmLimits`).

    Joints without an actuator get an effort limit of 0.
    """
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    joints = sorted((j for j in joints if j.num_velocities() == 1),
                    key=lambda j: j.velocity_start())
    effort = {a.joint().index(): a.effort_limit()
              for a in _instance_actuators(plant, instance)}

    def read(values):
        array = np.array(values, dtype=float)
        array.flags.writeable = False
        return array

    return ArmLimits(
        joint_names=tuple(j.name() for j in joints),
        q_lower=read([j.position_lower_limits()[0] for j in joints]),
        q_upper=read([j.position_upper_limits()[0] for j in joints]),
        v_max=read([j.velocity_upper_limits()[0] for j in joints]),
        effort=read([effort.get(j.index(), 0.0) for j in joints]),
    )


#: Names now in :mod:`drake_flowfield.robot.ik`, still importable from here.
_IK_NAMES = ("SolveTipIK", "PenLevelIK", "WamPenIK", "drawing_posture")


def __getattr__(name):
    if name in _IK_NAMES:
        from drake_flowfield.robot import ik

        return getattr(ik, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
