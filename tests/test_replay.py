"""Offline HTML replays (Meshcat StaticHtml) of logged runs."""

import base64
import re

import numpy as np
import pytest

from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
from drake_flowfield.robot.replay import write_html_replay


def _commands(html: str):
    """The Meshcat commands embedded in the page (base64 msgpack blobs), decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [base64.b64decode(b) for b in blobs]


def test_replay_holds_the_animation_and_the_lines(tmp_path):
    t = np.arange(0.0, 2.0, 0.01)
    q = np.array(WAM_DRAWING_POSTURE) + 0.2 * np.sin(t)[:, None]
    q[50] = np.nan                                  # a bad log row is skipped, not fatal
    path_W = np.column_stack([0.8 + 0 * t, 0.1 * np.sin(t), 0.4 + 0.05 * t])
    out = write_html_replay(tmp_path / "r.html", t, q, fps=25.0,
                            lines={"tip_path": (path_W, (0.2, 0.6, 0.2, 1.0))})
    html = out.read_text(encoding="utf-8")
    commands = _commands(html)
    animation = [c for c in commands if b"set_animation" in c]
    print(f"\nreplay: {len(html) / 1e6:.2f} MB, {len(commands)} commands")
    assert len(animation) == 1 and b"/lines/tip_path" in b"".join(commands)
    # One keyframe per frame and per moving body (50 frames at 25 fps, one skipped).
    assert animation[0].count(b"time") >= 49 * 8
    # Self-contained: every script inline, nothing loaded from the network.
    assert "<script" in html and not re.search(r"<(script|link)[^>]+(src|href)=\"https?:", html)
    assert not list(tmp_path.glob(".r.html.*"))     # no temporary file left


@pytest.mark.parametrize("kwargs, match", [
    (dict(t=np.arange(3.0), q=np.zeros((3, 6))), "7 joints"),
    (dict(t=np.array([0.0, 0.0, 1.0]), q=np.zeros((3, 7))), "increasing"),
    (dict(t=np.arange(3.0), q=np.zeros((2, 7))), "N = len"),
    (dict(t=np.arange(3.0), q=np.zeros((3, 7)), fps=0.0), "fps"),
    (dict(t=np.arange(3.0), q=np.zeros((3, 7)), lines={"x": (np.zeros((1, 3)), (0, 0, 0, 1))}),
     "lines"),
    (dict(t=np.arange(3.0), q=np.zeros((3, 7)),
          lines={"x": (np.full((5, 3), np.nan), (0, 0, 0, 1))}), "2 finite points"),
    (dict(t=np.arange(3.0), q=np.full((3, 7), np.nan)), "no row"),
    (dict(t=np.arange(3.0), q=np.zeros((3, 7)), fps="a"), "fps"),
])
def test_replay_refuses_bad_input(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        write_html_replay(tmp_path / "r.html", **kwargs)


def test_a_second_replay_holds_none_of_the_first(tmp_path):
    t, q = np.arange(0.0, 1.0, 0.1), np.tile(WAM_DRAWING_POSTURE, (10, 1))
    line = (np.array([[0.8, 0.0, 0.4], [0.8, 0.1, 0.4]]), (1, 0, 0, 1))
    write_html_replay(tmp_path / "a.html", t, q, lines={"first_only": line})
    write_html_replay(tmp_path / "b.html", t, q, lines={"second": line})
    a = b"".join(_commands((tmp_path / "a.html").read_text(encoding="utf-8")))
    b = b"".join(_commands((tmp_path / "b.html").read_text(encoding="utf-8")))
    assert b"/lines/first_only" in a and b"/lines/first_only" not in b
    assert b"/lines/second" in b


def test_replay_refuses_a_missing_folder(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        write_html_replay(tmp_path / "no" / "r.html", np.arange(2.0), np.zeros((2, 7)))
