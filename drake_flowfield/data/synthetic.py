"""Synthetic demonstrations: what a person's kinesthetic demonstrations of a simple skill look like.

An open arc drawn on a vertical plane, several times, each a little different
(radius, start angle, sensor noise): planar data, the case where a fit must
not make its region a sheet (docs/method.md, sections 9 and 10).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._validate import InputError

__all__ = ["arc_demonstrations"]


def arc_demonstrations(n: int = 5, *, center=(0.6, 0.0, 0.5), radius: float = 0.08,
                       sweep_deg: float = 270.0, speed: float = 0.125, noise: float = 0.001,
                       dt: float = 0.01, seed: int = 0) -> list:
    """Planar noisy demonstrations of an open arc in the plane x = center[0].

    Each starts at the bottom of the circle (-90 degrees), sweeps ``sweep_deg``
    counter-clockwise on a minimum-jerk timing and rests 0.3 s at both ends.

    Parameters
    ----------
    n : int
        Number of demonstrations.
    center : array-like, shape (3,)
        Centre of the circle [m], world frame.
    radius : float
        Mean radius [m]; each demonstration's varies by 5 % (1 sd).
    sweep_deg : float
        Swept angle [deg], in (0, 360).
    speed : float
        Mean speed along the arc [m/s].
    noise : float
        Standard deviation of the position noise [m], independent per sample and axis.
    dt : float
        Sample period [s].
    seed : int

    Returns
    -------
    list of ndarray, each shape (T_i, 3)
        Tip positions [m].
    """
    center = np.asarray(center, dtype=float)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise InputError(f"center must be 3 finite numbers [m], got {center.tolist()}")
    for name, value in (("radius", radius), ("speed", speed), ("dt", dt)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be positive and finite, got {value}")
    if not (0.0 < sweep_deg < 360.0):
        raise InputError(f"sweep_deg must be in (0, 360) degrees, got {sweep_deg}")
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be >= 0 [m], got {noise}")
    if int(n) < 1:
        raise InputError(f"n must be at least 1, got {n}")
    rng = np.random.default_rng(seed)
    sweep = np.radians(sweep_deg)
    demos = []
    for _ in range(int(n)):
        r = radius * (1 + 0.05 * rng.normal())
        T = sweep * r / speed
        t = np.arange(0.0, T + 0.6, dt)
        u = np.clip((t - 0.3) / T, 0.0, 1.0)
        th = np.radians(-90.0) + 0.05 * rng.normal() + sweep * u ** 3 * (10 - 15 * u + 6 * u * u)
        p = np.column_stack([np.full_like(th, center[0]), center[1] + r * np.cos(th),
                             center[2] + r * np.sin(th)])
        demos.append(p + noise * rng.normal(size=p.shape))
    return demos
