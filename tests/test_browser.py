"""In a real browser: ``drake-flowfield live`` driven from headless Chromium, and the
``--html`` replays opened offline.

Chromium and ChromeDriver are the distribution's (Debian's ``chromium`` and
``chromium-driver``, which ``.ci/run`` installs), driven by Selenium; nothing is
downloaded. Headless Chromium draws WebGL only with software rendering
(SwiftShader), switched on below. The tests are skipped, saying why, only where no
Chromium is installed.
"""

import io
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drake_flowfield.experiments.live import LIVE_EXTRA_KEYS
from drake_flowfield.experiments.runs import RUN_KEYS

#: Flags that work on these machines (the machine notes): no network chatter, a fresh
#: profile (added per browser), software WebGL.
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync",
                  "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                  "--window-size=900,700")


def _executable(*candidates):
    for c in candidates:
        found = shutil.which(c) if "/" not in c else (c if Path(c).is_file() else None)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def chromium():
    """(chromium, chromedriver) paths; the test is skipped where either is missing."""
    browser = _executable("/usr/bin/chromium", "chromium", "chromium-browser")
    driver = _executable("/usr/bin/chromedriver", "chromedriver")
    if browser is None or driver is None:
        pytest.skip("no Chromium and ChromeDriver installed (Debian: apt-get install chromium "
                    "chromium-driver; .ci/run does)")
    return browser, driver


@pytest.fixture
def browser(chromium, tmp_path):
    """``browser()`` starts a headless Chromium (a Selenium driver); all are quit after."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    drivers = []

    def start():
        options = webdriver.ChromeOptions()
        options.binary_location = chromium[0]
        for flag in CHROMIUM_FLAGS:
            options.add_argument(flag)
        options.add_argument(f"--user-data-dir={tmp_path / f'profile{len(drivers)}'}")
        options.page_load_strategy = "eager"
        driver = webdriver.Chrome(service=Service(chromium[1]), options=options)
        driver.set_script_timeout(30)
        drivers.append(driver)
        return driver

    yield start
    for driver in drivers:
        try:
            driver.quit()
        except Exception:                       # already quit by the test
            pass


# ------------------------------------------------------------------ the page
#: The Meshcat page's three.js scene, as a summary: the objects under /drake/visualizer
#: (the arm and the board, from MeshcatVisualizer), under /live, and what the renderer
#: drew in its last frame.
SCENE_SUMMARY = """
const find = (path) => { let o = viewer.scene; for (const n of path) {
    o = o && o.children.find(c => c.name === n); } return o; };
