"""The chained local attractors (``dynamics="chained"``): the fit, its constraint, finishing."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_flowfield import FlowField, InputError
from drake_flowfield.data.demos import demonstrations_to_xy
from drake_flowfield.data.synthetic import arc_demonstrations
from drake_flowfield.learning import chain

DT = 0.01


def arc_demos(**kw):
    """Planar noisy demonstrations (T, 3) [m] of a 270 degree open arc in the y-z plane."""
    return arc_demonstrations(dt=DT, **kw)


@pytest.fixture(scope="module")
def arc():
    demos = arc_demos()
    X, Xdot, groups = demonstrations_to_xy(demos, dt=DT, smoothing_window=31, return_groups=True)
    fields = {w: FlowField("auto", w, dynamics="chained", min_width="auto").fit(X, Xdot, groups)
              for w in ("independent", "gated")}
    return demos, X, Xdot, groups, fields


def _objective(X, Xdot, H, A, attractors):
    """The fit's objective (chain.fit_contracting_systems's docstring) at A."""
    offset = X[:, None, :] - attractors[None]
    pred = np.einsum("nk,kij,nkj->ni", H, A, offset)
    W = H.sum(axis=0)
    dist = np.linalg.norm(offset, axis=2)
    rates = (H.T @ np.linalg.norm(Xdot, axis=1)) / np.sum(H * dist, axis=0)
    mean_dist = np.sum(H * dist, axis=0) / W
    d = X.shape[1]
    prior = np.sum(0.01 * W * mean_dist ** 2 *
                   np.sum((A + rates[:, None, None] * np.eye(d)) ** 2, axis=(1, 2)))
    return float(np.sum((Xdot - pred) ** 2) + prior), rates


def test_fit_is_the_convex_programs_optimum():
    """FISTA's solution against Drake's MathematicalProgram (Clarabel) on the same program."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    rng = np.random.default_rng(3)
    N, d, K = 80, 2, 3
    X = rng.normal(size=(N, d))
    T = X + np.array([0.5, 0.2]) + 0.1 * rng.normal(size=(N, d))
    Xdot = 2.0 * (T - X) + 0.3 * rng.normal(size=(N, d)) + np.array([0.0, 1.5])
    H = rng.uniform(0.05, 1.0, size=(N, K))
    A_fista, b, attractors, rates = chain.fit_contracting_systems(X, Xdot, T, H, 0.5,
                                                                  max_iter=20000, tol=1e-13)
    np.testing.assert_allclose(b, -np.einsum("kij,kj->ki", A_fista, attractors), atol=1e-12)

    prog = MathematicalProgram()
    A = [prog.NewContinuousVariables(d, d, f"A{k}") for k in range(K)]
    offset = X[:, None, :] - attractors[None]
    W = H.sum(axis=0)
    mean_dist = np.sum(H * np.linalg.norm(offset, axis=2), axis=0) / W
    cost = 0
    for i in range(N):
        r = Xdot[i] - sum(H[i, k] * A[k] @ offset[i, k] for k in range(K))
        cost = cost + r @ r
    for k in range(K):
        D = A[k] + rates[k] * np.eye(d)
        cost = cost + 0.01 * W[k] * mean_dist[k] ** 2 * np.sum(D * D)
        prog.AddPositiveSemidefiniteConstraint(-(A[k] + A[k].T) - np.eye(d) * (2 * 0.5 * rates[k]))
    prog.AddQuadraticCost(cost, is_convex=True)
    result = ClarabelSolver().Solve(prog)
    assert result.is_success()
    A_mp = np.array([result.GetSolution(a) for a in A])
    f_fista, _ = _objective(X, Xdot, H, A_fista, attractors)
    f_mp, _ = _objective(X, Xdot, H, A_mp, attractors)
    assert f_fista <= f_mp * (1 + 1e-6)                       # as good as the interior point solver
    np.testing.assert_allclose(A_fista, A_mp, atol=2e-4 * np.abs(A_mp).max())
    # The constraint holds: every symmetric part at most -eps_k.
    top = np.linalg.eigvalsh(0.5 * (A_fista + np.swapaxes(A_fista, 1, 2)))[:, -1]
    assert np.all(top <= -0.5 * rates + 1e-9)


