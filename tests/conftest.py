"""Fixtures shared by the test modules."""

import pytest


@pytest.fixture(scope="module")
def wam():
    """(plant, instance, tip frame): the WAM alone in a finalized 1 ms MultibodyPlant."""
    from pydrake.multibody.plant import MultibodyPlant

    from drake_flowfield.robot.arm import WAM_TIP_FRAME, AddArm

    plant = MultibodyPlant(1e-3)
    instance = AddArm(plant)
    plant.Finalize()
    return plant, instance, plant.GetFrameByName(WAM_TIP_FRAME, instance)


@pytest.fixture
def kernels(monkeypatch):
    """Switch the kernels between compiled and their pure-Python version: ``kernels(True)``,
    ``kernels(False)`` (restored after the test)."""
    from drake_flowfield import _numba

    def switch(on):
        monkeypatch.setattr(_numba, "ENABLED", bool(on))
    return switch


@pytest.fixture(scope="session")
def demo_out(tmp_path_factory):
    """The output folder of one ``drake-flowfield demo --html`` run (taught letters, skills, runs)."""
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("demo")
    # A fresh process: Python LeafSystems are not freed in Drake 1.51.
    proc = subprocess.run([sys.executable, "-m", "drake_flowfield.cli", "demo", "--out", str(out),
                           "--jobs", "2", "--html"], capture_output=True, text=True, timeout=900)
    print(proc.stdout[-3000:])
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="session")
def line_scenario(tmp_path_factory):
    """A scenario of one small learned skill, no teaching: an arch 12 cm wide and 4 cm high
    on the WAM's board, drawn left to right (+y) in about 1.5 s, gated weights. Returns the
    YAML file's path (the skill file L.json beside it)."""
    import numpy as np

    from drake_flowfield.experiments.teaching import LOG_PERIOD, learn_skill
    from drake_flowfield.robot.arm import WAM_BOARD

    out = tmp_path_factory.mktemp("line")
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 1.0, int(round(1.5 / LOG_PERIOD)) + 1)
    s = s * s * (3.0 - 2.0 * s)                                     # at rest at both ends
    demos = [np.column_stack([np.full_like(s, WAM_BOARD.drawing_x), -0.06 + 0.12 * s,
                              WAM_BOARD.center[2] + 0.04 * np.sin(np.pi * s)
                              + 0.002 * rng.standard_normal()]) for _ in range(4)]
    learn_skill(demos, "gated", name="L").save(out / "L.json")
    path = out / "line.yaml"
    path.write_text("name: line\nweighting: gated\nskills:\n  - name: L\n    file: L.json\n"
                    "start_skill: L\n")
    return path
