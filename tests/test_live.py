"""``drake-flowfield live`` without a browser: the live scenario, the teleop's sliders,
bad input (one line, exit 2), Ctrl-C. The browser itself: tests/test_browser.py."""

import signal
import socket
import subprocess
import sys

import numpy as np
import pytest

from drake_flowfield.cli import main
from drake_flowfield.experiments.config import load_scenario
from drake_flowfield.experiments.live import (LIVE_EXTRA_KEYS, LIVE_MAX_SPEED, MAX_LAG,
                                              live_scenario)
from drake_flowfield.experiments.runs import RUN_KEYS
from drake_flowfield.resources import examples_dir


def test_a_live_scenario_has_no_script_and_the_speed_bound():
    cfg = load_scenario(examples_dir() / "stop_and_switch_unbounded.yaml")
    assert cfg.grasps and cfg.max_speed == 0
    live = live_scenario(cfg, weighting="gated", torque_period=0.01)
    assert live.name == "live_stop_and_switch_unbounded" and live.weighting == "gated"
    assert live.grasps == [] and live.pushes == [] and live.torque_period == 0.01
    assert live.max_speed == LIVE_MAX_SPEED == 0.25
    assert cfg.grasps and cfg.max_speed == 0                    # the given one is unchanged
    cfg.max_speed = 0.1
    assert live_scenario(cfg).max_speed == 0.1                 # a scenario's own bound stays


def test_the_teleop_reads_the_sliders_into_its_command():
    from pydrake.systems.analysis import Simulator

    from drake_flowfield.experiments.live import open_meshcat
    from drake_flowfield.robot.live import SLIDERS, MeshcatHandTeleop

    meshcat = open_meshcat(0)
    teleop = MeshcatHandTeleop(meshcat, [0.6, 0.0, 0.5], [0.3, -0.4, 0.1], [0.8, 0.4, 0.9])
    simulator = Simulator(teleop)
    context = simulator.get_mutable_context()
    teleop.GetInputPort("p_WH").FixValue(context, [0.7, 0.1, 0.45])
    simulator.Initialize()
    np.testing.assert_allclose(teleop.GetOutputPort("command").Eval(context), [0.6, 0, 0.5, 0])
    meshcat.SetSliderValue(SLIDERS[2][0], 0.62)            # as a browser's drag would
    simulator.AdvanceTo(0.05)
    np.testing.assert_allclose(teleop.GetOutputPort("command").Eval(context), [0.6, 0, 0.62, 0])
    assert teleop.GetOutputPort("stop").Eval(context)[0] == 0.0


