"""The arm's reach checked before a run: a skill where the WAM cannot hold the pen along +x
is refused in one line naming the first unreachable point and the box where it reaches."""

import numpy as np
import pytest

from drake_flowfield import InputError
from drake_flowfield.learning.learn import learn_from_demonstrations
from drake_flowfield.robot.arm import WAM_MODEL_URL, WAM_TIP_FRAME
from drake_flowfield.robot.reach import JOINT_MARGIN, ReachModel, check_reach, reach_box, \
    skill_points


def _skill(x):
    """A small arc on a vertical plane at ``x`` [m] in front of the WAM."""
    t = 0.01 * np.arange(100)
    a = np.pi * t / t[-1]
    demos = [np.column_stack([np.full(100, x), 0.1 * np.cos(a), 0.4 + 0.1 * np.sin(a)
                              + 0.002 * i]) for i in range(3)]
    return learn_from_demonstrations(demos, [t] * 3, n_components=4).field


def test_the_wams_reach_box_holds_the_board_and_not_a_reach_at_055():
    lo, hi, center = reach_box(WAM_MODEL_URL, WAM_TIP_FRAME)
    np.testing.assert_allclose(center, [0.82, 0.0, 0.421], atol=1e-3)
    # The letter region on the drawing plane (models/README.md) is inside; x = 0.55 is not.
    assert lo[0] <= 0.76 and hi[0] >= 0.9 and lo[0] > 0.55
    assert lo[1] <= -0.12 and hi[1] >= 0.12 and lo[2] <= 0.246 and hi[2] >= 0.596
    arm = ReachModel(WAM_MODEL_URL, WAM_TIP_FRAME)
    q = arm.solve(center)
    assert q is not None
    assert np.all(q - arm.lower >= JOINT_MARGIN) and np.all(arm.upper - q >= JOINT_MARGIN)


def test_a_skill_out_of_reach_is_refused_naming_the_point_and_the_box():
    points, labels = skill_points(_skill(0.55))
    assert labels[0] == "start" and labels[-1] == "end" and len(points) == 6
    with pytest.raises(InputError, match=r"skill 'S': the arm cannot hold its tip at the start "
                                         r"\[0.55, 0.1, 0.402\] m with the pen along \+x .*"
                                         r"it reaches x 0.64\.\.1\.03, y ") as err:
        check_reach(points, labels, WAM_MODEL_URL, WAM_TIP_FRAME, what="skill 'S'")
    assert "\n" not in str(err.value)
    points, labels = skill_points(_skill(0.82))
    check_reach(points, labels, WAM_MODEL_URL, WAM_TIP_FRAME)        # on the board: reached


def test_run_refuses_a_skill_file_out_of_reach_before_simulating(tmp_path, capsys):
    from drake_flowfield.cli import main

    _skill(0.55).save(tmp_path / "near.json")
    (tmp_path / "s.yaml").write_text("name: near\nskills:\n  - {name: N, file: near.json}\n"
                                     "start_skill: N\nduration: 2.0\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("drake-flowfield: error: near: skill 'N' (near.json): the arm cannot "
                          "hold its tip at the start [0.55, ")
    assert not (tmp_path / "out").exists()
