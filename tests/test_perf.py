"""The fast paths equal the readable ones, and the performance benchmarks run.

No test here asserts a time (the machines are shared and noisy); the numbers
go in the README's Benchmarks section. What is asserted is that each
optimisation computes the same thing as the code it replaced.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from drake_flowfield import WEIGHTINGS, FlowField
from drake_flowfield.bench.perf_field import loop_velocity_and_acceleration
from reference_field import evaluate_reference


@pytest.fixture(scope="module")
def fields3d():
    """Three-dimensional fields, K = 6, on a helix (as a pen path on a board)."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0 * np.pi, 400)
    X = np.column_stack([0.1 * np.cos(t), 0.1 * np.sin(t), 0.02 * t]) + 1e-3 * rng.normal(
        size=(400, 3))
    Xdot = np.column_stack([-0.1 * np.sin(t), 0.1 * np.cos(t), 0.02 * np.ones_like(t)])
    return {w: FlowField(6, w, min_std=0.006).fit(X, Xdot) for w in WEIGHTINGS}


def _points(field, rng, n=500):
    lo, hi = field.means_.min(axis=0), field.means_.max(axis=0)
    X = rng.uniform(lo - 0.1, hi + 0.1, size=(n, 3))
    return np.vstack([X, field.means_, [[1e3, -2e3, 5e2], [1e6, 1e6, 1e6]]])


def _close(a, b, scale):
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * max(scale, 1.0))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_stacked_evaluation_equals_the_reference(fields3d, weighting):
    f = fields3d[weighting]
    rng = np.random.default_rng(0)
    X = _points(f, rng)
    Xdot = 0.2 * rng.normal(size=X.shape)
    H0, V0, A0 = evaluate_reference(f, X, Xdot)
    H, V, A = f._evaluate(X, Xdot)
    scale = np.abs(A0).max()
    _close(H, H0, 1.0)
    _close(V, V0, np.abs(V0).max())
    _close(A, A0, scale)
    # Along the field's own velocity: velocity_and_acceleration's path.
    _, _, A_own0 = evaluate_reference(f, X, V0)
    V1, A_own = f.velocity_and_acceleration(X)
    _close(V1, V0, np.abs(V0).max())
    _close(A_own, A_own0, np.abs(A_own0).max())
    assert np.all(np.isfinite(A_own))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_single_point_fast_path_equals_the_reference(fields3d, weighting):
    f = fields3d[weighting]
    rng = np.random.default_rng(1)
    X = _points(f, rng, n=40)
    Xdot = 0.1 * rng.normal(size=X.shape)
    H0, V0, _ = evaluate_reference(f, X)
    _, _, A_own0 = evaluate_reference(f, X, V0)
    _, _, A0 = evaluate_reference(f, X, Xdot)
    for i, x in enumerate(X):
        v, a, h = f.velocity_acceleration_weights(x)
        _close(v, V0[i], np.abs(V0).max())
        _close(a, A_own0[i], np.abs(A_own0).max())
        _close(h, H0[i], 1.0)
        v2, a2, _ = f.velocity_acceleration_weights(x, Xdot[i])
        _close(v2, V0[i], np.abs(V0).max())
        _close(a2, A0[i], np.abs(A0).max())


def test_fast_path_refuses_bad_points(fields3d):
    f = fields3d["gated"]
    for bad, match in [([np.nan, 0, 0], "NaN"), ([0, 0], r"shape \(3,\)"),
                       ([1e13, 0, 0], "beyond"), ("abc", "numbers")]:
        with pytest.raises(ValueError, match=match):
            f.velocity_acceleration_weights(bad)
    with pytest.raises(ValueError, match="xdot"):
        f.velocity_acceleration_weights([0.0, 0.0, 0.0], [np.inf, 0, 0])


def _copy(field):
    f = FlowField(**field.get_params())
    f.__dict__.update({k: v for k, v in field.__dict__.items()
                       if k.endswith("_") and not k.startswith("_")})
    return f