def test_across_contraction_holds_across_the_motion_and_keeps_the_constraint():
    """``across``: the symmetric part of every A_k, restricted to the plane across its
    direction of motion, is at most ``-across lambda_k``; the whole at most ``-eps_k``;
    the optimum is still the convex program's (the same FISTA, on A~_k = A_k - O_k)."""
    rng = np.random.default_rng(4)
    N, d, K = 120, 3, 4
    X = rng.normal(size=(N, d))
    T = X + np.array([0.5, 0.2, 0.0]) + 0.05 * rng.normal(size=(N, d))
    Xdot = 2.0 * (T - X) + 0.3 * rng.normal(size=(N, d))
    H = rng.uniform(0.05, 1.0, size=(N, K))
    directions = rng.normal(size=(K, d))
    Q = chain.across_projectors(directions)
    np.testing.assert_allclose(Q @ directions[:, :, None], 0.0, atol=1e-12)
    np.testing.assert_allclose(Q @ Q, Q, atol=1e-12)
    assert np.all(chain.across_projectors(np.zeros((2, d))) == 0.0)   # a still component
    plain = chain.fit_contracting_systems(X, Xdot, T, H, 0.5)
    A, b, attractors, rates = chain.fit_contracting_systems(X, Xdot, T, H, 0.5, across=3.0,
                                                            across_space=Q)
    np.testing.assert_allclose(b, -np.einsum("kij,kj->ki", A, attractors), atol=1e-12)
    S = 0.5 * (A + np.swapaxes(A, 1, 2))
    assert np.all(np.linalg.eigvalsh(S)[:, -1] <= -0.5 * rates + 1e-9)
    for k in range(K):
        t = directions[k] / np.linalg.norm(directions[k])
        Q = np.linalg.svd(np.eye(d) - np.outer(t, t))[0][:, :d - 1]     # across the motion
        top = np.linalg.eigvalsh(Q.T @ S[k] @ Q)[-1]
        assert top <= -3.0 * rates[k] + 1e-9
        plain_top = np.linalg.eigvalsh(Q.T @ (0.5 * (plain[0][k] + plain[0][k].T)) @ Q)[-1]
        assert plain_top > -3.0 * rates[k]          # the plain fit contracts less: it matters
    # Not above ``contraction``: the plain fit, bit for bit.
    same = chain.fit_contracting_systems(X, Xdot, T, H, 0.5, across=0.5, across_space=Q)
    np.testing.assert_array_equal(same[0], plain[0])


def test_chained_systems_contract_and_end_at_the_end(arc):
    demos, X, Xdot, groups, fields = arc
    for field in fields.values():
        sym_top = np.linalg.eigvalsh(0.5 * (field.A_ + np.swapaxes(field.A_, 1, 2)))[:, -1]
        assert np.all(sym_top < 0.0)                            # every local system contracts
        np.testing.assert_allclose(field.b_, -np.einsum("kij,kj->ki", field.A_, field.attractors_),
                                   atol=1e-12)
        end = np.mean([x[-1] for x in demos], axis=0)
        # The last component aims at the demonstrations' end (within a smoothing window).
        assert np.linalg.norm(field.attractors_[-1] - end) < 0.005
        np.testing.assert_allclose(field.end_points_[0], end, atol=0.003)


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_arc_finishes_from_its_start_and_from_releases(arc, weighting):
    """Item 1 and 2 of the skills' requirements, kinematically: the field's own flow."""
    demos, X, Xdot, groups, fields = arc
    field = fields[weighting]
    end = field.end_points_[0]
    duration = field.durations_[0]
    assert duration == pytest.approx(len(demos[0]) * DT, rel=0.02)
    path = field.rollout(field.start_points_[0], DT, int(1.5 * duration / DT))
    ref = field.reference_paths_[0]
    assert np.linalg.norm(path[-1] - end) < 0.010
    dist = np.min(np.linalg.norm(path[:, None] - ref[None], axis=2), axis=1)
    assert dist.max() < 0.010 and dist.mean() < 0.003
    speed = np.linalg.norm(np.diff(path, axis=0), axis=1) / DT
    assert speed[-int(0.2 / DT):].max() < 0.001                 # at rest, and it stays
    rng = np.random.default_rng(7)
    for _ in range(10):
        k = int(rng.uniform(0.05, 0.95) * len(ref))
        x0 = ref[k] + rng.uniform(-0.012, 0.012, size=3)
        p = field.rollout(x0, DT, int(1.5 * duration / DT))
        assert np.linalg.norm(p[-1] - end) < 0.010