const meshes = (o) => { let n = 0; if (o) o.traverse(c => { if (c.isMesh) n++; }); return n; };
const names = (o) => o ? o.children.map(c => c.name) : [];
const live = find(["live"]);
return {
  arm_meshes: meshes(find(["drake", "visualizer", "wam7"])),
  board_meshes: meshes(find(["drake", "visualizer", "writing_board"])),
  live: names(live),
  regions: meshes(find(["live", "regions"])),
  demos: names(find(["live", "demos", "L"])).length,
  triangles: viewer.renderer.info.render.triangles,
  webgl: !!viewer.renderer.getContext(),
};
"""


def _wait(what, condition, timeout=60.0, period=0.2):
    """Poll ``condition()`` until it returns a true value (returned) or fail after ``timeout``."""
    end = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > end:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(period)


def _scene(driver, *required):
    """The scene summary once the page holds the arm (and the /live objects ``required``)."""
    def ready():
        try:
            s = driver.execute_script("if (typeof viewer === 'undefined') return null;"
                                      + SCENE_SUMMARY)
        except Exception:                       # the page is (re)loading
            return None
        return s if s and s["arm_meshes"] and s["triangles"] and \
            set(required) <= set(s["live"]) else None
    return _wait("the arm in the page", ready)


def _assert_not_blank(png: bytes):
    """A screenshot that shows a scene: many colours, not one flat background."""
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)
    colours = len(np.unique(image.reshape(-1, 3), axis=0))
    background = np.median(image.reshape(-1, 3), axis=0)
    differs = np.mean(np.abs(image - background).sum(axis=2) > 40)
    print(f"screenshot {image.shape[1]}x{image.shape[0]}: {colours} colours, "
          f"{differs:.0%} of the pixels away from the background")
    assert colours > 500 and differs > 0.05


# ------------------------------------------------------------------ live
class _Live:
    """``drake-flowfield live`` in a subprocess; its output lines read in a thread."""

    def __init__(self, *argv):
        with socket.socket() as s:
            s.bind(("localhost", 0))
            self.port = s.getsockname()[1]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "drake_flowfield.cli", "live", *argv, "--port",
             str(self.port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines, self._queue = [], queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self._queue.put(line)

    def expect(self, text, timeout=60.0):
        """The next output line that holds ``text``."""
        end = time.monotonic() + timeout
        while True:
            try:
                line = self._queue.get(timeout=max(end - time.monotonic(), 0.01))
            except queue.Empty:
                pytest.fail(f"live printed no line with {text!r} in {timeout:.0f} s; it "
                            f"printed:\n{''.join(self.lines)}")
            self.lines.append(line)
            if text in line:
                return line

    def sim_time(self, line) -> float:
        """The simulated time ``t = X s`` of a line."""
        return float(line.split("t = ")[1].split()[0])

    def now(self, timeout=60.0) -> float:
        """The simulated time [s] of live's next time report after everything printed so far
        (so at least the simulated time when this was called)."""
        while True:
            try:
                self.lines.append(self._queue.get_nowait())
            except queue.Empty:
                break
        return self.sim_time(self.expect("realtime rate", timeout))

    def until(self, t, timeout=60.0) -> float:
        """Wait until live reports a simulated time of at least ``t`` [s] (returned): waits
        measured in the simulation's time, whatever the machine's speed."""
        while True:
            now = self.sim_time(self.expect("realtime rate", timeout))
            if now >= t - 1e-9:
                return now

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def _keys(driver, keys):
    """Key presses, as a person types them (Meshcat's key bindings of the controls)."""
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(driver).send_keys(keys).perform()


#: JavaScript: the dat.gui row (a Meshcat control) labelled arguments[0].
CONTROL = """
const label = [...document.querySelectorAll('span.property-name')]
    .find(s => s.textContent === arguments[0]);
if (!label) throw new Error('no control ' + arguments[0]);
const row = label.closest('li');
"""


def _press(driver, name):
    """Click the Meshcat button ``name`` (a click on its row, as dat.gui takes it)."""
    driver.execute_script(CONTROL + "row.click();", name)


def _move_slider(driver, name, delta) -> float:
    """Type the slider ``name``'s value plus ``delta`` into its number box (a change event,
    as on Enter); the value typed."""
    return float(driver.execute_script(CONTROL + """
        const box = row.querySelector('input');
        box.value = (parseFloat(box.value) + arguments[1]).toFixed(3);
        box.dispatchEvent(new Event('change'));
        return box.value;""", name, delta))


def _set_sliders(driver, p):
    """Type the target ``p`` (3,) [m] into the three target sliders' number boxes (one
    script)."""
    from drake_flowfield.robot.live import SLIDERS

    driver.execute_script("""
        const labels = [...document.querySelectorAll('span.property-name')];
        arguments[0].forEach((name, i) => {
            const box = labels.find(s => s.textContent === name).closest('li')
                .querySelector('input');
            box.value = arguments[1][i].toFixed(3);
            box.dispatchEvent(new Event('change'));
        });""", [name for name, *_ in SLIDERS], [float(v) for v in p])


def _hand_shown(driver) -> np.ndarray:
    """The hand's position (3,) [m] as the page draws it (``/live/hand``)."""
    return np.array(driver.execute_script("""
        let o = viewer.scene;
        for (const n of ["live", "hand"]) o = o && o.children.find(c => c.name === n);
        return o ? [o.position.x, o.position.y, o.position.z] : [NaN, NaN, NaN];"""))


def _reach(driver, p, tolerance=0.006):
    """Move the hand's target to ``p`` (3,) [m] and wait until the page draws the hand there:
    the target is typed again every 0.5 s, so that a slider message from the server that
    reaches a slow page after it (a grasp's) cannot leave the target elsewhere."""
    def there():
        _set_sliders(driver, p)
        time.sleep(0.5)
        return np.linalg.norm(_hand_shown(driver) - p) < tolerance
    _wait(f"the hand at {np.round(p, 3)}", there, period=0.0)


def _gamepad(driver, buttons, axes):
    """Plug in a gamepad with these button values and axes (standard mapping) as far as the
    page sees it: Meshcat's page polls ``navigator.getGamepads()`` every frame."""
    driver.execute_script("""
        const pad = {index: 0, connected: true, buttons: arguments[0].map(v => ({value: v})),
                     axes: arguments[1]};
        Object.defineProperty(navigator, 'getGamepads', {value: () => [pad],
                                                          configurable: true});""",
                          buttons, axes)


def _focus_scene(driver):
    """Give the page the keyboard (a click on the scene); the controls are already open."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    ActionChains(driver).click(driver.find_element(By.TAG_NAME, "canvas")).perform()


def _page_text(driver, element_id) -> str:
    return driver.execute_script(
        "const e = document.getElementById(arguments[0]); return e ? e.textContent : '';",
        element_id)


def _at(log, t):
    return int(np.searchsorted(log["t"], t))


def _readout(driver, name) -> float:
    """The value a read-only Meshcat slider (a readout) shows."""
    return float(driver.execute_script(CONTROL + "return row.querySelector('input').value;",
                                       name))


def test_live_in_a_browser_grasp_guide_release_disconnect_correct_stop(browser, line_scenario,
                                                                        tmp_path):
    from selenium.webdriver.common.keys import Keys

    from drake_flowfield import FlowField
    from drake_flowfield.learning.refine import own_path
    from drake_flowfield.robot.live import READOUTS

    out = tmp_path / "out"
    # Time reports every 0.1 simulated s: the test waits in simulated time.
    live = _Live(str(line_scenario), "--out", str(out), "--report-period", "0.1")
    t0 = time.monotonic()

    def step(what):
        print(f"[{time.monotonic() - t0:5.1f} s] {what}")
    try:
        page = live.expect("Live page: open ", timeout=120).split("open ")[1].split()[0]
        live.expect("waiting for a browser", timeout=120)
        driver = browser()
        driver.get(page)
        scene = _scene(driver, "demos", "regions", "hand", "target")
        step("scene")
        live.expect("running, paced to 1x real time")
        print(scene)
        assert scene["webgl"] and scene["arm_meshes"] >= 10 and scene["board_meshes"] >= 1
        assert scene["regions"] >= 5 and scene["demos"] == 1 and scene["triangles"] > 1000
        _assert_not_blank(driver.get_screenshot_as_png())
        # The page explains itself: the controls open, the keys and the gamepad mapping on
        # the page, the achieved realtime rate shown.
        assert driver.execute_script("return viewer.gui.closed") is False
        _wait("the target sliders in the open controls", lambda: driver.execute_script(
            "return [...document.querySelectorAll('span.property-name')]"
            ".some(s => s.textContent === 'hand x [m]' && s.offsetParent !== null)"))
        shown_help = _page_text(driver, "live-help")
        for words in ("S / W", "→ / ←", "↓ / ↑", "G or the button Grasp (G)",
                      "R or the button Release (R)", "C or the button Correct (C)",
                      "Gamepad: left stick", "button 0 grasps", "button 2 is Correct"):
            assert words in shown_help, (words, shown_help)
        _focus_scene(driver)
        step("controls")
        live.until(5.0)                                 # the arch is drawn; the arm rests
        status = _wait("the achieved realtime rate on the page", lambda: (
            s := _page_text(driver, "live-status")).startswith("running: t = ")
            and "achieved realtime rate" in s and s)
        shown_rate = float(status.split("achieved realtime rate ")[1].split()[0])
        assert shown_rate > 0.0, status          # (its value depends on the machine)
        # At rest at the end of the skill, in its region: the weights' sum shows 1.
        weights_name, speed_name = READOUTS["weights"][0], READOUTS["speed"][0]
        at_rest = _wait("the weights' sum shown", lambda: (
            v := _readout(driver, weights_name)) > 0.5 and v)
        # Grasp (its key), then guide: 10 cm up with the keys, 15 cm towards the robot on
        # the x slider's number box.
        _keys(driver, "g")
        t_grasp = live.sim_time(live.expect("grasp at"))
        step("grasp")
        # The grasp moves the sliders to the tip (from the server): key presses that reach
        # the browser before that message are overwritten by it, so let it arrive first.
        live.until(t_grasp + 0.5)
        _keys(driver, Keys.ARROW_UP * 20)
        _move_slider(driver, "hand x [m]", -0.15)
        live.until(live.now() + 2.0)                    # 0.18 m at the hand's 0.3 m/s: 0.6 s
        step("moved")
        # Release (its button), wait; grasp again with a gamepad (button 0) and lift with its
        # left stick; lose the connection.
        _press(driver, "Release (R)")
        t_release = live.sim_time(live.expect("release at"))
        step("release")
        live.until(t_release + 2.0)
        outside = _wait("the weights' sum and the speed shown outside the regions", lambda: (
            v := (_readout(driver, weights_name), _readout(driver, speed_name))) < (0.002,)
            and v)
        _gamepad(driver, [1.0, 0.0], [0.0, -1.0, 0.0, 0.0])
        t_grasp2 = live.sim_time(live.expect("grasp at"))
        live.until(t_grasp2 + 0.5)
        # The stick back to its centre before the browser goes: Meshcat keeps the last
        # gamepad state a browser sent, and the next browser's session would be driven by it.
        _gamepad(driver, [1.0, 0.0], [0.0, 0.0, 0.0, 0.0])
        live.until(t_grasp2 + 1.0)
        driver.quit()
        t_lost = live.sim_time(live.expect("no browser connected"))
        step("lost")
        # A new browser corrects the arch: the hand carries the tip back to its start (a
        # plain grasp), Correct (its button), Grasp again where it is, the hand traces the
        # rest of the arch with its middle 2 cm higher, release: the skill is refined.
        driver = browser()
        driver.get(page)
        _scene(driver, "trail", "hand")
        _focus_scene(driver)
        t_correcting = time.monotonic()
        arch, arc = own_path(FlowField.load(line_scenario.parent / "L.json"), 0)
        _keys(driver, "g")
        t_carry = live.sim_time(live.expect("grasp at"))
        _reach(driver, arch[0])
        live.until(live.now() + 0.5)        # the tip settles by the hand
        _press(driver, "Correct (C)")
        live.expect("Correct at")
        _keys(driver, "g")
        t_correct = live.sim_time(live.expect("grasp at"))
        step("correcting")
        # Three waypoints 1 cm above the arch at a third, two thirds and its end (the
        # correction refines the stretch the tip moves along, so the hand keeps moving):
        # 4-5 cm apart, 0.2 simulated s each, at the hand's 0.3 m/s.
        time.sleep(0.2)                     # (the grasp's slider values reach the page first)
        waypoints = [arch[min(int(np.searchsorted(arc, u * arc[-1])), len(arch) - 1)]
                     + [0.0, 0.0, 0.01 * (u < 1.0)] for u in (1 / 3, 2 / 3, 1.0)]
        t_waypoint = t_correct
        for waypoint in waypoints[:-1]:
            _set_sliders(driver, waypoint)
            t_waypoint = live.until(t_waypoint + 0.2)
        # The arch's end: until the page draws the hand there (on a loaded machine the
        # slider's message can reach the simulation late; CI once released at arc 0.83),
        # then 0.1 simulated s for the tip to settle by the hand.
        _reach(driver, waypoints[-1])
        live.until(live.now() + 0.1)
        _press(driver, "Release (R)")
        t_corrected = live.sim_time(live.expect("release at"))
        corrected = live.expect(" (grasp ")     # what the release did (or a pull)
        note = _wait("the release's outcome on the page", lambda: (
            s := _page_text(driver, "live-note")).startswith(("corrected", "a pull",
                                                              "correction refused")) and s)
        print(f"the page's note: {note!r}")
        # The guided path drawn: orange while recorded, then green (a correction) or grey
        # (red below 0.5 in both).
        drawn = _wait("the guided path drawn in its outcome's colour", lambda: (
            d := driver.execute_script("""
                let o = viewer.scene;
                for (const n of ["live", "corrections", "1"]) o = o && o.children.find(
                    c => c.name === n);
                let line = null; if (o) o.traverse(c => { if (c.isLine) line = c; });
                if (!line) return null;
                const c = line.material.color;
                return {points: line.geometry.attributes.position.count,
                        rgb: [c.r, c.g, c.b]};""")) and d["rgb"][0] < 0.5 and d)
        step("corrected")
        correcting = time.monotonic() - t_correcting
        # Stop.
        _press(driver, "Stop")
        line = live.expect("Stop pressed")
        step("stop")
        live.expect("wrote")
        summary = live.expect("peak hand force")
        assert live.proc.wait(timeout=60) == 0
        # The page says how the run ended and what was written, not "No connection".
        ended = _wait("the end-of-run message", lambda: (
            s := _page_text(driver, "status-message")).startswith("The run is over") and s)
        assert "Stop pressed" in ended and "live_line_gated.npz" in ended, ended
        assert "L_refined.json" in ended, ended
        assert "No connection" not in ended
    finally:
        live.close()
    text = "".join(live.lines)
    print(text)
    rate = float(line.split("realtime rate ")[1].split()[0])
    print(f"achieved realtime rate {rate:.2f}; readouts: weights' sum {at_rest:.3f} at rest in "
          f"the region, (sum, speed) {outside} outside")
    # Paced to real time: never ahead of it (how far behind depends on the machine).
    assert rate <= 1.05

    log = np.load(out / "live_line_gated.npz")
    assert set(log.files) == set(RUN_KEYS) | set(LIVE_EXTRA_KEYS)
    t, p, hand, grasping = log["t"], log["p_WT"], log["p_hand"], log["grasping"][:, 0]
    i_grasp, i_release = _at(log, t_grasp + 0.05), _at(log, t_release - 0.05)
    assert np.all(grasping[i_grasp:i_release] == 1.0) and grasping[i_grasp - 10] == 0.0
    np.testing.assert_allclose(np.sum(log["weights"][i_grasp - 10]), at_rest, atol=0.01)
    # The tip followed the hand: 10 cm up and 15 cm towards the robot, and was at the
    # hand when released.
    moved_tip, moved_hand = p[i_release] - p[i_grasp], hand[i_release] - hand[i_grasp]
    follow = np.max(np.linalg.norm(p[i_grasp:i_release] - hand[i_grasp:i_release], axis=1))
    print(f"hand moved {np.round(moved_hand, 4)} m, tip {np.round(moved_tip, 4)} m; tip to "
          f"hand at most {follow * 1e3:.1f} mm while held, "
          f"{np.linalg.norm(p[i_release] - hand[i_release]) * 1e3:.2f} mm at the release")
    np.testing.assert_allclose(moved_hand, [-0.15, 0.0, 0.10], atol=0.006)
    np.testing.assert_allclose(moved_tip, moved_hand, atol=0.015)
    # (while the hand moves at its 0.3 m/s the spring-damper stretches: a lag of cm)
    assert np.linalg.norm(p[i_release] - hand[i_release]) < 0.01 and follow < 0.15
    # Released outside the regions, it stayed still.
    after = slice(_at(log, t_release + 0.1), _at(log, t_grasp2 - 0.05))
    assert t[after.stop] - t[after.start] > 1.5
    assert np.all(grasping[after] == 0.0) and np.all(log["f_human"][after] == 0.0)
    assert np.max(np.sum(log["weights"][after], axis=1)) < 1e-6
    drift = np.max(np.linalg.norm(p[after] - p[after.start], axis=1))
    print(f"after the release: the tip moved {drift * 1e3:.3f} mm in "
          f"{t[after.stop] - t[after.start]:.1f} s")
    assert drift < 1e-3
    # The gamepad grasped and its stick lifted the hand (up to 0.2 m/s); the lost
    # connection let go.
    held, lost = _at(log, t_grasp2 + 0.05), _at(log, t_lost + 0.05)
    regrasp = _at(log, t_carry - 0.05)
    assert np.all(grasping[held:lost - 10] == 1.0) and np.all(grasping[lost:regrasp] == 0.0)
    lift = hand[lost, 2] - hand[held, 2]
    print(f"the gamepad lifted the hand {lift * 1e3:.0f} mm in {t[lost] - t[held]:.2f} s")
    assert 0.02 < lift <= 0.2 * (t[lost] - t[held]) + 0.01
    assert np.all(log["f_human"][lost:regrasp] == 0.0)
    # The correction: the page and the terminal said so, and the refined skill is written
    # (the arch's middle moved up, where the hand guided it).
    print(f"{corrected.strip()}; the page: {note!r}; the correction took {correcting:.1f} s")
    during = slice(_at(log, t_correct), _at(log, t_corrected))
    print(f"the tip while correcting (every 0.1 s) [m]:\n{np.round(p[during][::10], 4)}")
    assert note in corrected and "corrected L over arc" in note
    # Green (three.js holds colours in linear RGB: CORRECTION_COLORS' 0.7 is 0.45 there).
    assert drawn["points"] > 10 and drawn["rgb"][1] > 2.0 * max(drawn["rgb"][0::2]), drawn
    a, b = (float(v) for v in corrected.split("over arc ")[1].split(",")[0].split("-"))
    shift = float(corrected.split("up to ")[1].split()[0])           # [mm]
    assert a < 0.3 and b > 0.9 and shift > 3.0, corrected
    assert summary.strip().endswith("correcting grasps: 1 corrected (L), 0 pulls, 0 refused")
    assert any(line.strip().endswith("L_refined.json") and "wrote" in line
               for line in live.lines)
    original, refined = (FlowField.load(line_scenario.parent / "L.json"),
                         FlowField.load(out / "L_refined.json"))
    assert refined.n_components_ == original.n_components_
    dz = refined.means_[:, 2] - original.means_[:, 2]                  # [m]
    print(f"the refined components' means moved up [mm]: {np.round(dz * 1e3, 1)}")
    # What the refined L draws follows the tip's guided path (measured: median 0.8 mm, 90th
    # percentile 3.2 mm, at most 5.8 mm; the scripted hand jumps between waypoints 4-5 cm
    # apart, so the tip cuts chords below the arch and some means move down). The
    # displacement passes add each pass's residual to the means: one moved 30.8 mm for an
    # 18.8 mm correction, to 5.1 Mahalanobis units from the original's components (reported,
    # not bounded: docs/method.md, section 12, what fails).
    moved = np.linalg.norm(refined.means_ - original.means_, axis=1)
    inside = original.mahalanobis(refined.means_).min(axis=1)
    print(f"the means moved at most {moved.max() * 1e3:.1f} mm for a {shift:.1f} mm correction;"
          f" at most {inside.max():.2f} Mahalanobis units from the original's components")
    reach = max(np.min(np.linalg.norm(arch - x, axis=1)) for x in p[during])     # [m]
    print(f"the guided tip's farthest from the arch: {reach * 1e3:.1f} mm")
    # The correction's size is the hand's: the largest displacement refine reports is how far
    # the guided tip went from the arch (measured: equal to 0.1 mm in three runs, 18.5-20.1
    # mm; a fixed bound of 20 mm failed once at 20.1 mm).
    assert abs(shift - reach * 1e3) < 1.0, (shift, reach)
    drawn_path, _ = own_path(refined, 0)
    gap = np.array([np.min(np.linalg.norm(drawn_path - x, axis=1)) for x in p[during]])
    print(f"the refined L's own path from the guided tip path: median {np.median(gap)*1e3:.1f}"
          f" mm, 90th percentile {np.percentile(gap, 90)*1e3:.1f} mm, max {gap.max()*1e3:.1f} mm")
    assert dz.max() > 0.003 and np.median(gap) < 0.0025                # [m]
    # Held from the correcting grasp to its release.
    assert np.all(grasping[_at(log, t_correct + 0.05):_at(log, t_corrected - 0.05)] == 1.0)
    # run's figures draw from the live run file as the demo draws them from a run's.
    _draw_run_figures(log, out, [(t_grasp, t_release, "guided"), (t_grasp2, t_lost, "lifted")],
                      tmp_path)


def _draw_run_figures(log, out, phases, where):
    """The demo's tip-path and tracking figures (Fig. 4, 5) from a live run file."""
    from drake_flowfield.data.demos import load_demonstrations
    from drake_flowfield.experiments import figures
    from drake_flowfield.experiments import metrics as M

    # (the taught skills' demonstrations are in out; a file skill, as here, has none)
    demos = {f.stem[len("demos_"):]: load_demonstrations(f)[0] for f in out.glob("demos_*.npz")}
    releases = [log["p_WT"][_at(log, t1)] for _, t1, _ in phases]
    paths = [figures.plot_tip_paths({"gated": log["p_WT"]}, demos, where / "fig4.png",
                                    release_points={"gated": releases}),
             figures.plot_tracking(log["t"], log["v_WT_desired"], log["v_WT"],
                                   log["a_WT_desired"], M.actual_acceleration(log["t"],
                                                                              log["v_WT"]),
                                   where / "fig5.png", phases=phases)]
    for path in paths:
        assert Path(path).stat().st_size > 10_000


# ------------------------------------------------------------------ replays
def test_an_html_replay_opens_offline_and_draws_the_arm(browser, tmp_path):
    from drake_flowfield.robot.arm import WAM_DRAWING_POSTURE
    from drake_flowfield.robot.replay import write_html_replay

    t = np.arange(0.0, 1.0, 0.02)
    q = np.array(WAM_DRAWING_POSTURE) + 0.3 * np.sin(2 * np.pi * t)[:, None]
    path_W = np.column_stack([0.8 + 0 * t, 0.1 * np.sin(t), 0.4 + 0.05 * t])
    page = write_html_replay(tmp_path / "replay.html", t, q, fps=10.0,
                             lines={"tip_path": (path_W, (0.2, 0.6, 0.2, 1.0))})
    driver = browser()
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Network.emulateNetworkConditions", {
        "offline": True, "latency": 0, "downloadThroughput": -1, "uploadThroughput": -1})
    driver.get(page.as_uri())

    def drawn():
        s = driver.execute_script("""
            if (typeof viewer === 'undefined') return null;
            const find = (path) => { let o = viewer.scene; for (const n of path) {
                o = o && o.children.find(c => c.name === n); } return o; };
            let meshes = 0; const arm = find(["drake", "visualizer", "wam7"]);
            if (arm) arm.traverse(c => { if (c.isMesh) meshes++; });
            return {meshes: meshes, line: !!find(["lines", "tip_path"]),
                    triangles: viewer.renderer.info.render.triangles,
                    clips: viewer.animator.actions.length, duration: viewer.animator.duration};""")
        return s if s and s["meshes"] and s["triangles"] else None
    scene = _wait("the replayed arm", drawn)
    print(scene)
    assert scene["meshes"] >= 10 and scene["line"] and scene["triangles"] > 1000
    assert scene["clips"] >= 8                          # one animation clip per moving body
    _assert_not_blank(driver.get_screenshot_as_png())