def test_reassigned_learned_arrays_are_used_and_in_place_edits_refused(fields3d):
    f = _copy(fields3d["gated"])
    x = f.means_[0] + 0.01
    v_before = f.velocity_acceleration_weights(x)[0]
    f.b_ = f.b_ + 1.0                       # a new array: the cached stack must follow
    v_after = f.velocity_acceleration_weights(x)[0]
    np.testing.assert_allclose(v_after - v_before, np.full(3, f.weights(x).sum()), rtol=1e-9)
    f.means_ = f.means_ + np.array([0.05, 0.0, 0.0])   # moved components
    X = _points(f, np.random.default_rng(5), n=50)
    H0, V0, _ = evaluate_reference(f, X)
    for i in range(0, len(X), 7):
        v, _, h = f.velocity_acceleration_weights(X[i])
        _close(v, V0[i], np.abs(V0).max())
        _close(h, H0[i], 1.0)
    for name in ("A_", "b_", "means_", "covariances_", "component_c_"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(f, name)[...] *= 2.0
    # Reassigning any one of the arrays the caches come from is noticed.
    for name in FlowField._CACHED_FROM:
        f.velocity_acceleration_weights(x)
        assert f._is_prepared()
        setattr(f, name, getattr(f, name).copy())
        assert not f._is_prepared(), name


def test_copies_keep_the_learned_arrays_read_only(fields3d):
    import copy
    import pickle

    f = fields3d["independent"]
    x = f.means_[0] + 0.01
    v = f.velocity_acceleration_weights(x)[0]
    for g in (copy.deepcopy(f), copy.copy(f), pickle.loads(pickle.dumps(f))):
        np.testing.assert_array_equal(g.velocity_acceleration_weights(x)[0], v)
        for name in FlowField._CACHED_FROM:
            with pytest.raises(ValueError, match="read-only"):
                getattr(g, name)[...] *= 2.0


def test_refit_with_another_k_and_dimension(fields3d):
    rng = np.random.default_rng(6)
    X3 = rng.normal(size=(300, 3))
    f = FlowField(3, "gated").fit(X3, -X3)
    f.set_params(n_components=8).fit(X3, -X3)
    assert f.A_.shape == (8, 3, 3)
    X2 = rng.normal(size=(300, 2))
    f.set_params(n_components="bic", max_components=6).fit(X2, -X2)
    assert f.dim_ == 2 and f.A_.shape == (f.n_components_, 2, 2)
    np.testing.assert_allclose(f.velocity_acceleration_weights(X2[0])[0], f.velocity(X2[0]))
    np.testing.assert_allclose(f.velocity(X2[:50]), evaluate_reference(f, X2[:50])[1],
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_per_point_loop_equals_the_vectorised_field(fields3d, weighting):
    f = fields3d[weighting]
    X = _points(f, np.random.default_rng(2), n=60)
    V, A = f.velocity_and_acceleration(X)
    V_loop, A_loop = loop_velocity_and_acceleration(f, X)
    _close(V_loop, V, np.abs(V).max())
    _close(A_loop, A, np.abs(A).max())


def test_benchmark_command_writes_every_key(tmp_path):
    path = tmp_path / "perf.json"
    proc = subprocess.run([sys.executable, "-m", "drake_flowfield.bench", "--json", str(path),
                           "--tiny"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(path.read_text())
    step, loop = r["control_step_us"], r["closed_loop"]
    numbers = [step["median"], step["p99"], loop["rtf_1ms"], loop["rtf_10ms"],
               loop["plant_rtf"], loop["plant_ratio_1ms"], loop["cpp_rtf"],
               loop["cpp_ratio_1ms"], r["field_points_per_s"], r["field_speedup_vs_loop"],
               r["fit_s"]]
    assert all(np.isfinite(numbers)) and all(x > 0 for x in numbers)
    assert step["min"] <= step["median"] <= step["p99"] <= step["max"]
    assert step["tau_checksum"] > 0                # torques were computed, not a no-op
    for name in ("plant", "plant_ratio_1ms", "ratio_1ms"):
        runs = loop["runs"][name]
        assert runs["min"] <= runs["median"] <= runs["max"] and runs["n"] == 1
    # The plant alone replays what the closed loop applied to it: the hand's pull and the
    # torques (both act), every 1 ms step (0.2 s), and it ends where the closed loop does.
    # Measured: the replayed tip within 2e-16 m of the logged one (1.5e-11 m over the 3 s
    # of the full run); 0 between the timed runs and the recorded one (deterministic).
    replay = loop["replay"]
    assert replay["samples"] == loop["plant_steps"] + 1 == 201 and replay["compared"] == 21
    assert replay["max_hand_force_N"] > 10.0 and replay["max_torque_Nm"] > 1.0
    assert replay["max_tip_error_m"] < 1e-9
    assert replay["timed_final_q_error_rad"] == 0.0
    assert r["field"]["K"] == 18 and r["field"]["d"] == 3
    assert r["field"]["max_abs_diff"] < 1e-9       # the loop and the field agree
    assert set(r["targets_met"]) == {"control_step_median_us", "control_step_p99_us",
                                     "plant_ratio_1ms", "field_speedup_vs_loop", "fit_s"}
    assert r["targets"]["plant_ratio_1ms"] == 2.0 and "cpp_ratio_1ms" not in r["targets"]
    assert "control step" in proc.stdout and "target" in proc.stdout
    assert "the plant alone" in proc.stdout


@pytest.mark.parametrize("where", ["missing/perf.json", "."])
def test_benchmark_command_refuses_unwritable_paths(tmp_path, where):
    proc = subprocess.run([sys.executable, "-m", "drake_flowfield.bench", "--json",
                           str(tmp_path / where), "--tiny"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "--json" in proc.stderr and "Traceback" not in proc.stderr


def test_the_breakdown_times_every_part_of_the_step():
    from drake_flowfield.bench.breakdown import PARTS, control_step_parts

    parts = control_step_parts(n_steps=20)
    assert parts["n"] == 20
    assert all(parts[name] > 0.0 for name in PARTS)
    assert parts["total"] >= max(parts[name] for name in PARTS)
    assert parts["drake_calls"] > 0.0


def test_the_floor_times_empty_systems_that_leave_the_motion_as_it_is():
    from drake_flowfield.bench.floor import floor

    result = floor(duration=0.05, rounds=1)
    assert result["plant_us"] > 0.0 and result["with_systems_us"] > 0.0
    assert result["state_difference"] == 0.0          # they apply nothing
