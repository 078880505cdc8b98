"""BoundedField and the speed report: bounds over all of space, exact derivatives, far field."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import drake_flowfield as dff
from drake_flowfield.robot.arm import WAM_BOARD
from drake_flowfield.learning.fields import CircleField, ConstantField
from drake_flowfield.learning.safety import BoundedField, max_commanded_speed, saturate, speed_report
from drake_flowfield.data.strokes import BoardFrame, letter_to_board

SCHEMES = ("independent", "gmm", "gated")
MAX_SPEED, MAX_ACC, KNEE = 0.25, 2.0, 0.8
SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@functools.lru_cache(maxsize=None)
def letter_data():
    """Letter A as 3-D pen paths on the WAM's drawing plane: X (N, 3) [m], Xdot (N, 3) [m/s]."""
    letter = dff.load_letter("A")
    board = BoardFrame(origin_W=np.array([WAM_BOARD.drawing_x, *WAM_BOARD.center[1:]]))
    paths = letter_to_board(letter.demos[:5], board)
    return dff.demonstrations_to_xy(paths, dt=letter.dt)


@functools.lru_cache(maxsize=None)
def fitted(scheme):
    X, Xdot = letter_data()
    return dff.FlowField(6, scheme, min_std=0.01).fit(X, Xdot)


@functools.lru_cache(maxsize=None)
def bounded(scheme):
    return BoundedField(fitted(scheme), MAX_SPEED, MAX_ACC, KNEE)


unit3 = st.tuples(*[st.floats(-1.0, 1.0)] * 3).map(np.array).filter(
    lambda u: np.linalg.norm(u) > 1e-3).map(lambda u: u / np.linalg.norm(u))


@st.composite
def points(draw, scheme):
    """Anywhere: near the letter, on a mean exactly, or up to 10 km away."""
    f = fitted(scheme)
    kind = draw(st.sampled_from(["near", "mean", "far", "mahal"]))
    if kind == "mean":
        return f.means_[draw(st.integers(0, f.n_components_ - 1))].copy()
    u = draw(unit3)
    if kind == "near":
        return f.means_.mean(axis=0) + draw(st.floats(0.0, 0.4)) * u
    if kind == "far":
        return draw(st.floats(1.0, 1e4)) * u
    k = draw(st.integers(0, f.n_components_ - 1))
    L = np.linalg.cholesky(f.covariances_[k])
    return f.means_[k] + draw(st.floats(0.0, 30.0)) * (L @ u)


velocities = st.tuples(unit3, st.floats(0.0, 10.0)).map(lambda t: t[0] * t[1])


# ------------------------------------------------------------- saturation
def test_saturation_is_c2_monotone_and_bounded():
    m, knee = 0.25, 0.8
    a = knee * m
    r = np.concatenate([np.linspace(0.0, 5.0, 20001), [1e3, 1e8, 1e300]])
    s, ds = saturate(r, m, knee)
    assert np.all(s <= m) and np.all(s[r < 1.0] < m) and np.all(s[r <= a] == r[r <= a])
    assert np.all(np.diff(s) >= 0.0) and np.all(ds >= 0.0) and np.all(ds[r < 1.0] > 0.0) and np.all(ds <= 1.0)
    # The derivative matches finite differences and is continuous at the knee.
    h = 1e-7
    for r0 in (0.1, a + 1e-4, 0.23, 0.3, 1.0):
        fd = (saturate(r0 + h, m, knee)[0] - saturate(r0 - h, m, knee)[0]) / (2 * h)
        assert abs(fd - saturate(r0, m, knee)[1]) < 1e-7
    # C2 at the knee: s'' jumps by at most O(eps) (s'' = -2 tanh sech^2 / w -> 0).
    eps = 1e-6
    d_left = saturate(a - eps, m, knee)[1]
    d_right = saturate(a + eps, m, knee)[1]
    assert d_left == 1.0 and 1.0 - d_right < 1e-9


