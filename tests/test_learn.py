"""learn_from_demonstrations: bad data refused before fitting, one line naming the fix; a
short demonstration warned of; the CLI's ``learn`` and the Python function give one skill."""

import json
import warnings

import numpy as np
import pytest

import drake_flowfield
from drake_flowfield import InputError
from drake_flowfield.cli import main
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.learn import (DemonstrationWarning, check_demonstrations,
                                            learn_from_demonstrations)


def _arc(n=120, dt=0.01, scale=1.0, d=3, shift=0.0):
    """One demonstration of a planar arc in the board's plane [m] (d=3) or the plane (d=2)."""
    t = dt * np.arange(n)
    a = np.pi * t / t[-1]
    xy = np.column_stack([0.1 * np.cos(a), 0.1 * np.sin(a) + shift])
    x = xy if d == 2 else np.column_stack([np.full(n, 0.6), xy[:, 0], 0.5 + xy[:, 1]])
    return scale * x, t


def _demos(k=3, **kw):
    out = [_arc(shift=0.002 * i, **kw) for i in range(k)]
    return [x for x, _ in out], [t for _, t in out]


def test_fewer_than_three_coordinates_need_dim_2():
    demos, times = _demos(d=2)
    with pytest.raises(InputError, match=r"have 2 coordinates; a skill for the arm needs 3 "
                                         r".*learn --dim 2") as err:
        check_demonstrations(demos, times)
    assert "\n" not in str(err.value)
    assert check_demonstrations(demos, times, dim=2) == []


def test_millimetres_are_refused_with_the_units():
    demos, times = _demos(scale=1000.0)
    with pytest.raises(InputError, match=r"span 200 m along y, more than 2 m: positions must be "
                                         r"in metres \(millimetres\? divide by 1000\)"):
        check_demonstrations(demos, times)


def test_too_few_samples_are_refused():
    demos, times = _demos()
    with pytest.raises(InputError, match=r"demos\[1\]: 9 samples; a demonstration needs at "
                                         r"least 10"):
        check_demonstrations([demos[0], demos[1][:9]], [times[0], times[1][:9]])
    with pytest.raises(InputError, match=r"360 samples are too few for 100 components \(need at "
                                         r"least 400, 4 per component in 3 dimensions\)"):
        learn_from_demonstrations(demos, times, n_components=100)


def test_a_short_demonstration_is_warned_of():
    demos, times = _demos()
    demos[2], times[2] = demos[2][:50], times[2][:50]
    notes = check_demonstrations(demos, times)
    assert notes == ["warning: demonstration 2 lasts 0.49 s, less than half the median duration "
                     "1.19 s (cut short?)"]
    with pytest.warns(DemonstrationWarning, match="demonstration 2 lasts 0.49 s"):
        learned = learn_from_demonstrations(demos, times, n_components=4)
    assert learned.notes == notes and any(notes[0] in line for line in learned.report())


def test_the_cli_and_the_python_function_learn_one_skill(tmp_path, capsys):
    demos, times = _demos()
    path = tmp_path / "arc.npz"
    drake_flowfield.save_demonstrations(path, demos, dt=0.01)
    loaded, loaded_times = drake_flowfield.load_demonstrations(path)
    assert main(["learn", str(path), "--out", str(tmp_path / "cli.json"), "--name", "arc"]) == 0
    printed = capsys.readouterr().out.splitlines()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        learned = drake_flowfield.learn_from_demonstrations(loaded, loaded_times, name="arc")
    learned.field.save(tmp_path / "py.json")
    cli = json.loads((tmp_path / "cli.json").read_text())
    py = json.loads((tmp_path / "py.json").read_text())
    assert cli == py
    assert printed[:-3] == learned.report()      # then where the WAM reaches, its figure, the file
    assert printed[-3].startswith("  the WAM (pen along +x) reaches x 0.64..1.03")
    assert printed[-3].endswith(f"its start, {learned.field.n_components_} component means "
                                "and end are reached")
    figure = tmp_path / "cli_reach.png"
    assert printed[-2] == f"  drew the skill beside where the WAM reaches: {figure}"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000
    field = FlowField.load(tmp_path / "cli.json")
    np.testing.assert_allclose(field.end_points_[0], np.mean([d[-1] for d in demos], axis=0),
                               atol=1e-9)


@pytest.mark.parametrize("make, message", [
    (lambda: _demos(d=2), "have 2 coordinates; a skill for the arm needs 3"),
    (lambda: _demos(scale=1000.0), "positions must be in metres"),
])
def test_learn_refuses_in_one_line_with_status_2(tmp_path, capsys, make, message):
    demos, times = make()
    path = tmp_path / "bad.npz"
    drake_flowfield.save_demonstrations(path, demos, dt=0.01)
    assert main(["learn", str(path), "--out", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "s.json").exists()
