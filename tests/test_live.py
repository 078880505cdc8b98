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
        # The end: the page stays up until a browser has read it.
        page.update("ended", "The run is over: Stop pressed.")
        assert not page.wait_read(0.01)
        status = json.loads(urllib.request.urlopen(page.url + "/status").read())
        assert status["state"] == "ended" and page.wait_read(0.01)
    finally:
        page.close()