def test_invalid_arguments_are_refused_with_the_argument_named():
    f = fitted("independent")
    for kwargs, word in [({"max_speed": 0.0}, "max_speed"), ({"max_speed": -1}, "max_speed"),
                         ({"max_speed": np.inf}, "max_speed"), ({"max_speed": "x"}, "max_speed"),
                         ({"max_acceleration": np.nan}, "max_acceleration"),
                         ({"max_acceleration": 0}, "max_acceleration"),
                         ({"knee": 0.0}, "knee"), ({"knee": 1.0}, "knee"),
                         ({"knee": np.nan}, "knee"), ({"knee": True}, "knee")]:
        with pytest.raises(ValueError, match=word):
            BoundedField(f, **kwargs)
    with pytest.raises(ValueError, match="field"):
        BoundedField(object())
    with pytest.raises(ValueError, match="lo, hi"):
        max_commanded_speed(f, [0, 0, 0], [1, -1, 1])
    with pytest.raises(ValueError, match="lo, hi"):
        max_commanded_speed(f, [0, 0], [1, 1])
    with pytest.raises(ValueError, match="n:"):
        max_commanded_speed(f, [0, 0, 0], [1, 1, 1], n=1)
    # The wrapped field's own validation still applies.
    with pytest.raises(ValueError, match="X"):
        bounded("gated").velocity([np.nan, 0.0, 0.0])


def test_non_finite_wrapped_output_raises_an_arithmetic_error():
    class Broken(ConstantField):
        def velocity(self, x):
            return np.full(3, np.nan)

    with pytest.raises(ArithmeticError, match="non-finite velocity"):
        BoundedField(Broken([0.1, 0.0, 0.0])).velocity(np.zeros(3))


def test_below_the_knee_the_field_is_untouched_and_direction_is_kept():
    slow = ConstantField([0.1, -0.05, 0.0])          # 0.112 m/s < 0.2 m/s knee
    fast = ConstantField([3.0, 4.0, 0.0])            # 5 m/s
    x = np.array([0.3, 0.1, 0.5])
    np.testing.assert_array_equal(BoundedField(slow).velocity(x), slow.velocity(x))
    v = BoundedField(fast).velocity(x)
    assert 0.2499 < np.linalg.norm(v) <= 0.25
    np.testing.assert_allclose(v / np.linalg.norm(v), [0.6, 0.8, 0.0], atol=1e-15)
    # Batches and single points agree.
    b = bounded("gmm")
    P = fitted("gmm").means_ + 0.01
    np.testing.assert_allclose(b.velocity(P), np.array([b.velocity(p) for p in P]), rtol=1e-13)


# ------------------------------------------------------- bounds everywhere
@pytest.mark.parametrize("scheme", SCHEMES)
def test_bounded_commands_are_finite_and_within_bounds_everywhere(scheme):
    b = bounded(scheme)

    @SETTINGS
    @given(x=points(scheme), xdot=velocities)
    def check(x, xdot):
        v = b.velocity(x)
        a = b.acceleration(x, xdot)
        v2, a2 = b.velocity_and_acceleration(x)
        for arr in (v, a, v2, a2):
            assert np.all(np.isfinite(arr))
        assert np.linalg.norm(v) <= MAX_SPEED * (1 + 1e-12)
        assert np.linalg.norm(a) <= MAX_ACC * (1 + 1e-12)
        assert np.linalg.norm(a2) <= MAX_ACC * (1 + 1e-12)
        np.testing.assert_array_equal(v, v2)

    check()


@pytest.mark.parametrize("scheme", ["independent", "gated"])
def test_nothing_is_commanded_beyond_15_standard_deviations(scheme):
    f, b = fitted(scheme), bounded(scheme)

    @SETTINGS
    @given(x=points(scheme), xdot=velocities)
    def check(x, xdot):
        assume(np.min(f.mahalanobis(x)) >= 15.0)
        assert np.linalg.norm(f.velocity(x)) < 1e-9
        assert np.linalg.norm(b.velocity(x)) < 1e-9
        # Even along a fast motion the commanded acceleration is negligible.
        assert np.linalg.norm(b.acceleration(x, xdot)) < 1e-9

    check()


def test_the_gmm_field_does_not_stop_far_away_but_its_bound_holds():
    f, b = fitted("gmm"), bounded("gmm")
    x = np.array([50.0, 0.0, 0.0])
    assert np.linalg.norm(f.velocity(x)) > 1.0        # the reason for the bound
    assert 0.2 < np.linalg.norm(b.velocity(x)) <= MAX_SPEED * (1 + 1e-12)


