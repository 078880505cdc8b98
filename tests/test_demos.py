"""Demonstrations: differentiation, files, and letters mapped onto the board."""

import numpy as np
import pytest

from drake_flowfield import InputError, demonstrations_to_xy, load_letter
from drake_flowfield.data.demos import load_demonstrations, save_demonstrations
from drake_flowfield.data.strokes import BoardFrame, letter_to_board


def _circle(n=200, dt=0.01):
    t = np.arange(n) * dt
    return t, np.column_stack([np.cos(t), np.sin(t), 0.1 * t])


def test_differentiation_is_second_order_accurate():
    t, x = _circle()
    X, V = demonstrations_to_xy([x], dt=0.01)
    exact = np.column_stack([-np.sin(t), np.cos(t), np.full_like(t, 0.1)])
    assert np.abs(V - exact).max() < 1e-4
    X, V = demonstrations_to_xy([x], times=[t])
    assert np.abs(V - exact).max() < 1e-4
    noisy = x + np.random.default_rng(0).normal(scale=1e-4, size=x.shape)
    _, V_raw = demonstrations_to_xy([noisy], dt=0.01)
    _, V_sg = demonstrations_to_xy([noisy], dt=0.01, smoothing_window=21)
    err_raw, err_sg = np.abs(V_raw - exact).mean(), np.abs(V_sg - exact).mean()
    print(f"\nmean velocity error with 0.1 mm noise: raw {err_raw:.2e}, Savitzky-Golay {err_sg:.2e}")
    assert err_sg < 0.3 * err_raw


@pytest.mark.parametrize("kwargs, match", [
    (dict(demos=[], dt=0.01), "empty"),
    (dict(demos=[np.zeros((2, 2))], dt=0.01), "at least 3"),
    (dict(demos=[np.zeros((10, 2)), np.zeros((10, 3))], dt=0.01), "coordinates"),
    (dict(demos=[np.full((10, 2), np.nan)], dt=0.01), "NaN"),
    (dict(demos=[np.zeros((10, 2))], dt=0.0), "period must be a finite number > 0"),
    (dict(demos=[np.zeros((10, 2))], dt=-1.0), "period must be a finite number > 0"),
    (dict(demos=[np.zeros((10, 2))]), "exactly one"),
    (dict(demos=[np.zeros((10, 2))], times=[np.zeros(10)]), "strictly increasing"),
    (dict(demos=[np.zeros((10, 2))], dt=0.01, smoothing_window=4), "odd int"),
])
def test_bad_demonstrations(kwargs, match):
    with pytest.raises(ValueError, match=match):
        demonstrations_to_xy(**kwargs)


def test_only_input_errors_of_differentiation_are_relabelled(monkeypatch):
    """A demonstration's InputError is named after it; any other ValueError is a bug and
    propagates as it is."""
    from drake_flowfield import InputError
    from drake_flowfield.data import demos as demos_module

    with pytest.raises(InputError, match=r"^demos\[1\]: t: sample times must be finite"):
        demonstrations_to_xy([np.zeros((5, 2)), np.zeros((5, 2))],
                             times=[np.arange(5.0), np.array([0.0, 1.0, 1.0, 2.0, 3.0])])

    def buggy(*args, **kwargs):
        raise ValueError("a bug in differentiation")
    monkeypatch.setattr(demos_module, "differentiate", buggy)
    with pytest.raises(ValueError, match="^a bug in differentiation$") as info:
        demonstrations_to_xy([np.zeros((5, 2))], dt=0.01)
    assert not isinstance(info.value, InputError)


def test_npz_and_csv_round_trip(tmp_path):
    t, x = _circle(50)
    save_demonstrations(tmp_path / "d.npz", [x, x[:30]], dt=0.01)
    demos, times = load_demonstrations(tmp_path / "d.npz")
    assert [d.shape for d in demos] == [(50, 3), (30, 3)]
    np.testing.assert_array_equal(demos[0], x)
    np.testing.assert_allclose(times[1], t[:30])
    rows = ["demo,t,x,y,z"] + [",".join([str(i)] + [repr(float(v)) for v in (ti, *p)])
                               for i, d in enumerate([x, x[:30]]) for ti, p in zip(t, d)]
    (tmp_path / "d.csv").write_text("\n".join(rows))
    demos, times = load_demonstrations(tmp_path / "d.csv")
    np.testing.assert_array_equal(demos[1], x[:30])


