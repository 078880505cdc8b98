"""Velocities from sampled positions, the smoothing chosen from the data.

A Savitzky-Golay filter of order :data:`POLYORDER` over ``w`` samples gives
the positions and their derivative (:func:`drake_flowfield.data.demos.differentiate`).
A wide window removes noise and flattens corners; which ``w`` is right
depends on the noise and on how fast the motion turns per sample, not on a
time constant. :func:`choose_window` picks, among odd windows from
``POLYORDER + 2`` samples up to the shortest demonstration, the one of least
estimated velocity error (mean over every sample of every demonstration):

- the position noise ``sigma`` [units] of each demonstration is estimated from
  its fourth differences, robustly (``median |Delta^4 x| / 0.6745 /
  sqrt(70)``: for white noise ``Var(Delta^4 x) = 70 sigma^2``; on a smooth
  signal the differences of the signal itself enter too, so the estimate
  errs towards more smoothing);
- for a window ``w`` with derivative filter ``h_w`` (its interior
  coefficients, ``scipy.signal.savgol_coeffs``) and ``v_w`` the velocities it
  gives, the error against the true velocity ``v`` is estimated against the
  least smoothed ``v_0`` (window ``w_0 = POLYORDER + 2``, nearly unbiased but
  noisy)::

      E|v_w - v|^2  ~  mean |v_w - v_0|^2 + d sigma^2 (2 <h_w, h_0> - |h_0|^2)

  (the difference ``v_w - v_0`` holds the bias of ``v_w`` and the noise of
  both; what the noise adds to it is taken out, and the noise of ``v_w``,
  ``d sigma^2 |h_w|^2``, put back in). On noise-free data it is least at
  ``w_0``; the noisier the data and the slower they turn, the wider.

Demonstrations whose sample times are not uniform are differentiated on their
times (second-order differences), without smoothing. numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from drake_flowfield._validate import InputError
from drake_flowfield.data.demos import demonstrations_to_xy, differentiate
from drake_flowfield.learning.defaults import POLYORDER, smoothing_window

__all__ = ["SmoothingChoice", "candidate_windows", "choose_window",
           "estimate_velocities", "noise_level", "sample_periods", "window_risk"]

#: Relative spread of a demonstration's sample periods below which it counts as uniform.
_UNIFORM = 1e-6


def sample_periods(times):
    """Each demonstration's constant sample period [s], None for one that is not uniform.

    Parameters
    ----------
    times : sequence of array, shape (T_i,)
        Sample times [s], increasing.

    Returns
    -------
    list of float or None
    """
    out = []
    for t in times:
        steps = np.diff(np.asarray(t, dtype=float))
        mean = float(np.mean(steps)) if len(steps) else math.nan
        uniform = len(steps) > 0 and np.ptp(steps) <= _UNIFORM * max(mean, 1e-300)
        out.append(mean if uniform else None)
    return out


def noise_level(x) -> float:
    """Robust estimate of the white position noise of one demonstration [units of x].

    Parameters
    ----------
    x : array, shape (T, d)
        Positions; T >= 5.

    Returns
    -------
    sigma : float
        ``median |Delta^4 x| / 0.6745 / sqrt(70)`` over all samples and coordinates.
    """
    d4 = np.diff(np.asarray(x, dtype=float), 4, axis=0)
    return float(np.median(np.abs(d4)) / 0.6745 / math.sqrt(70.0))


def candidate_windows(shortest: int, polyorder: int = POLYORDER):
    """Odd windows [samples] from ``polyorder + 2`` up to ``shortest``, about 12 % apart
    (every odd one up to 15)."""
    w0 = polyorder + 2 + (polyorder + 2 + 1) % 2      # the smallest odd window >= polyorder + 2
    out, w = [], w0
    while w <= shortest:
        out.append(w)
        w = max(w + 2, 2 * int(round(1.12 * w / 2)) + 1)
    return out


def _interior(w: int, dt: float, polyorder: int) -> np.ndarray:
    return savgol_coeffs(w, polyorder, deriv=1, delta=dt, use="dot")


def window_risk(demos, periods, windows, sigmas, polyorder: int = POLYORDER) -> np.ndarray:
    """Estimated mean squared velocity error [units^2/s^2] of each window.

    Parameters
    ----------
    demos : sequence of array, shape (T_i, d)
        Uniformly sampled demonstrations.
    periods : sequence of float
        Their sample periods [s].
    windows : sequence of int
        Odd windows, the first the least smoothed (the reference ``w_0``).
    sigmas : sequence of float
        Their position noise (:func:`noise_level`) [units].

    Returns
    -------
    risk : ndarray, shape (len(windows),)
        Mean over all samples (see the module's docstring).
    """
    w0 = windows[0]
    total = np.zeros(len(windows))
    n = 0
    for x, dt, sigma in zip(demos, periods, sigmas):
        d = x.shape[1]
        h0 = _interior(w0, dt, polyorder)
        v0 = savgol_filter(x, w0, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
        for j, w in enumerate(windows):
            hw = _interior(w, dt, polyorder)
            pad = (w - w0) // 2
            cross = float(hw[pad:pad + w0] @ h0)
            v = savgol_filter(x, w, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
            bias_and_noise = np.sum((v - v0) ** 2)
            total[j] += bias_and_noise + len(x) * d * sigma ** 2 * (2.0 * cross - h0 @ h0)
        n += len(x)
    return total / n


@dataclass
class SmoothingChoice:
    """How the velocities were estimated, and why (what ``learn`` prints).

    Attributes
    ----------
    window : int
        Savitzky-Golay window [samples]; 0: none (differences on the times).
    how : str
        ``"auto"`` (chosen from the data), ``"seconds"``, ``"samples"`` (given),
        ``"off"``, or ``"non-uniform"`` (the times are not uniform: no smoothing).
    period : float
        Median sample period of the demonstrations [s] (NaN if not uniform).
    noise : float
        Median estimated position noise [units] (NaN unless ``how == "auto"``).
    windows, risks : list
        The windows tried and their estimated mean squared error (auto only).
    """

    window: int
    how: str
    period: float = math.nan
    noise: float = math.nan
    windows: list = field(default_factory=list)
    risks: list = field(default_factory=list)

    def describe(self, unit: str = "m") -> str:
        """One line: what was chosen and why."""
        if self.window == 0:
            if self.how == "non-uniform":
                return ("velocities: second-order differences on the sample times (the times "
                        "are not uniform, so no smoothing)")
            return "velocities: second-order differences, no smoothing (smoothing off)"
        head = (f"velocities: Savitzky-Golay, order {POLYORDER}, window {self.window} samples "
                f"({self.window * self.period:.3g} s at dt = {self.period:.4g} s)")
        if self.how != "auto":
            return f"{head}, as given"
        return (f"{head}, chosen from the data: position noise {self.noise:.2g} {unit} "
                f"(fourth differences); of the windows of {self.windows[0]}-{self.windows[-1]} "
                f"samples, the one of least estimated velocity error (bias and noise)")


def choose_window(demos, periods, polyorder: int = POLYORDER) -> SmoothingChoice:
    """The window of least estimated velocity error (module docstring).

    Parameters
    ----------
    demos : sequence of array, shape (T_i, d)
        Uniformly sampled demonstrations, T_i >= polyorder + 2.
    periods : sequence of float
        Their sample periods [s].

    Returns
    -------
    SmoothingChoice
    """
    demos = [np.asarray(x, dtype=float) for x in demos]
    windows = candidate_windows(min(len(x) for x in demos), polyorder)
    if not windows:
        raise InputError(f"demos: the shortest demonstration has "
                         f"{min(len(x) for x in demos)} samples, too few to smooth")
    sigmas = [noise_level(x) for x in demos]
    risk = window_risk(demos, periods, windows, sigmas, polyorder)
    j = int(np.argmin(risk))
    return SmoothingChoice(window=windows[j], how="auto", period=float(np.median(periods)),
                           noise=float(np.median(sigmas)),
                           windows=list(windows), risks=[float(r) for r in risk])


def estimate_velocities(demos, times, smoothing="auto", polyorder: int = POLYORDER):
    """Positions, velocities and demonstration labels for a fit, and how they were made.

    Parameters
    ----------
    demos : sequence of array, shape (T_i, d)
        Positions [units].
    times : sequence of array, shape (T_i,)
        Sample times [s].
    smoothing : "auto", float or ("samples", int)
        ``"auto"``: the window of :func:`choose_window`; a number of seconds
        (0: no smoothing): the odd window nearest it at the median period, at
        least ``polyorder + 2``; ``("samples", w)``: that window (0: none).
        Smoothing needs every demonstration uniformly sampled: otherwise
        ``"auto"`` falls back to differences on the times, and a window asked
        for explicitly is refused.

    Returns
    -------
    X, Xdot : ndarray, shape (sum T_i, d)
        Smoothed positions and their velocities [units/s].
    groups : ndarray of int, shape (sum T_i,)
    choice : SmoothingChoice
    """
    periods = sample_periods(times)
    uniform = all(p is not None for p in periods)
    if isinstance(smoothing, tuple):
        asked, window = "samples", int(smoothing[1])
    elif isinstance(smoothing, str):
        if smoothing != "auto":
            raise InputError(f"smoothing: expected 'auto', seconds or ('samples', w), "
                             f"got {smoothing!r}")
        asked, window = "auto", None
    else:
        seconds = float(smoothing)
        if not (math.isfinite(seconds) and seconds >= 0):
            raise InputError(f"smoothing: expected seconds >= 0, got {smoothing!r}")
        asked = "seconds"
        window = (smoothing_window(seconds, float(np.median(periods)), polyorder)
                  if seconds > 0 and uniform else 0 if seconds == 0 else None)
    if asked != "auto" and window == 0:
        choice = SmoothingChoice(0, "off")
    elif not uniform:
        if asked != "auto":
            raise InputError("smoothing: needs a constant sample period in each "
                             "demonstration; these sample times are not uniform (use 0)")
        choice = SmoothingChoice(0, "non-uniform")
    elif asked == "auto":
        choice = choose_window(demos, periods, polyorder)
    else:
        shortest = min(len(x) for x in demos)
        if window > shortest:
            raise InputError(f"smoothing: a window of {window} samples is longer than the "
                             f"shortest demonstration ({shortest} samples)")
        choice = SmoothingChoice(window, asked, period=float(np.median(periods)))
    if choice.window == 0:
        X, Xdot, groups = demonstrations_to_xy(demos, times=times, return_groups=True)
        return X, Xdot, groups, choice
    Xs, Vs = [], []
    for i, (x, dt) in enumerate(zip(demos, periods)):
        try:
            xs, v = differentiate(x, dt=dt, smoothing_window=choice.window, polyorder=polyorder)
        except InputError as err:
            raise InputError(f"demos[{i}]: {err}") from None
        Xs.append(xs)
        Vs.append(v)
    groups = np.repeat(np.arange(len(Xs)), [len(x) for x in Xs])
    return np.vstack(Xs), np.vstack(Vs), groups, choice