# -------------------------------------------------- exact derivative (eq. 6)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_bounded_acceleration_is_the_derivative_of_the_bounded_velocity(scheme):
    f, b = fitted(scheme), bounded(scheme)
    X, _ = letter_data()
    rng = np.random.default_rng(3)

    @settings(max_examples=120, deadline=None)
    @given(i=st.integers(0, len(X) - 1), off=st.tuples(*[st.floats(-0.02, 0.02)] * 3),
           xdot=velocities)
    def check(i, off, xdot):
        x = X[i] + np.array(off)
        assume(np.linalg.norm(xdot) > 1e-3)
        h = 1e-6 / np.linalg.norm(xdot)              # 1 um along the motion
        fd = (b.velocity(x + h * xdot) - b.velocity(x - h * xdot)) / (2 * h)
        exact = b.unsaturated_acceleration(x, xdot)
        scale = max(np.linalg.norm(fd), 1e-3)
        assert np.linalg.norm(exact - fd) <= 1e-5 * scale + 1e-8
        a = b.acceleration(x, xdot)
        if np.linalg.norm(exact) <= KNEE * MAX_ACC:
            np.testing.assert_array_equal(a, exact)   # exactly the derivative
        else:
            # Saturated: same direction, smaller magnitude.
            assert np.linalg.norm(a) < np.linalg.norm(exact)
            np.testing.assert_allclose(a / np.linalg.norm(a), exact / np.linalg.norm(exact),
                                       atol=1e-12)

    check()
    # The test exercised the speed saturation: most of the letter is faster than the knee.
    speeds = np.linalg.norm(f.velocity(X[rng.choice(len(X), 200)]), axis=1)
    assert np.mean(speeds > KNEE * MAX_SPEED) > 0.5


def test_velocity_and_acceleration_is_taken_along_the_bounded_flow():
    b = bounded("gated")
    X, _ = letter_data()
    x = X[300]
    v, a = b.velocity_and_acceleration(x)
    np.testing.assert_allclose(a, b.acceleration(x, v), rtol=1e-13, atol=1e-15)
    # Along the flow the bounded field's acceleration is the derivative along the path.
    h = 1e-6 / np.linalg.norm(v)
    fd = (b.velocity(x + h * v) - b.velocity(x - h * v)) / (2 * h)
    exact = b.unsaturated_acceleration(x, v)
    assert np.linalg.norm(exact - fd) < 1e-5 * max(np.linalg.norm(fd), 1e-3)


def test_pass_throughs():
    f, b = fitted("independent"), bounded("independent")
    x = f.means_[0]
    assert b.n_components_ == f.n_components_ and b.dim_ == 3
    np.testing.assert_array_equal(b.means_, f.means_)
    np.testing.assert_array_equal(b.covariances_, f.covariances_)
    np.testing.assert_array_equal(b.weights(x), f.weights(x))
    np.testing.assert_array_equal(b.mahalanobis(x), f.mahalanobis(x))
    # Analytic fields without means_: the pass-through says so.
    c = BoundedField(CircleField([0, 0, 0], [0, 0, 1], 0.1, 0.5))
    assert c.n_components_ == 0
    with pytest.raises(AttributeError):
        c.means_


# ------------------------------------------------------------ speed report
def _hand_made(A, b, mean, std, c, weighting="independent"):
    """A one-component 3-D FlowField with given A (3, 3), b (3,), isotropic std [m]."""
    f = dff.FlowField(1, weighting)
    f._set_fitted(means=[mean], covariances=[std ** 2 * np.eye(3)], A=[A], b=[b],
                  component_c=[c], component_skill=[0], skill_names=["hand"])
    return f


def test_speed_report_finds_an_analytic_maximum_at_a_point():
    # v = b0 exp(-|x - mu|^2 / (2 c s^2)): the maximum |b0| is at mu, off the grid.
    mu = np.array([0.1234, -0.0567, 0.0891])
    f = _hand_made(np.zeros((3, 3)), np.array([0.3, -0.4, 1.2]), mu, 0.02, 1.5)
    rep = max_commanded_speed(f, [-0.2, -0.2, -0.2], [0.2, 0.2, 0.2], n=11)
    assert rep["grid_max_speed"] < 1.3 - 1e-3          # the grid alone misses it
    assert abs(rep["max_speed"] - 1.3) < 1e-9
    assert np.linalg.norm(rep["argmax"] - mu) < 1e-4