@pytest.mark.parametrize("name, content, match", [
    ("a.txt", "x", "unknown demonstration format"),
    ("a.csv", "demo,x,y\n0,1,2\n", "header must start"),
    ("a.csv", "demo,t,x\n0,0,1\n0,0.1,nan\n0,0.2,1\n", "line 3, column .x.: nan"),
    ("a.csv", "demo,t,x\n0,0,1\n0,0,2\n0,0.2,1\n", "strictly increasing"),
    ("a.csv", "demo,t,x\n0,0,1\n0,0.1,abc\n", "line 3, column .x.: .abc. is not a number"),
    ("a.npz", b"PK\x03\x04garbage", "not a readable .npz"),
])
def test_bad_demonstration_files(tmp_path, name, content, match):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(ValueError, match=match):
        load_demonstrations(path)


def test_npz_with_pickled_object_is_refused(tmp_path):
    np.savez(tmp_path / "p.npz", demo_0=np.array([{"a": 1}], dtype=object), dt=0.01)
    with pytest.raises(ValueError, match="not a readable|not numeric"):
        load_demonstrations(tmp_path / "p.npz")


def test_missing_demonstration_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no file"):
        load_demonstrations(tmp_path / "none.npz")


@pytest.mark.parametrize("name", ["A", "B"])
def test_letters_on_the_board_never_meet_themselves(name):
    board = BoardFrame(origin_W=np.array([0.8, 0.0, 0.45]))
    letter = load_letter(name)
    paths = letter_to_board(letter.demos[:6], board, height=0.16, dt=letter.dt)
    for p in paths:
        height = p[:, 2].max() - p[:, 2].min()
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        # Parts more than 10 cm apart along the path (a sharp apex is a cusp, not a crossing).
        apart = np.abs(s[:, None] - s[None]) > 0.10
        print(f"\n{name}: height {height * 100:.1f} cm, closest approach of distant parts "
              f"{d[apart].min() * 1000:.1f} mm, lifted {np.mean(p[:, 0] < 0.799):.0%}")
        assert 0.12 <= height <= 0.17
        # Every later stroke that meets the letter is on a layer 3 cm above it.
        assert d[apart].min() > 0.02
        assert p[0, 0] == pytest.approx(0.8) and np.all(p[:, 0] <= 0.8 + 1e-12)


def _first_lift(p, lifted):
    """Index of the first sample lifted more than ``lifted`` [m] off the board (x = 0.8)."""
    return int(np.argmax(0.8 - p[:, 0] > lifted))


def test_the_pen_lifts_at_the_same_place_in_every_demonstration_and_not_too_fast():
    """docs/method.md, section 10: the lifts are taken at the same fraction of the arc
    length, so every demonstration of A lifts near its apex (by samples, demonstration 0
    lifted 5 cm below it); with the handwriting's dt the pen moves off and onto the board
    at most MAX_LIFT_SPEED."""
    from drake_flowfield.data.strokes import MAX_LIFT_SPEED

    board = BoardFrame(origin_W=np.array([0.8, 0.0, 0.45]))
    letter = load_letter("A")
    paths = letter_to_board(letter.demos[:5], board, height=0.16, lift_height=0.05,
                            dt=letter.dt)
    apex = [p[np.argmax(p[:, 2])] for p in paths]
    lifts = [p[_first_lift(p, 0.025)] for p in paths]            # half-way up
    far = [np.linalg.norm((q - a)[1:]) for q, a in zip(lifts, apex)]
    speed = [np.abs(np.diff(p[:, 0])).max() / letter.dt for p in paths]
    print(f"\nA: half-way up {np.round(np.array(far) * 1e3, 1)} mm from the apex on the "
          f"board; lift speed at most {max(speed):.3f} m/s (limit {MAX_LIFT_SPEED})")
    assert max(far) <= 0.02
    assert max(speed) <= MAX_LIFT_SPEED * (1 + 1e-9)
    for p, q in zip(paths, letter_to_board(letter.demos[:5], board, height=0.16,
                                           lift_height=0.05)):
        np.testing.assert_array_equal(p[:, 1:], q[:, 1:])       # the board path is kept
    for bad in (0.0, -0.01, np.nan):
        with pytest.raises(InputError, match="dt"):
            letter_to_board(letter.demos[:2], board, dt=bad)
        with pytest.raises(InputError, match="max_lift_speed"):
            letter_to_board(letter.demos[:2], board, dt=0.01, max_lift_speed=bad)


def test_groups_give_each_sample_its_demonstration():
    _, x = _circle(20)
    X, V, groups = demonstrations_to_xy([x, x[:5], x[:7]], dt=0.01, return_groups=True)
    np.testing.assert_array_equal(groups, [0] * 20 + [1] * 5 + [2] * 7)
    X2, V2 = demonstrations_to_xy([x, x[:5], x[:7]], dt=0.01)
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(V, V2)
