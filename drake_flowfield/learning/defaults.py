"""The defaults for skills learned from kinesthetic demonstrations (``learn``, the demo, ``run``).

``FlowField(**SKILL_DEFAULTS, weighting=...)`` fitted with the demonstrations'
``groups`` on velocities smoothed over :data:`SMOOTHING_TIME`: chained local
attractors (docs/method.md, section 10), K from the arc length, a region at
least 5 % of the data's extent wide. The estimator's own defaults stay the
paper's (``dynamics="free"``).
"""

from __future__ import annotations

__all__ = ["POLYORDER", "SKILL_DEFAULTS", "SMOOTHING_TIME", "WEIGHTING",
           "skill_params", "smoothing_window"]

#: FlowField parameters of a learned skill.
SKILL_DEFAULTS = dict(n_components="auto", dynamics="chained", lookahead_time=0.3,
                      contraction=0.5, min_width="auto", across_contraction=0.0)
#: The weighting scheme of a learned skill.
WEIGHTING = "gated"
#: Savitzky-Golay smoothing window of the demonstrations [s].
SMOOTHING_TIME = 0.3
#: Savitzky-Golay polynomial order.
POLYORDER = 3


def smoothing_window(seconds: float, dt: float, polyorder: int = POLYORDER) -> int:
    """The Savitzky-Golay window [samples] of a smoothing time ``seconds`` [s] at period ``dt`` [s].

    The odd number of samples nearest ``seconds / dt`` (an even ratio rounds
    up), at least ``polyorder + 2``; 0 (no smoothing) for ``seconds == 0``.
    """
    if seconds <= 0:
        return 0
    ratio = round(seconds / dt, 6)                  # 0.3 / 0.01 is 30, not 29.999...
    return max(2 * int(ratio // 2) + 1, polyorder + 2)


def skill_params(weighting: str, **overrides) -> dict:
    """The FlowField parameters of a learned skill under ``weighting``:
    :data:`SKILL_DEFAULTS`, then ``overrides``."""
    params = dict(SKILL_DEFAULTS, weighting=weighting)
    params.update(overrides)
    return params
