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
