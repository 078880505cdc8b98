"""The golden runs (tests/golden_cases.py) against the logs recorded before the source's
restructuring: the same tip paths to 1e-9 m and the same torques to 1e-9 N m.

The demo's runs re-learn their skills on the machine that runs the tests, with
scikit-learn and numpy, whose float64 ``exp`` and ``log`` round differently in
the last bit on CPUs with AVX-512: their torques are compared to
:data:`TOL_DEMO_TAU` (measured between an AVX-512 machine and one without:
2.1e-12 m, 2.4e-9 N m). The cases that run from stored skills do not depend on
the CPU (:mod:`drake_flowfield._libm`).

Re-recorded on purpose (a behaviour change, not a refactor): ``drag_through_a_region``
and ``demo_gated``, when the leash's "fully active" test took an activation of 1
within rounding as full (``_command_kernel.FULLY_ACTIVE``): 3.5e-6 m and 0.020 N m,
and 2.4 mm and 3.9 N m (the demo's gated run, whose drawn-letter distance moved
by 0.002 mm and pull force by 0.001 N).

Chaotic runs (gmm weights) are compared up to their first grasp. A change of
behaviour shows here first; a deliberate one re-records the logs in a commit
of its own that says why (``python tests/golden_cases.py --record``).
"""

from __future__ import annotations

import numpy as np
import pytest

import golden_cases as golden

#: The tolerances of a golden comparison: tip position [m], torque [N m].
TOL_P, TOL_TAU = 1e-9, 1e-9
#: The torque tolerance [N m] of the demo's runs, whose skills are learned anew.
TOL_DEMO_TAU = 1e-7


def _stored(name):
    with np.load(golden.GOLDEN / f"{name}.npz", allow_pickle=False) as z:
        return {key: z[key].copy() for key in z.files}


def _compare(name, new, old, chaotic=False, tol_tau=TOL_TAU):
    assert new["t"].shape == old["t"].shape, f"{name}: {new['t'].shape} samples, " \
                                             f"recorded {old['t'].shape}"
    np.testing.assert_allclose(new["t"], old["t"], rtol=0, atol=1e-12)
    upto = old["t"] < float(old["t_grasp"]) if chaotic else slice(None)
    dp = np.abs(new["p_WT"][upto] - old["p_WT"][upto]).max()
    dtau = np.abs(new["tau"][upto] - old["tau"][upto]).max()
    print(f"\n{name}: max |dp| {dp:.3g} m, max |dtau| {dtau:.3g} N m over "
          f"{int(np.count_nonzero(np.ones_like(old['t'])[upto]))} samples")
    assert dp <= TOL_P, f"{name}: the tip path moved by {dp:.3g} m"
    assert dtau <= tol_tau, f"{name}: the torques moved by {dtau:.3g} N m"


@pytest.mark.parametrize("name", list(golden.CASES))
def test_a_golden_case_runs_as_recorded(name):
    _compare(name, golden.CASES[name](), _stored(name), chaotic="gmm" in name)


@pytest.mark.parametrize("weighting", golden.DEMO_RUNS)
def test_the_demos_runs_are_as_recorded(demo_out, weighting):
    _compare(f"demo {weighting}", golden.demo_run(demo_out, weighting),
             _stored(f"demo_{weighting}"), chaotic=weighting == "gmm", tol_tau=TOL_DEMO_TAU)


def test_the_golden_cases_are_what_they_say():
    """The cases exercise what they are named for (so the comparison can fail)."""
    push = _stored("push_inside_a_region")
    hold = _stored("pull_out_and_hold")
    gmm = _stored("unbounded_gmm_pull")
    t = push["t"]
    moved = np.linalg.norm(np.diff(hold["p_WT"], axis=0), axis=1)
    after = hold["t"][1:] > 2.7                   # released at 2.2 s: still after 0.5 s
    assert np.all(np.isfinite(push["tau"])) and t[-1] >= 2.99
    assert np.linalg.norm(hold["p_WT"][-1] - hold["p_WT"][0]) > 0.1
    assert moved[after].max() < 1e-6
    assert float(gmm["t_grasp"]) == pytest.approx(0.2)
    for weighting in golden.DEMO_RUNS:
        demo = _stored(f"demo_{weighting}")
        assert 0 < float(demo["t_grasp"]) < demo["t"][-1]
