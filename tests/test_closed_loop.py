"""Closed-loop tests of the WAM (and arm7) in Drake, headless, with numbers.

Each test builds one diagram and simulates a few seconds at the 1 ms plant step;
the measured numbers are printed (run with -s to see them).
"""

import numpy as np
import pytest

from drake_flowfield.robot.arm import (
    ARM7_MODEL_URL,
    ARM7_TIP_FRAME,
    R_WT_PEN_FORWARD,
    WAM_BOARD,
    WAM_DRAWING_POSTURE,
    SolveTipIK,
)
from drake_flowfield.robot.diagram import MakeArmDiagram, simulate, write_graphviz
from drake_flowfield.learning.fields import CircleField
from drake_flowfield.robot.systems import GraspSegment, PushSegment
from drake_flowfield.robot.systems.impedance import rotation_error


def _tip_poses(built, q):
    ctx = built.plant.CreateDefaultContext()
    out = []
    for qi in q:
        built.plant.SetPositions(ctx, built.instance, qi)
        out.append(built.tip_frame.CalcPoseInWorld(ctx))
    return out


def _orientation_error_deg(built, q, R_WD, stride=1):
    return np.degrees([np.linalg.norm(rotation_error(X.rotation().matrix(), R_WD))
                       for X in _tip_poses(built, q[::stride])])


def _check_torques(built, r, label):
    limits = built.systems["controller"].effort_limits
    ratio = np.abs(r["tau"]).max(axis=0) / limits
    print(f"{label}: peak |tau| / effort limit per joint = {np.round(ratio, 3)}")
    assert np.all(np.isfinite(r["tau"]))
    assert np.all(ratio <= 1.0 + 1e-12)
    assert np.max(r["fault"]) == 0.0
    return ratio


def test_gravity_compensation_holds_the_drawing_posture():
    built = MakeArmDiagram(None)  # field=None, no hold: gravity compensation only
    r = simulate(built, 5.0)
    drift = np.linalg.norm(r["p_WT"] - r["p_WT"][0], axis=1)
    print(f"gravity compensation: tip drift over 5 s = {drift.max() * 1e3:.2e} mm "
          f"(limit 1 mm); max |v| = {np.abs(r['v']).max():.2e} rad/s")
    assert r["t"][-1] == pytest.approx(5.0)
    assert drift.max() < 1e-3
    _check_torques(built, r, "gravity compensation")
    # The compensation is really acting: the torques hold the arm against gravity.
    assert np.abs(r["tau"][-1, 1]) > 10.0


def test_hold_position_displaced_2cm_returns():
    K_h, K = 3000.0, 1500.0  # hand stiffness, and the controller's default K_trans
    probe = MakeArmDiagram(None, p_WT_hold="initial", with_board=False)
    X0 = _tip_poses(probe, [probe.q0])[0]
    p0 = X0.translation()
    # The hand grasps the tip, moves 3 cm sideways on the board plane (min jerk, 0.5 s),
    # holds, and lets go at t = 1.1 s; at equilibrium the tip is 2 cm off.
    d_hand = 0.02 * (K + K_h) / K_h
    p1 = p0 + [0.0, d_hand, 0.0]
    grasp = GraspSegment(0.1, 1.1, np.array([p0, p1, p1]), times=[0.1, 0.6, 1.1],
                         K_h=K_h, D_h=50.0)
    built = MakeArmDiagram(None, p_WT_hold="initial", with_board=False, segments=[grasp])
    r = simulate(built, 3.1)
    t = r["t"]
    e = r["p_WT"] - p0
    dist = np.linalg.norm(e, axis=1)
    release = np.searchsorted(t, 1.1)
    after = slice(release, None)
    displaced = dist[release - 1]
    overshoot = max(0.0, -np.min(e[after, 1]))  # beyond the hold point, on the other side
    outside = np.where(dist[after] > 1e-3)[0]
    t_return = t[after][outside[-1]] - 1.1 + 1e-3 if len(outside) else 0.0
    ang = _orientation_error_deg(built, r["q"], X0.rotation().matrix(), stride=2)
    print(f"hold: displaced {displaced * 1e3:.2f} mm by the hand; returned within 1 mm "
          f"{t_return:.3f} s after release (limit 2 s); overshoot {overshoot * 1e3:.3f} mm "
          f"(limit 2 mm); max orientation error {ang.max():.3f} deg (limit 1 deg); "
          f"final error {dist[-1] * 1e3:.4f} mm")
    assert displaced > 0.0195
    assert t_return < 2.0
    assert overshoot < 2e-3
    assert ang.max() < 1.0
    assert dist[-1] < 1e-4
    assert np.max(np.abs(r["f_human"][after])) == 0.0
    _check_torques(built, r, "hold")