def test_speed_report_finds_an_analytic_maximum_on_a_ring():
    # A rotation about the z axis through mu at omega [rad/s]: speed
    # omega rho exp(-rho^2 / (2 c s^2)), largest at rho = s sqrt(c):
    # omega s sqrt(c) exp(-1/2).
    omega, s, c = 4.0, 0.03, 2.0
    mu = np.array([0.5, 0.01, 0.3])
    A = omega * np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    f = _hand_made(A, -A @ mu, mu, s, c)
    expected = omega * s * np.sqrt(c) * np.exp(-0.5)
    rep = max_commanded_speed(f, mu - 0.2, mu + 0.2, n=15)
    assert abs(rep["max_speed"] - expected) < 1e-8 * expected
    rho = np.linalg.norm((rep["argmax"] - mu)[:2])
    assert abs(rho - s * np.sqrt(c)) < 1e-4
    # With a bound of 0.1 m/s the bounded maximum is s(expected) < 0.1.
    b = BoundedField(f, max_speed=0.1)
    rep_b = max_commanded_speed(b, mu - 0.2, mu + 0.2, n=15)
    from drake_flowfield.learning.safety import saturate as sat
    assert abs(rep_b["max_speed"] - float(sat(expected, 0.1, 0.8)[0])) < 1e-8
    text = speed_report(b)
    assert f"{float(sat(expected, 0.1, 0.8)[0]):.4f} m/s" in text
    assert f"{expected:.4f} m/s" in text


def test_speed_report_of_the_letter_skills():
    for scheme in SCHEMES:
        text = speed_report(bounded(scheme), n=11)
        print(f"--- {scheme}\n{text}")
        assert "max commanded speed" in text and "unbounded field" in text
    with pytest.raises(ValueError, match="lo, hi"):
        speed_report(CircleField([0, 0, 0], [0, 0, 1], 0.1, 0.5))


def test_the_bounded_fields_one_pass_equals_its_three_calls():
    """BoundedField.velocity_acceleration_weights (the sampler's one pass, the wrapped
    FlowField's compiled kernel) against velocity, acceleration along it and weights."""
    from pathlib import Path

    from drake_flowfield import FlowField
    from drake_flowfield.learning.fields import ConstantField

    f = FlowField.load(Path(__file__).parent / "golden" / "skill_B_gated.json")
    bounded = BoundedField(f, max_speed=0.1)              # (B runs faster: the bound acts)
    rng = np.random.default_rng(0)
    clipped = 0
    for _ in range(100):
        p = f.means_[rng.integers(f.n_components_)] + rng.normal(0.0, 0.01, 3)
        v, a, h = bounded.velocity_acceleration_weights(p)
        v3 = bounded.velocity(p)
        np.testing.assert_allclose(v, v3, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(a, bounded.acceleration(p, v3), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(h, bounded.weights(p), rtol=1e-12, atol=1e-15)
        xd = rng.normal(0.0, 0.1, 3)
        np.testing.assert_allclose(bounded.velocity_acceleration_weights(p, xd)[1],
                                   bounded.acceleration(p, xd), rtol=1e-10, atol=1e-12)
        clipped += np.linalg.norm(f.velocity(p)) > 0.08
        # Bit for bit the arrays' arithmetic on the wrapped field's own one pass.
        for xdot in (None, xd):
            v0, a0, _ = f.velocity_acceleration_weights(p, xdot)
            v_b, phi, dphi_r = bounded._bound_velocity(v0)
            a_b = bounded._bound_acceleration(v0, phi * a0 if xdot is None else a0, phi, dphi_r)
            v1, a1, _ = bounded.velocity_acceleration_weights(p, xdot)
            np.testing.assert_array_equal(v1, v_b)
            np.testing.assert_array_equal(a1, a_b)
    assert clipped > 10                                      # the knee was passed

    class Broken:                       # a wrapped field whose one pass is not finite
        n_components_, dim_ = 0, 3
        velocity = acceleration = weights = None

        def __init__(self, bad):
            self.bad = bad

        def velocity_acceleration_weights(self, x, xdot=None):
            v, a = np.full(3, 0.3), np.zeros(3)
            (v if self.bad == "velocity" else a)[1] = np.nan
            return v, a, np.zeros(0)
    for bad in ("velocity", "acceleration"):
        broken = BoundedField.__new__(BoundedField)
        broken.field, broken.max_speed, broken.max_acceleration, broken.knee = \
            Broken(bad), 0.25, 2.0, 0.8
        with pytest.raises(FloatingPointError, match=f"non-finite {bad}"):
            broken.velocity_acceleration_weights(np.zeros(3))
    plain = BoundedField(ConstantField(np.array([0.3, 0.0, 0.0])), max_speed=0.25)
    v, a, h = plain.velocity_acceleration_weights(np.zeros(3))   # (no one-pass method)
    assert 0.2 < np.linalg.norm(v) <= 0.25 and np.all(a == 0.0)
    np.testing.assert_array_equal(h, plain.weights(np.zeros(3)))
