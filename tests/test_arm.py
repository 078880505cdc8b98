"""Tests of drake_flowfield.robot.arm and the models in models/ against Barrett's public
WAM numbers (the sources in models/README.md) and against our own numpy kinematics."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_flowfield.robot import arm
from drake_flowfield.resources import models_dir

# --- the sheet (WAM_FACTS.md), typed in again here on purpose -------------
# LB (libbarrett wam7w.conf, Sept 2008) link masses 1..7 [kg], section 2.1 (A).
SHEET_MASSES = [10.7677, 3.8749, 1.8023, 2.17266212, 0.35655692, 0.40915886, 0.07548270]
SHEET_MOVING_MASS = 19.459  # section 2.6
SHEET_BASE_MASS = 9.97059584  # AC02
# Barrett stops, MAN Table 6, J4 upper widened to pi (section 3.1 / 6.4).
SHEET_Q_LOWER = [-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0]
SHEET_Q_UPPER = [2.6, 2.0, 2.8, np.pi, 1.24, 1.6, 3.0]
# OpenRAVE maxvel (section 3.2) and the continuous torques (section 3.3).
SHEET_V_MAX = [1.5708, 1.0472, 2.0944, 2.0944, 4.1888, 4.1888, 1.0472]
SHEET_EFFORT = [62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36]
# Reflected rotor inertias, btclient rotorI (section 2.3) [kg m^2].
SHEET_ROTOR = [0.201, 0.182, 0.067, 0.034, 0.0033224, 0.0033224, 0.000466939]
# Documented damping: 4 s^-1 x reflected rotor inertia, two digits [N m s/rad].
WAM_DAMPING = [0.80, 0.73, 0.27, 0.14, 0.013, 0.013, 0.0019]
# Standard DH (MAN Table 5 / LB): a, alpha, d; d7 = 0.0609 (libbarrett).
DH = np.array([
    [0.0, -np.pi / 2, 0.0],
    [0.0, np.pi / 2, 0.0],
    [0.045, -np.pi / 2, 0.55],
    [-0.045, np.pi / 2, 0.0],
    [0.0, -np.pi / 2, 0.30],
    [0.0, np.pi / 2, 0.0],
    [0.0, 0.0, 0.0609],
])
WAM_LINKS = ["shoulder_yaw_link", "shoulder_pitch_link", "upper_arm_link", "forearm_link",
             "wrist_yaw_link", "wrist_pitch_link", "wrist_palm_link"]


def dh_tool_plate(q):
    """X_W(toolplate) as a 4x4 matrix from the standard DH table + 0.346 m."""
    T = np.eye(4)
    T[2, 3] = 0.346
    for (a, alpha, d), theta in zip(DH, q):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct],
                          [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d],
                          [0, 0, 0, 1]])
    return T


class Scene:
    """A WAM (and optionally the board) in a diagram with a SceneGraph."""

    def __init__(self, model=arm.WAM_MODEL_URL, board=True):
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
        self.instance = arm.AddArm(self.plant, model)
        self.board = arm.AddWritingBoard(self.plant) if board else None
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.root_context = self.diagram.CreateDefaultContext()
        self.context = self.plant.GetMyMutableContextFromRoot(self.root_context)

    def X_W(self, frame_name):
        frame = self.plant.GetFrameByName(frame_name, self.instance)
        return self.plant.CalcRelativeTransform(self.context, self.plant.world_frame(), frame)

    def query(self):
        sg_context = self.scene_graph.GetMyContextFromRoot(self.root_context)
        return self.scene_graph.get_query_output_port().Eval(sg_context)


@pytest.fixture(scope="module")
def wam():
    return Scene()


@pytest.fixture(scope="module")
def arm7():
    return Scene(arm.ARM7_MODEL_URL, board=False)


def region_grid(n_y=5, n_z=6):
    return [(y, z) for y in np.linspace(*arm.WAM_LETTER_REGION_Y, n_y)
            for z in np.linspace(*arm.WAM_LETTER_REGION_Z, n_z)]


# --- masses, limits, actuators --------------------------------------------

def test_wam_masses_equal_the_sheet(wam):
    plant = wam.plant
    masses = [plant.GetBodyByName(n, wam.instance).default_mass() for n in WAM_LINKS]
    np.testing.assert_allclose(masses, SHEET_MASSES, rtol=0, atol=1e-12)
    assert sum(masses) == pytest.approx(SHEET_MOVING_MASS, abs=1e-3)
    pen = plant.GetBodyByName("pen", wam.instance).default_mass()
    assert pen == pytest.approx(arm.WAM_PEN_MASS, abs=1e-12)
    assert plant.CalcTotalMass(wam.context, [wam.instance]) == pytest.approx(
        SHEET_BASE_MASS + sum(SHEET_MASSES) + arm.WAM_PEN_MASS, abs=1e-9)


def test_wam_limits_equal_the_sheet(wam):
    limits = arm.arm_limits(wam.plant, wam.instance)
    assert limits.joint_names == tuple(f"j{i}" for i in range(1, 8))
    np.testing.assert_array_equal(limits.q_lower, SHEET_Q_LOWER)
    np.testing.assert_array_equal(limits.q_upper, SHEET_Q_UPPER)
    assert limits.q_upper[3] == np.pi
    np.testing.assert_array_equal(limits.v_max, SHEET_V_MAX)
    np.testing.assert_array_equal(limits.effort, SHEET_EFFORT)
    assert wam.plant.num_actuators() == 7
    assert wam.plant.num_actuated_dofs() == 7
    damping = [wam.plant.GetJointByName(n, wam.instance).default_damping()
               for n in limits.joint_names]
    np.testing.assert_array_equal(damping, WAM_DAMPING)


def test_rotor_inertias_on_mass_matrix_diagonal(wam):
    plant, context = wam.plant, wam.context
    q = np.array([0.3, 0.5, -0.4, 1.2, 0.2, -0.6, 0.8])
    plant.SetPositions(context, wam.instance, q)
    M = plant.CalcMassMatrix(context)
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()]
    try:
        for a in actuators:
            a.SetRotorInertia(context, 0.0)
        M_links = plant.CalcMassMatrix(context)
    finally:
        for a in actuators:
            a.SetRotorInertia(context, a.default_rotor_inertia())
    np.testing.assert_allclose(np.diag(M - M_links), SHEET_ROTOR, rtol=1e-9)
    off = (M - M_links) - np.diag(np.diag(M - M_links))
    assert np.max(np.abs(off)) < 1e-15
    # The reflected inertia of J1 is more than half of M[0, 0] here.
    assert M[0, 0] > 0.201 and M_links[0, 0] < M[0, 0] - 0.2


# --- kinematics --------------------------------------------------------------

def test_tool_plate_fk_equals_dh_table(wam):
    rng = np.random.default_rng(7)
    limits = arm.arm_limits(wam.plant, wam.instance)
    postures = [np.zeros(7)] + [rng.uniform(limits.q_lower, limits.q_upper)
                                for _ in range(20)]
    for q in postures:
        wam.plant.SetPositions(wam.context, wam.instance, q)
        X_WP = wam.X_W(arm.WAM_TOOL_PLATE_FRAME)
        T = dh_tool_plate(q)
        np.testing.assert_allclose(X_WP.translation(), T[:3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(X_WP.rotation().matrix(), T[:3, :3], rtol=0, atol=1e-9)
        X_WT = wam.X_W(arm.WAM_TIP_FRAME)
        np.testing.assert_allclose(
            X_WT.translation(), T[:3, 3] + arm.WAM_PEN_LENGTH * T[:3, 2], rtol=0, atol=1e-9)
        np.testing.assert_allclose(X_WT.rotation().matrix(), T[:3, :3], rtol=0, atol=1e-9)
    wam.plant.SetPositions(wam.context, wam.instance, np.zeros(7))
    # Straight up: tool plate 0.346 + 0.55 + 0.30 + 0.0609 m above the mount.
    np.testing.assert_allclose(wam.X_W("tool_plate").translation(), [0, 0, 1.2569], atol=1e-12)


def test_drawing_posture_puts_pen_on_drawing_plane(wam):
    q = np.asarray(arm.WAM_DRAWING_POSTURE)
    limits = arm.arm_limits(wam.plant, wam.instance)
    assert np.all(q > limits.q_lower + 0.5) and np.all(q < limits.q_upper - 0.5)
    wam.plant.SetPositions(wam.context, wam.instance, q)
    X_WT = wam.X_W(arm.WAM_TIP_FRAME)
    board = arm.WAM_BOARD
    assert abs(X_WT.translation()[0] - board.drawing_x) < 1e-6
    np.testing.assert_allclose(X_WT.translation()[1:], board.center[1:], atol=1e-6)
    assert np.linalg.norm(X_WT.rotation().matrix()[:, 2] - [1, 0, 0]) < 1e-6
    assert board.surface_x - board.drawing_x == pytest.approx(0.005, abs=1e-15)


def test_ik_reaches_letter_region_within_limits(wam):
    plant, context = wam.plant, wam.context
    tip = plant.GetFrameByName(arm.WAM_TIP_FRAME, wam.instance)
    limits = arm.arm_limits(plant, wam.instance)
    board = arm.WAM_BOARD
    margins, tau_g = [], []
    for y, z in region_grid():
        p_WT = np.array([board.drawing_x, y, z])
        q = arm.SolveTipIK(plant, context, tip, p_WT, arm.R_WT_PEN_FORWARD,
                           arm.WAM_DRAWING_POSTURE)
        plant.SetPositions(context, wam.instance, q)
        X_WT = wam.X_W(arm.WAM_TIP_FRAME)
        assert np.linalg.norm(X_WT.translation() - p_WT) < 1e-6
        assert np.linalg.norm(X_WT.rotation().matrix()[:, 2] - [1, 0, 0]) < 1e-6
        margins.append(np.minimum(q - limits.q_lower, limits.q_upper - q))
        tau_g.append(np.abs(plant.CalcGravityGeneralizedForces(context)))
    # Measured: the smallest margin is 0.278 rad (J6 at the bottom corners).
    assert np.min(margins) > 0.25
    # Gravity needs at most 29 % (J2, 24.4 N m) of the continuous torques.
    assert np.all(np.max(tau_g, axis=0) < 0.35 * np.asarray(limits.effort))


def test_wam_pen_ik_equals_solve_tip_ik_with_the_pen_level(wam):
    p_WT = np.array([arm.WAM_BOARD.drawing_x, 0.1, 0.45])
    q = arm.WamPenIK(p_WT)
    wam.plant.SetPositions(wam.context, wam.instance, q)
    X_WT = wam.X_W(arm.WAM_TIP_FRAME)
    assert np.linalg.norm(X_WT.translation() - p_WT) < 1e-6
    assert np.linalg.norm(X_WT.rotation().matrix()[:, 2] - [1, 0, 0]) < 1e-6
    with pytest.raises(ValueError, match="p_WT"):
        arm.WamPenIK([np.nan, 0.0, 0.4])


def test_ik_position_only_and_failures(wam):
    plant, context = wam.plant, wam.context
    tip = plant.GetFrameByName(arm.WAM_TIP_FRAME, wam.instance)
    p_WT = np.array([0.5, 0.2, 0.6])
    q = arm.SolveTipIK(plant, context, tip, p_WT, q_guess=arm.WAM_DRAWING_POSTURE)
    assert np.linalg.norm(wam.X_W(arm.WAM_TIP_FRAME).translation() - p_WT) < 1e-6
    np.testing.assert_array_equal(plant.GetPositions(context, wam.instance), q)
    with pytest.raises(arm.TipIKError, match="did not reach"):
        arm.SolveTipIK(plant, context, tip, [2.0, 0.0, 0.4], q_guess=np.zeros(7), max_iters=50)
    # An unreachable target is the caller's input: an InputError, one line on the CLI.
    from drake_flowfield import InputError
    assert issubclass(arm.TipIKError, InputError) and not issubclass(arm.TipIKError, RuntimeError)
    for bad, match in (({"tol": 0.0}, "tol"), ({"tol": np.nan}, "tol"),
                       ({"max_iters": 0}, "max_iters"), ({"max_iters": 2.5}, "max_iters")):
        with pytest.raises(InputError, match=f"^{match}:"):
            arm.SolveTipIK(plant, context, tip, p_WT, **bad)
    # One rotation tolerance (_validate.ROTATION_TOLERANCE): a matrix off by 1e-7 is taken.
    from drake_flowfield._validate import ROTATION_TOLERANCE
    assert ROTATION_TOLERANCE == 1e-6
    R = arm.R_WT_PEN_FORWARD.matrix() + 1e-7
    arm.SolveTipIK(plant, context, tip, np.array([arm.WAM_BOARD.drawing_x, 0.0, 0.45]), R,
                   arm.WAM_DRAWING_POSTURE, tol=1e-5)
    with pytest.raises(InputError, match="R_WT: expected a .3, 3. rotation matrix .orthonormal"):
        arm.SolveTipIK(plant, context, tip, p_WT, R_WT=arm.R_WT_PEN_FORWARD.matrix() + 1e-5)
    limits = arm.arm_limits(plant, wam.instance)
    q_last = plant.GetPositions(context, wam.instance)
    assert np.all(q_last >= limits.q_lower) and np.all(q_last <= limits.q_upper)
    with pytest.raises(ValueError, match="p_WT"):
        arm.SolveTipIK(plant, context, tip, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="R_WT"):
        arm.SolveTipIK(plant, context, tip, p_WT, R_WT=2 * np.eye(3))
    with pytest.raises(ValueError, match="q_guess"):
        arm.SolveTipIK(plant, context, tip, p_WT, q_guess=np.zeros(6))


# --- contact and collision filtering ---------------------------------------

def test_no_contact_at_drawing_posture_and_pen_standoff(wam):
    wam.plant.SetPositions(wam.context, wam.instance, arm.WAM_DRAWING_POSTURE)
    query = wam.query()
    assert query.ComputePointPairPenetration() == []
    inspector = query.inspector()
    board_geometry = wam.plant.GetCollisionGeometriesForBody(wam.board)[0]
    pen = wam.plant.GetBodyByName("pen", wam.instance)
    pen_geometries = set(wam.plant.GetCollisionGeometriesForBody(pen))
    distances = query.ComputeSignedDistancePairwiseClosestPoints(0.3)
    to_board = [d for d in distances if board_geometry in (d.id_A, d.id_B)]
    nearest = min(to_board, key=lambda d: d.distance)
    assert {nearest.id_A, nearest.id_B} & pen_geometries
    assert nearest.distance == pytest.approx(arm.DRAWING_STANDOFF, abs=1e-9)
    # Everything that is not the pen is at least 0.1 m from the board.
    others = [d.distance for d in to_board if not {d.id_A, d.id_B} & pen_geometries]
    assert min(others) > 0.1
    # No pair within the arm is a collision candidate.
    arm_geometries = {g for b in wam.plant.GetBodyIndices(wam.instance)
                      for g in wam.plant.GetCollisionGeometriesForBody(wam.plant.get_body(b))}
    assert len(arm_geometries) == 11
    candidates = inspector.GetCollisionCandidates()
    assert not [pair for pair in candidates if set(pair) <= arm_geometries]
    # Each moving arm geometry against the board; base vs board is filtered by
    # Drake because both are welded to the world.
    assert len(candidates) == 10


def test_pushing_into_board_makes_contact(wam):
    plant, context = wam.plant, wam.context
    tip = plant.GetFrameByName(arm.WAM_TIP_FRAME, wam.instance)
    target = arm.WAM_BOARD.center + [0.002, 0.0, 0.0]  # 2 mm into the board
    arm.SolveTipIK(plant, context, tip, target, arm.R_WT_PEN_FORWARD, arm.WAM_DRAWING_POSTURE)
    pairs = wam.query().ComputePointPairPenetration()
    assert len(pairs) == 1 and pairs[0].depth == pytest.approx(0.002, abs=1e-6)


def test_board_sdf_matches_wam_board():
    plant = MultibodyPlant(0.0)
    from pydrake.geometry import SceneGraph
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    arm.ConfigureParser(parser)
    parser.AddModels(url="package://drake_flowfield_models/wam7/writing_board.sdf")
    plant.Finalize()
    body = plant.GetBodyByName("writing_board")
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body)
    board = arm.WAM_BOARD
    np.testing.assert_allclose(X_WB.translation(), board.center, atol=1e-12)
    inspector = scene_graph.model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(body)
    shape = inspector.GetShape(geometry)
    assert isinstance(shape, Box)
    np.testing.assert_allclose(shape.size(), [board.thickness, board.width, board.height])
    X_BG = inspector.GetPoseInFrame(geometry)
    # Front face of the box = the writing surface.
    assert X_WB.translation()[0] + X_BG.translation()[0] - shape.width() / 2 == pytest.approx(
        board.surface_x, abs=1e-12)


def test_writing_board_validation():
    with pytest.raises(ValueError, match="drawing_x"):
        arm.WritingBoard(surface_x=0.8, drawing_x=0.81, center=[0.8, 0, 0.4], width=1, height=1)
    with pytest.raises(ValueError, match="center"):
        arm.WritingBoard(surface_x=0.8, drawing_x=0.79, center=[0.7, 0, 0.4], width=1, height=1)
    with pytest.raises(ValueError, match="width"):
        arm.WritingBoard(surface_x=0.8, drawing_x=0.79, center=[0.8, 0, 0.4], width=0, height=1)


# --- the second arm ----------------------------------------------------------

def test_arm7_loads_with_tip_frame_and_valid_posture(arm7, wam):
    plant = arm7.plant
    assert plant.num_actuators() == 7 and plant.num_positions() == 7
    limits = arm.arm_limits(plant, arm7.instance)
    q = np.asarray(arm.ARM7_DRAWING_POSTURE)
    assert np.all(q > limits.q_lower + 0.5) and np.all(q < limits.q_upper - 0.5)
    plant.SetPositions(arm7.context, arm7.instance, q)
    X_WT = arm7.X_W(arm.ARM7_TIP_FRAME)
    np.testing.assert_allclose(X_WT.translation(), arm.ARM7_DRAWING_TIP, atol=1e-6)
    assert np.linalg.norm(X_WT.rotation().matrix()[:, 2] - [1, 0, 0]) < 1e-6
    # Really a different arm: other mass and other reach.
    m7 = plant.CalcTotalMass(arm7.context, [arm7.instance])
    m_wam = wam.plant.CalcTotalMass(wam.context, [wam.instance])
    assert abs(m7 - m_wam) > 5.0
    plant.SetPositions(arm7.context, arm7.instance, np.zeros(7))
    np.testing.assert_allclose(arm7.X_W(arm.ARM7_TIP_FRAME).translation(), [0, 0, 1.35],
                               atol=1e-12)
    assert arm7.query().ComputePointPairPenetration() == []


def test_two_arms_named_and_placed():
    plant = MultibodyPlant(0.0)
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.5), [1.0, -2.0, 0.1])
    left = arm.AddArm(plant, arm.WAM_MODEL_URL, name="left")
    right = arm.AddArm(plant, arm.ARM7_MODEL_URL, X_WB=X_WB, name="right")
    plant.Finalize()
    assert plant.GetModelInstanceName(left) == "left"
    assert plant.GetModelInstanceName(right) == "right"
    context = plant.CreateDefaultContext()
    X = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("base", right))
    assert X.IsNearlyEqualTo(X_WB, 1e-14)
    assert plant.num_actuators() == 14


# --- loading errors ----------------------------------------------------------

def test_models_found_through_models_dir():
    path = arm.resolve_model(arm.WAM_MODEL_URL)
    assert path == str((models_dir() / "wam7" / "wam7.urdf").resolve())
    assert arm.resolve_model(Path(path)) == path
    assert "importlib" not in Path(arm.__file__).read_text()


def test_corrupt_and_missing_files_raise_clear_errors(tmp_path):
    source = Path(arm.resolve_model(arm.WAM_MODEL_URL)).read_text()
    corrupt = tmp_path / "corrupt.urdf"
    corrupt.write_text(source[: len(source) // 2])
    with pytest.raises(ValueError, match="corrupt.urdf.*could not be parsed"):
        arm.AddArm(MultibodyPlant(0.0), corrupt)
    missing = tmp_path / "missing.urdf"
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        arm.AddArm(MultibodyPlant(0.0), missing)
    with pytest.raises(FileNotFoundError, match="nothere.urdf"):
        arm.resolve_model("package://drake_flowfield_models/nothere.urdf")
    with pytest.raises(ValueError, match="nosuchpackage"):
        arm.resolve_model("package://nosuchpackage/x.urdf")
    with pytest.raises(ValueError, match="neither a .urdf nor a .sdf"):
        arm.resolve_model(tmp_path / "x.obj")
    unactuated = tmp_path / "unactuated.urdf"
    unactuated.write_text(source.split("<!-- Transmissions")[0] + "</robot>\n")
    with pytest.raises(ValueError, match="unactuated.urdf.*no actuators"):
        arm.AddArm(MultibodyPlant(0.0), unactuated)
    finalized = MultibodyPlant(0.0)
    finalized.Finalize()
    with pytest.raises(ValueError, match="finalized"):
        arm.AddArm(finalized)


@pytest.mark.skipif(os.geteuid() == 0, reason="root can read unreadable files")
def test_unreadable_file(tmp_path):
    path = tmp_path / "locked.urdf"
    path.write_text("<robot/>")
    path.chmod(0)
    with pytest.raises(FileNotFoundError, match="locked.urdf.*not readable"):
        arm.resolve_model(path)


def test_gravity_compensation_holds_the_drawing_posture():
    """u = -tau_g(q0), fed through the actuation port, keeps the arm at q0:
    the actuators are ordered like the velocities and act on the joints."""
    from pydrake.systems.analysis import Simulator

    scene = Scene()
    plant, instance = scene.plant, scene.instance
    plant.SetPositions(scene.context, instance, arm.WAM_DRAWING_POSTURE)
    tau_g = plant.CalcGravityGeneralizedForces(scene.context)
    u = plant.MakeActuationMatrix().T @ -tau_g
    plant.get_actuation_input_port(instance).FixValue(scene.context, u)
    simulator = Simulator(scene.diagram, scene.root_context)
    simulator.AdvanceTo(0.5)
    drift = plant.GetPositions(scene.context, instance) - arm.WAM_DRAWING_POSTURE
    assert np.max(np.abs(drift)) < 1e-6
    # Without compensation the arm falls: J2 moves by more than 0.05 rad.
    plant.get_actuation_input_port(instance).FixValue(scene.context, np.zeros(7))
    plant.SetPositions(scene.context, instance, arm.WAM_DRAWING_POSTURE)
    plant.SetVelocities(scene.context, instance, np.zeros(7))
    scene.root_context.SetTime(0.0)
    simulator.Initialize()
    simulator.AdvanceTo(0.5)
    fall = plant.GetPositions(scene.context, instance) - arm.WAM_DRAWING_POSTURE
    assert np.max(np.abs(fall)) > 0.05
