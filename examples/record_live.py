"""Record a live run as an animated GIF (the README's examples/figures/live.gif)
=============================================================================

Starts ``drake-flowfield live`` (the demo's letters, taught first) and plays the person
from headless Chromium, as tests/test_browser.py does: while the arm draws A, grasp the
pen (G), pull it 20 cm towards the robot and 10 cm up (keys), release it there (it stays),
then guide it into B's region (the sliders' number boxes) and release it: the arm draws
B. Screenshots of the page become the GIF's frames. Software WebGL in headless Chromium
draws a frame in about a second on a busy 2-core machine, so the run is recorded at
``--rate`` (0.1) times real time and the GIF plays it at real speed (each frame shown
for the simulated time it covered).

Needs Debian's chromium and chromium-driver and selenium (the test extra)::

    python examples/record_live.py --out out_live --gif examples/figures/live.gif
"""

from __future__ import annotations

import argparse
import io
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--window-size=1000,780")
CONTROL = """
const label = [...document.querySelectorAll('span.property-name')]
    .find(s => s.textContent === arguments[0]);
const row = label.closest('li');
"""


def main():
    parser = argparse.ArgumentParser(description=(__doc__ or "").partition("\n")[0])
    parser.add_argument("--out", default="out_live", help="live's output folder")
    parser.add_argument("--gif", default="examples/figures/live.gif")
    parser.add_argument("--port", type=int, default=7350)
    parser.add_argument("--width", type=int, default=640, help="GIF width [px]")
    parser.add_argument("--colors", type=int, default=64, help="GIF palette size")
    parser.add_argument("--frame-period", type=float, default=0.2,
                        help="simulated time between frames [s]")
    parser.add_argument("--rate", type=float, default=0.1,
                        help="the recorded run's realtime rate (the GIF plays at 1)")
    args = parser.parse_args()

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from PIL import Image

    from drake_flowfield.learning.flowfield import FlowField

    Path(args.out).mkdir(exist_ok=True)
    proc = subprocess.Popen([sys.executable, "-m", "drake_flowfield.cli", "live", "--out",
                             args.out, "--port", str(args.port), "--duration", "60",
                             "--realtime-rate", str(args.rate)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = queue.Queue()

    def read():
        for line in proc.stdout:
            print(line, end="", flush=True)
            lines.put(line)
    threading.Thread(target=read, daemon=True).start()
    page = None                 # the live page's address, as live prints it
    while "waiting for a browser" not in (line := lines.get(timeout=300)):
        if "Live page: open " in line:
            page = line.split("open ")[1].split()[0]
    started = []                # when the simulation started (wall clock) [s]
    b_start = FlowField.load(Path(args.out) / "skill_B_gated.json").start_points_[0]

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp()}")
    options.page_load_strategy = "eager"
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    frames, stamps = [], []

    def shoot(until):
        """Screenshots every ``--frame-period`` until the simulated time ``until`` [s] (from
        the wall clock)."""
        while (time.monotonic() - started[0]) * args.rate < until:
            if stamps and (time.monotonic() - stamps[-1]) * args.rate < args.frame_period:
                time.sleep(0.05)
                continue
            stamps.append(time.monotonic())
            frames.append(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))

    def keys(text):
        ActionChains(driver).send_keys(text).perform()

    def slider(name, value):
        driver.execute_script(CONTROL + """const box = row.querySelector('input');
            box.value = String(arguments[1]); box.dispatchEvent(new Event('change'));""",
                              name, round(float(value), 3))

    try:
        driver.get(page)
        while "running" not in lines.get(timeout=60):
            pass
        started.append(time.monotonic())
        # (the page opens with its controls open) the keyboard to the scene:
        ActionChains(driver).click(driver.find_element(By.TAG_NAME, "canvas")).perform()
        shoot(3.5)                                   # the arm draws A
        keys("g")
        keys("s" * 40 + Keys.ARROW_UP * 20)          # pull 20 cm back, 10 cm up
        shoot(6.5)
        keys("r")
        shoot(8.5)                                   # released: it stays
        keys("g")
        shoot(8.8)
        for name, value in zip(("hand x [m]", "hand y [m]", "hand z [m]"), b_start):
            slider(name, value)
        shoot(12.0)
        ActionChains(driver).click(driver.find_element(By.TAG_NAME, "canvas")).perform()
        keys("r")
        shoot(21.0)                                  # the arm draws B
    finally:
        driver.quit()
        proc.terminate()
        proc.wait(timeout=60)
    height = round(frames[0].height * args.width / frames[0].width)
    small = [f.resize((args.width, height), Image.LANCZOS).quantize(args.colors) for f in frames]
    # Each frame for the simulated time until the next [ms].
    durations = [max(20, int(1000 * args.rate * (b - a))) for a, b in zip(stamps, stamps[1:])]
    durations.append(1500)
    small[0].save(args.gif, save_all=True, append_images=small[1:], optimize=True,
                  duration=durations, loop=0)
    print(f"wrote {args.gif}: {len(frames)} frames, {Path(args.gif).stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