def test_tracking_the_circle_on_the_board():
    center = np.array([WAM_BOARD.drawing_x, 0.0, WAM_BOARD.center[2]])
    radius, speed = 0.10, 0.10
    field = CircleField(center, [1.0, 0.0, 0.0], radius, speed, gain=5.0)
    probe = MakeArmDiagram(None, with_board=False)
    ctx = probe.plant.CreateDefaultContext()
    q0 = SolveTipIK(probe.plant, ctx, probe.tip_frame, center + [0.0, radius, 0.0],
                    R_WT_PEN_FORWARD, q_guess=WAM_DRAWING_POSTURE)
    built = MakeArmDiagram(field, q0=q0, field_period=0.01, max_speed=0.0)
    duration, settle = 6.0, 1.0  # starts on the circle at rest; judged after 1 s
    r = simulate(built, duration)
    m = r["t"] >= settle
    dist = field.distance(r["p_WT"][m])
    v_field = np.array([field.velocity(p) for p in r["p_WT"][m]])
    v_err = np.linalg.norm(r["v_WT"][m] - v_field, axis=1)
    rms_d = np.sqrt(np.mean(dist**2))
    rms_v = np.sqrt(np.mean(v_err**2)) / speed
    off_plane = np.abs(r["p_WT"][m, 0] - WAM_BOARD.drawing_x)
    laps = np.sum(np.linalg.norm(r["v_WT"][m], axis=1)) * 1e-3 / (2 * np.pi * radius)
    print(f"circle: RMS distance to the circle {rms_d * 1e3:.3f} mm (limit 3 mm), max "
          f"{dist.max() * 1e3:.3f} mm; RMS velocity error {rms_v * 100:.2f} % of the speed "
          f"(limit 10 %); max off the drawing plane {off_plane.max() * 1e3:.3f} mm; "
          f"{laps:.2f} laps in {duration - settle:.0f} s")
    assert rms_d < 3e-3
    assert rms_v < 0.10
    assert laps > 0.7
    _check_torques(built, r, "circle")
    assert np.max(r["source_fault"]) == 0.0


def test_push_on_the_elbow_moves_the_elbow_not_the_tip():
    push = PushSegment(0.2, 1.2, [0.0, 20.0, 0.0])
    built = MakeArmDiagram(None, p_WT_hold="initial", with_board=False, segments=[push],
                           human_frame="forearm_link")
    p0 = _tip_poses(built, [built.q0])[0].translation()
    r = simulate(built, 1.5)
    elbow = np.linalg.norm(r["p_WH"] - r["p_WH"][0], axis=1).max()
    tip = np.linalg.norm(r["p_WT"] - p0, axis=1).max()
    f = np.linalg.norm(r["f_human"], axis=1)
    print(f"elbow push 20 N for 1 s: elbow moved {elbow * 1e3:.1f} mm (needs > 10 mm), "
          f"tip moved {tip * 1e3:.2f} mm (limit 5 mm)")
    assert f.max() == pytest.approx(20.0)
    assert np.sum(f > 0) * 1e-3 == pytest.approx(1.0, abs=2e-3)
    assert elbow > 0.01
    assert tip < 5e-3
    _check_torques(built, r, "elbow push")


def test_second_arm_holds_a_position():
    built = MakeArmDiagram(None, model=ARM7_MODEL_URL, tip_frame=ARM7_TIP_FRAME,
                           p_WT_hold="initial", with_board=False,
                           segments=[PushSegment(0.2, 0.7, [0.0, 10.0, -10.0])])
    X0 = _tip_poses(built, [built.q0])[0]
    r = simulate(built, 2.0)
    dist = np.linalg.norm(r["p_WT"] - X0.translation(), axis=1)
    pushed = dist[np.searchsorted(r["t"], 0.7) - 1]
    ang = _orientation_error_deg(built, r["q"], X0.rotation().matrix(), stride=5)
    print(f"arm7: pushed {pushed * 1e3:.2f} mm by 14 N, final error {dist[-1] * 1e3:.4f} mm, "
          f"max orientation error {ang.max():.3f} deg")
    assert pushed > 5e-3  # the push does displace it (K = 1500 N/m: ~9 mm)
    assert dist[-1] < 1e-3
    _check_torques(built, r, "arm7 hold")


def test_diagram_export(tmp_path):
    built = MakeArmDiagram(CircleField([0.82, 0, 0.42], [1, 0, 0], 0.1, 0.1),
                           segments=[PushSegment(0.0, 1.0, [1.0, 0, 0])],
                           estimator_cutoff_hz=30.0)
    svg = write_graphviz(built.diagram, tmp_path / "sub" / "arm.dot")
    text = (tmp_path / "sub" / "arm.dot").read_text()
    assert text.startswith("digraph")
    for name in ("flow_field_source", "impedance_controller", "human", "tip_state", "plant"):
        assert name in text
    if svg is not None:
        assert svg.read_text().lstrip().startswith("<?xml") or "<svg" in svg.read_text()
    print(f"diagram export: {len(text)} characters of dot; svg = {svg}")