def test_a_port_in_use_is_one_line_and_exit_2(tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("localhost", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["live", "--port", str(port), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("drake-flowfield: error: --port: ") and f"port {port} is in use" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()            # refused before anything was done


@pytest.mark.parametrize("text, message", [
    (None, "no file"),
    ("name: x\nweighting: nope\n", "unknown scheme"),
    ("skills: [{name: Z}]\n", "unknown skill"),
    ("name: [unclosed\n", "s.yaml:2:1: scenario YAML syntax error"),
])
def test_a_scenario_that_does_not_load_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "s.yaml"
    if text is not None:
        path.write_text(text)
    assert main(["live", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("drake-flowfield: error: ") and message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["--port", "80"], "--port"),
    (["--realtime-rate", "-1"], "--realtime-rate"),
])
def test_bad_live_options_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    assert main(["live", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("drake-flowfield: error: ") and message in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def test_ctrl_c_ends_a_live_run_cleanly_and_writes_its_log(line_scenario, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "drake_flowfield.cli", "live",
                             str(line_scenario), "--out", str(out), "--no-wait",
                             "--port", str(_free_port()), "--report-period", "0.5"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in proc.stdout:               # 1.5 s simulated, whatever the machine's speed
            lines.append(line)
            if "realtime rate" in line and float(line.split("t = ")[1].split()[0]) >= 1.5:
                break
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    text = "".join(lines) + rest
    print(text)
    assert proc.returncode == 0, text
    assert "interrupted at t = " in text and "Traceback" not in text
    log = np.load(out / "live_line_gated.npz")
    assert set(log.files) == set(RUN_KEYS) | set(LIVE_EXTRA_KEYS)
    assert log["t"][-1] > 1.0 and log["q"].shape == (len(log["t"]), 7)
    assert not np.any(log["grasping"])                  # no browser: no grasp


def test_after_a_stall_the_pacing_does_not_catch_up(line_scenario, tmp_path):
    """A stall of the machine (here 0.6 s inside the loop) is not made up by running faster
    than real time afterwards; the report says a lag was forgotten."""
    import time

    from drake_flowfield.experiments._jobs import Progress
    from drake_flowfield.experiments.live import build_live_loop, open_meshcat, run_live
    from drake_flowfield.experiments.teaching import teach_and_learn

    cfg = live_scenario(load_scenario(line_scenario))
    demos, per_scheme = teach_and_learn(cfg, tmp_path, Progress(), jobs=1)
    loop = build_live_loop(cfg, per_scheme[cfg.weighting], demos, open_meshcat(0))
    polls, lines = [], []

    def stall_once():
        polls.append(None)
        if len(polls) == 5:                     # after 0.5 s simulated
            time.sleep(0.6)
        return False
    result = run_live(loop, duration=2.0, wait=False, interrupted=stall_once,
                      report=lines.append, report_period=0.5)
    print("\n".join(lines))
    rates = [float(line.split("realtime rate ")[1].split()[0]) for line in lines
             if "realtime rate" in line]
    assert result.reason == "duration" and len(rates) == 4
    assert any("lags of more than 0.2 s forgotten" in line for line in lines)
    # After the stall (in the first 0.5 s report window) the loop got ahead of the wall
    # clock by at most MAX_LAG (a lag it may make up), not by the 0.6 s lost: an upper
    # bound, whatever the machine's speed.
    walls = [0.5 / rate for rate in rates[1:]]              # [s] per window
    assert 0.5 * len(walls) - sum(walls) <= MAX_LAG + 0.05
    assert result.realtime_rate <= 1.0


def test_the_live_page_serves_meshcat_with_its_help_and_status():
    """Without a browser: the page, its script and its status, from the server beside
    Meshcat (tests/test_browser.py drives it in Chromium)."""
    import json
    import urllib.request

    from drake_flowfield.experiments.live import open_meshcat
    from drake_flowfield.robot.live import BUTTONS, SLIDERS
    from drake_flowfield.robot.live_page import LivePage, help_lines

    meshcat = open_meshcat(0)
    page = LivePage(meshcat)
    try:
        html = urllib.request.urlopen(page.url).read().decode()
        assert "viewer.gui.open();" in html and 'id="live-help"' in html
        assert f'url = "ws://localhost:{meshcat.port()}/";' in html
        for line in help_lines():
            assert line.replace("'", "&#x27;") in html
        keys = " ".join(help_lines())
        for _, _, down, up in SLIDERS:
            assert down.replace("Key", "") in keys or down.startswith("Arrow")
        for name, _ in BUTTONS.values():
            assert name in keys
        assert len(urllib.request.urlopen(page.url + "/meshcat.js").read()) > 100_000
        status = json.loads(urllib.request.urlopen(page.url + "/status").read())
        assert status["state"] == "waiting"
        page.update("running", sim_time=2.5, realtime_rate=0.97)
        status = json.loads(urllib.request.urlopen(page.url + "/status").read())
        assert (status["state"], status["sim_time"], status["realtime_rate"]) == \
            ("running", 2.5, 0.97)
        # The last event (e.g. what a correction did) stays shown through the updates.
        assert status["note"] == "" and 'id="live-note"' in html
        page.note("corrected L over arc 0.20-0.98, up to 7.4 mm")
        page.update("running", sim_time=2.6, realtime_rate=0.97)
        status = json.loads(urllib.request.urlopen(page.url + "/status").read())
        assert status["note"] == "corrected L over arc 0.20-0.98, up to 7.4 mm"
        # The end: the page stays up until a browser has read it.
        page.update("ended", "The run is over: Stop pressed.")
        assert not page.wait_read(0.01)
        status = json.loads(urllib.request.urlopen(page.url + "/status").read())
        assert status["state"] == "ended" and page.wait_read(0.01)
    finally:
        page.close()


# ------------------------------------------------------------------ Correct
def _connected_meshcat():
    """Drake's Meshcat that reports a browser connected (``connections``, default 1), so a
    grasp holds without one; buttons are clicked as a browser's message would click them."""
    from pydrake.geometry import Meshcat

    class Connected(Meshcat):
        connections = 1

        def GetNumActiveConnections(self):
            return self.connections
    return Connected(0)


def test_a_gamepad_button_a_lost_browser_left_held_is_no_press_on_reconnection():
    """Meshcat keeps the last gamepad state a browser sent: button 0 held when the browser
    went is no new grasp when the next one connects; released and pressed again, it is."""
    from types import SimpleNamespace

    from pydrake.systems.analysis import Simulator

    from drake_flowfield.robot.live import MeshcatHandTeleop

    meshcat = _connected_meshcat()
    pad = SimpleNamespace(index=0, axes=[0.0] * 4, button_values=[1.0, 0.0, 0.0])
    meshcat.GetGamepad = lambda: pad
    teleop = MeshcatHandTeleop(meshcat, [0.6, 0.0, 0.5], [0.3, -0.4, 0.1], [0.8, 0.4, 0.9])
    simulator = Simulator(teleop)
    context = simulator.get_mutable_context()
    teleop.GetInputPort("p_WH").FixValue(context, [0.7, 0.1, 0.45])

    def grasp_after(connections):
        meshcat.connections = connections
        simulator.AdvanceTo(context.get_time() + 0.02)
        return teleop.GetOutputPort("command").Eval(context)[3]
    assert grasp_after(1) == 1.0                        # button 0 pressed: a grasp
    assert grasp_after(0) == 0.0                        # the browser is gone: let go
    assert grasp_after(1) == 0.0                        # still held: no new press
    pad.button_values = [0.0, 0.0, 0.0]
    assert grasp_after(1) == 0.0
    pad.button_values = [1.0, 0.0, 1.0]                 # grasp and Correct at once
    assert grasp_after(1) == 1.0
    assert teleop.GetOutputPort("refining").Eval(context)[0] == 1.0


def _click(meshcat, key):
    """A click of the button ``key`` of BUTTONS, as the browser sends it."""
    import msgpack

    from drake_flowfield.robot.live import BUTTONS

    meshcat._InjectWebsocketMessage(msgpack.packb({"type": "button",
                                                   "name": BUTTONS[key][0]}))


def test_the_teleop_refines_only_the_grasp_after_correct():
    from pydrake.systems.analysis import Simulator

    from drake_flowfield.robot.live import MeshcatHandTeleop

    meshcat = _connected_meshcat()
    messages = []
    teleop = MeshcatHandTeleop(meshcat, [0.6, 0.0, 0.5], [0.3, -0.4, 0.1], [0.8, 0.4, 0.9],
                               on_message=messages.append)
    simulator = Simulator(teleop)
    context = simulator.get_mutable_context()
    teleop.GetInputPort("p_WH").FixValue(context, [0.7, 0.1, 0.45])
    simulator.Initialize()

    def after(*keys):
        """(grasp, refining) one teleop period after clicking ``keys``."""
        for key in keys:
            _click(meshcat, key)
        simulator.AdvanceTo(context.get_time() + 0.02)
        return (teleop.GetOutputPort("command").Eval(context)[3],
                teleop.GetOutputPort("refining").Eval(context)[0])
    assert after() == (0.0, 0.0)
    assert after("grasp") == (1.0, 0.0)                 # a plain grasp
    assert after("release") == (0.0, 0.0)
    assert after("correct") == (0.0, 0.0)               # armed: nothing held yet
    assert after() == (0.0, 0.0)
    assert after("grasp") == (1.0, 1.0)                 # the grasp after Correct
    assert after() == (1.0, 1.0)
    assert after("grasp") == (1.0, 1.0)                 # closing again: the same correction
    assert after("release") == (0.0, 0.0)               # ends at the release
    assert after("grasp") == (1.0, 0.0)                 # the next grasp is a plain one
    assert after("release") == (0.0, 0.0)
    # Correct while a plain grasp holds: Grasp again (the hand closes where it is) corrects.
    assert after("grasp") == (1.0, 0.0)
    assert after("correct") == (1.0, 0.0)
    assert after("grasp") == (1.0, 1.0)
    meshcat.connections = 0                             # a lost browser lets go, and ends it
    assert after() == (0.0, 0.0)
    assert sum("Correct at" in m for m in messages) == 2
    assert sum(m.endswith("a correction: guide the tip along the skill") for m in messages) == 3


def _bulged(path, s, u0, u, height):
    """The point at arc fraction ``u`` of a path (M, 3) [m] of arc length ``s`` (M,) [m],
    raised in z by a hump ``height`` [m] high from ``u0`` to 80 % of the way to the end."""
    p = path[min(int(np.searchsorted(s, u * s[-1])), len(path) - 1)].copy()
    p[2] += height * np.sin(np.pi * min((u - u0) / (0.8 * (1.0 - u0)), 1.0)) ** 2
    return p


def test_a_live_correction_refines_the_skill_and_a_pull_leaves_it(line_scenario, tmp_path):
    """The line's arch, live: Correct, a grasp while it draws, the hand guides the tip 2 cm
    above the rest of the arch, release: the skill is refined and the arm goes on with it.
    Then a correction that lifts the tip 8 cm out of the region: a pull, nothing changed.
    Then a plain grasp."""
    from pydrake.systems.analysis import Simulator

    from drake_flowfield.experiments._jobs import Progress
    from drake_flowfield.experiments.live import build_live_loop, live_logs
    from drake_flowfield.experiments.runs import refined_skills
    from drake_flowfield.experiments.teaching import teach_and_learn
    from drake_flowfield.learning.refine import own_path
    from drake_flowfield.robot.live import SLIDERS
    from drake_flowfield.robot.systems.refiner import flow_field_of

    cfg = live_scenario(load_scenario(line_scenario))
    demos, per_scheme = teach_and_learn(cfg, tmp_path, Progress(), jobs=1)
    skills = per_scheme[cfg.weighting]
    meshcat, messages = _connected_meshcat(), []
    loop = build_live_loop(cfg, skills, demos, meshcat, on_message=messages.append)
    simulator = Simulator(loop.diagram, loop.context)
    simulator.Initialize()
    context = simulator.get_context()
    refining = loop.teleop.GetOutputPort("refining")
    teleop_context = loop.teleop.GetMyContextFromRoot(context)

    def run(dt):
        simulator.AdvanceTo(context.get_time() + dt)

    def target(p):
        for (name, *_), value in zip(SLIDERS, p):
            meshcat.SetSliderValue(name, float(value))

    def tip():
        return loop.built.tip_frame.CalcPoseInWorld(loop.built.plant.GetMyContextFromRoot(
            context)).translation().copy()
    L = skills["L"]
    P, s = own_path(L, 0)
    # The correction: Correct, then a grasp while the arch is drawn; the hand traces the
    # rest of the arch 2 cm higher (its middle), 0.1 s a waypoint, holds, lets go.
    _click(meshcat, "correct")
    run(0.4)
    assert refining.Eval(teleop_context)[0] == 0.0      # armed; no grasp yet
    _click(meshcat, "grasp")
    run(0.04)
    assert refining.Eval(teleop_context)[0] == 1.0
    u0 = s[np.argmin(np.linalg.norm(P - tip(), axis=1))] / s[-1]
    for u in np.linspace(u0, 1.0, 9)[1:]:
        target(_bulged(P, s, u0, u, 0.02))
        run(0.1)
    run(0.3)
    _click(meshcat, "release")
    run(0.04)
    t_release = context.get_time()
    assert refining.Eval(teleop_context)[0] == 0.0
    run(0.1)
    (c,) = loop.refiner.corrections(context)
    print(f"grasped at arc {u0:.2f}: {c}")
    assert c["kind"] == "correction" and c["skill"] == "L"
    assert c["t"][0] == pytest.approx(0.42, abs=0.02)
    assert c["t"][1] == pytest.approx(t_release - 0.02, abs=0.03)
    assert c["arc"][0] == pytest.approx(u0, abs=0.1) and c["arc"][1] > 0.9
    assert 0.004 < c["max_shift"] < 0.02                # [m] the hand's 2 cm, not all followed
    refined = flow_field_of(loop.refiner.held_field(context))
    moved = np.linalg.norm(refined.means_ - L.means_, axis=1)
    kept = np.setdiff1d(np.arange(L.n_components_), c["components"])
    print(f"components moved [mm]: {np.round(moved * 1e3, 1)}; untouched: {kept}")
    assert len(kept) >= 2 and np.all(moved[kept] == 0.0)        # before the grasp
    assert moved.max() > 0.008                          # the middle of the arch, raised
    assert messages[-1].startswith(f"corrected L over arc {c['arc'][0]:.2f}-"
                                   f"{c['arc'][1]:.2f}, up to {c['max_shift'] * 1e3:.1f} mm")
    drawn = loop.corrections.drawn(context)
    assert drawn["grasps"] == 1 and drawn["outcome"] == "correction"
    assert len(drawn["path"]) > 20 and np.ptp(drawn["path"][:, 1]) > 0.05
    # No stop: released, the arm goes on with the refined field to the skill's end.
    run(1.5)
    np.testing.assert_allclose(tip(), P[-1], atol=0.005)
    # The pull: Correct, grasp at rest, lift 8 cm, release: the field is left as it was.
    _click(meshcat, "correct")
    run(0.04)
    _click(meshcat, "grasp")
    run(0.1)
    target(tip() + [0.0, 0.0, 0.08])
    run(0.6)
    _click(meshcat, "release")
    run(0.1)
    first, pull = loop.refiner.corrections(context)
    assert first == c and pull["kind"] == "pull"
    assert flow_field_of(loop.refiner.held_field(context)) is refined
    assert messages[-1].startswith("a pull, not a correction (grasp ") and \
        messages[-1].endswith("the grasp left the skill's region; the skill is unchanged")
    assert loop.corrections.drawn(context)["outcome"] == "pull"
    # And the next grasp is a plain one: no refining, no release for the refiner.
    _click(meshcat, "grasp")
    run(0.1)
    assert refining.Eval(teleop_context)[0] == 0.0
    _click(meshcat, "release")
    run(0.1)
    assert len(loop.refiner.corrections(context)) == 2
    logs = live_logs(loop, context)
    assert [e["kind"] for e in logs["corrections"]] == ["correction", "pull"]
    (name, new), = refined_skills(cfg, skills, logs).items()
    assert name == "L"
    np.testing.assert_array_equal(new.means_, refined.means_)
