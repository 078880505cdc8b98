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