def test_field_is_zero_outside_the_region(arc):
    """Beyond the gate exactly zero; independent weights below 1e-6 of the speed beyond 12 sd."""
    demos, X, Xdot, groups, fields = arc
    mean_speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))

    @settings(max_examples=200, deadline=None)
    @given(st.integers(0, 10 ** 6), st.floats(12.0, 200.0))
    def check(seed, radius):
        rng = np.random.default_rng(seed)
        k = int(rng.integers(fields["gated"].n_components_))
        direction = rng.normal(size=3)
        for name, field in fields.items():
            cov = field.covariances_ * (field.component_c_[:, None, None]
                                        if name == "independent" else 1.0)
            L = np.linalg.cholesky(cov[k])
            x = field.means_[k] + radius * L @ (direction / np.linalg.norm(direction))
            diff = x - field.means_
            r = np.sqrt(np.einsum("kd,kde,ke->k", diff, np.linalg.inv(cov), diff))
            if r.min() < 12.0:
                continue                        # near another component: inside the region
            v = np.linalg.norm(field.velocity(x))
            if name == "gated" and r.min() >= field.gate_radii[1]:
                assert v == 0.0
            else:
                assert v < 1e-6 * mean_speed

    check()


def test_chained_file_round_trip(arc, tmp_path):
    demos, X, Xdot, groups, fields = arc
    for name, field in fields.items():
        path = field.save(tmp_path / f"{name}.json")
        back = FlowField.load(path)
        for attr in ("A_", "b_", "attractors_", "reference_paths_", "durations_", "means_"):
            np.testing.assert_array_equal(getattr(back, attr), getattr(field, attr))
        assert back.lookahead_ == field.lookahead_ and back.min_width_ == field.min_width_
        np.testing.assert_array_equal(back.velocity(X[:50]), field.velocity(X[:50]))


def test_free_fits_have_no_attractors(arc):
    demos, X, Xdot, groups, _ = arc
    field = FlowField(6, "gated").fit(X, Xdot, groups)
    assert np.all(np.isnan(field.attractors_)) and np.isnan(field.lookahead_)
    assert np.all(np.isfinite(field.reference_paths_)) and np.isfinite(field.durations_[0])


@pytest.mark.parametrize("params, match", [
    (dict(dynamics="bogus"), "dynamics"),
    (dict(contraction=1.5), "contraction"),
    (dict(contraction=-0.1), "contraction"),
    (dict(min_width=-0.01), "min_width"),
    (dict(across_contraction=-1.0), "across_contraction"),
    (dict(across_contraction=np.nan), "across_contraction"),
    (dict(min_width="wide"), "min_width"),
    (dict(lookahead_time=0.0), "lookahead_time"),
    (dict(dynamics="free", n_components="auto"), "n_components"),
])
def test_bad_chained_parameters_are_refused(arc, params, match):
    demos, X, Xdot, groups, _ = arc
    kw = dict(n_components="auto", dynamics="chained")
    kw.update(params)
    with pytest.raises(InputError, match=match):
        FlowField(**kw).fit(X, Xdot, groups)


def test_lookahead_targets_stay_on_their_own_demonstration():
    """Targets lie ahead on the sample's own demonstration; past its end, at the skill's end."""
    a = np.column_stack([np.linspace(0, 1, 101), np.zeros(101)])
    b = np.column_stack([np.linspace(0, 1, 51), np.ones(51)])
    X = np.vstack([a, b])
    groups = np.concatenate([np.zeros(101, int), np.ones(51, int)])
    T, phase = chain.lookahead_targets(X, groups, 0.2)
    ahead_a = a[:, 0] + 0.2 < 1.0 - 1e-9
    np.testing.assert_allclose(T[:101][ahead_a, 0], a[ahead_a, 0] + 0.2, atol=1e-12)
    np.testing.assert_allclose(T[:101][ahead_a, 1], 0.0)      # never the other demonstration
    ahead_b = b[:, 0] + 0.2 < 1.0 - 1e-9
    np.testing.assert_allclose(T[101:][ahead_b, 1], 1.0)
    np.testing.assert_allclose(T[:101][~ahead_a], [[1.0, 0.5]] * int((~ahead_a).sum()))
    np.testing.assert_allclose(T[-1], [1.0, 0.5])              # the mean of the two ends
    np.testing.assert_allclose(phase[-1], 1.0)


@pytest.mark.parametrize("kw, match", [
    (dict(sweep_deg=360.0), "sweep_deg"), (dict(radius=-0.1), "radius"),
    (dict(center=(0.6, np.nan, 0.5)), "center"), (dict(noise=-1e-3), "noise"), (dict(n=0), "n "),
])
def test_arc_demonstrations_refuse_bad_parameters(kw, match):
    with pytest.raises(InputError, match=match):
        arc_demonstrations(**kw)
