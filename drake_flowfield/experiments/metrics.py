"""Metrics of a stop-and-switch run, computed from its logs (numpy only).

Phases of the script (from the scenario's grasps): the first grasp pulls the
tip away and releases it; the second guides it into another skill's region
and releases it there. Definitions:

- ``pull_force_mean``, ``pull_force_peak`` [N]: the hand force's magnitude
  during the first grasp; ``pull_work`` [J]: the hand's mechanical effort,
  the integral of ``|F . v_WT|`` (work done on the arm and work absorbed
  from it both cost the person effort); ``pull_net_work`` [J]: the signed
  integral.
- ``release_speed_max`` [m/s], ``release_displacement`` [m]: the tip's
  largest speed, and its largest distance from where it was released, in the
  ``hold_window`` (3 s) after the first release.
- ``release_settle_time`` [s]: time after the first release until the
  commanded speed ``|v_WT_desired|`` stays below 1 mm/s (None if it does not
  within the window).
- ``drawn_mean_distance`` [m]: after the second release, the mean distance
  from the drawn tip points to the nearest point of any demonstration of
  the target skill; ``drawn_arc_ratio``: the drawn path's arc length over the
  mean demonstration's (drawn points within 3 cm of the skill's
  demonstrations only, so that a tip that wanders away is not credited);
  ``drawn_arc_ratio_remaining``: the same arc over the mean length of the
  demonstrations from their points nearest the release position to their
  ends (the hand releases the tip a little way into the skill, so the full
  ratio cannot reach 1); ``drawn_end_error`` [m]: the mean distance from the
  last drawn point to the demonstrations' end points.
- ``energy_pull``, ``energy_after_release``, ``energy_run`` [J]: the net
  energy the controller injected (net of gravity compensation, the
  controller's own ``energy`` log) during the first grasp, in the
  ``hold_window`` after its release and over the whole run;
  ``power_peak`` [W] its largest net power; ``tank_level_min`` [J] the
  energy tank's lowest level; ``tank_margin_min`` [J] the least of
  ``capacity + returned - injected`` over the run (the tank's invariant:
  >= 0).
- ``push_speed`` [m/s], ``push_coast`` [m], ``push_rest_time`` [s]: the
  free-space push (:func:`drake_flowfield.experiments.runs.free_space_push`),
  where the demo adds them.
- ``rms_velocity_error`` [m/s], ``rms_acceleration_error`` [m/s^2]: desired
  against actual tip velocity and acceleration during autonomous motion (no
  grasp, field active: sum of weights > 0.1); the actual acceleration is the
  derivative of the logged tip velocity (Savitzky-Golay, 9 samples).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial import cKDTree

from drake_flowfield.experiments.config import parse_target

__all__ = ["scenario_metrics", "format_table", "ratios", "index_at", "actual_acceleration"]

SPEED_EPS = 1e-3


def index_at(t, time) -> int:
    """Index of the first sample at or after ``time`` (clamped)."""
    return int(min(np.searchsorted(np.asarray(t).reshape(-1), time - 1e-9), len(t) - 1))


def actual_acceleration(t, v):
    """Tip acceleration (N, 3) [m/s^2] from the logged velocity (Savitzky-Golay)."""
    t = np.asarray(t).reshape(-1)
    dt = float(np.median(np.diff(t)))
    w = min(9, len(t) - (1 - len(t) % 2))
    if w < 5:
        return np.gradient(v, dt, axis=0)
    return savgol_filter(v, w, 3, deriv=1, delta=dt, axis=0, mode="interp")


def _arc(p):
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def scenario_metrics(cfg, logs, demos_by_skill, hold_window: float = 3.0) -> dict:
    """Compute the run's metrics (see the module docstring) as a JSON-ready dict."""
    t = np.asarray(logs["t"]).reshape(-1)
    p, v = logs["p_WT"], logs["v_WT"]
    f = logs["f_human"]
    vd = np.linalg.norm(logs["v_WT_desired"], axis=1)
    out = {"weighting": cfg.weighting, "duration_s": float(t[-1])}
    grasps = list(cfg.grasps)
    if grasps:
        g = grasps[0]
        i0, i1 = index_at(t, g.t_start), index_at(t, g.t_end)
        fm = np.linalg.norm(f[i0:i1], axis=1)
        power = np.sum(f[i0:i1] * v[i0:i1], axis=1)
        out["pull_force_mean"] = float(fm.mean()) if len(fm) else 0.0
        out["pull_force_peak"] = float(fm.max()) if len(fm) else 0.0
        out["pull_work"] = float(np.trapezoid(np.abs(power), t[i0:i1])) if len(fm) > 1 else 0.0
        out["pull_net_work"] = float(np.trapezoid(power, t[i0:i1])) if len(fm) > 1 else 0.0
        j1 = index_at(t, g.t_end + hold_window)
        p_rel = p[i1]
        out["release_point"] = p_rel.tolist()
        out["release_speed_max"] = float(np.linalg.norm(v[i1:j1 + 1], axis=1).max())
        out["release_displacement"] = float(np.linalg.norm(p[i1:j1 + 1] - p_rel, axis=1).max())
        below = vd[i1:] < SPEED_EPS
        # First index after which the commanded speed stays below the threshold
        # within the hold window.
        end = j1 - i1 + 1
        win = below[:end]
        settle = None  # never, within the window
        if win.size and win[-1]:
            k = len(win) - 1
            while k > 0 and win[k - 1]:
                k -= 1
            settle = float(t[i1 + k] - t[i1])
        out["release_settle_time"] = settle
        nearest = min(np.linalg.norm(np.vstack(d) - p_rel, axis=1).min()
                      for d in demos_by_skill.values())
        out["release_distance_to_skills"] = float(nearest)
    if "energy" in logs:
        injected = np.asarray(logs["energy"])[:, 0]
        if grasps:
            g = grasps[0]
            i0, i1 = index_at(t, g.t_start), index_at(t, g.t_end)
            out["energy_pull"] = float(injected[i1] - injected[i0])
            out["energy_after_release"] = float(injected[index_at(t, g.t_end + hold_window)]
                                                - injected[i1])
        out["energy_run"] = float(injected[-1])
        out["power_peak"] = float(np.max(logs["power"]))
        E = np.asarray(logs["energy"])
        out["tank_level_min"] = float(np.min(E[:, 1]))
        # The tank's invariant: injected <= initial level (the capacity) + returned.
        out["tank_margin_min"] = float(np.min(cfg.gains.tank_capacity + E[:, 2] - E[:, 0]))
    target = parse_target(grasps[1].to, list(demos_by_skill))[1] \
        if len(grasps) >= 2 and grasps[1].to and grasps[1].to != "away" else ""
    if target in demos_by_skill:
        g2 = grasps[1]
        k0 = index_at(t, g2.t_end)
        drawn = p[k0:]
        demos = demos_by_skill[target]
        tree = cKDTree(np.vstack(demos))
        d, _ = tree.query(drawn)
        out["drawn_skill"] = target
        out["drawn_mean_distance"] = float(d.mean())
        near = drawn[d < 0.03]
        mean_arc = float(np.mean([_arc(x) for x in demos]))
        out["drawn_arc_ratio"] = _arc(near) / mean_arc if mean_arc > 0 else 0.0
        out["demo_arc_length"] = mean_arc
        # The part of the skill still ahead at the release: each demonstration
        # from its point nearest the release position to its end.
        p_rel = p[k0]
        remaining = float(np.mean([_arc(x[int(np.argmin(np.linalg.norm(x - p_rel, axis=1))):])
                                   for x in demos]))
        out["drawn_arc_ratio_remaining"] = _arc(near) / remaining if remaining > 0 else 0.0
        out["drawn_end_error"] = float(np.mean([np.linalg.norm(drawn[-1] - x[-1])
                                                for x in demos]))
    # Autonomous motion: no grasp and an active field.
    grasping = np.zeros(len(t), dtype=bool)
    for g in grasps:
        grasping[index_at(t, g.t_start):index_at(t, g.t_end + 0.3)] = True
    active = (np.asarray(logs["weights"]).sum(axis=1) > 0.1) & ~grasping
    if active.any():
        a_act = actual_acceleration(t, v)
        ev = np.linalg.norm(logs["v_WT_desired"][active] - v[active], axis=1)
        ea = np.linalg.norm(logs["a_WT_desired"][active] - a_act[active], axis=1)
        out["rms_velocity_error"] = float(np.sqrt(np.mean(ev ** 2)))
        out["rms_acceleration_error"] = float(np.sqrt(np.mean(ea ** 2)))
        out["rms_desired_speed"] = float(np.sqrt(np.mean(vd[active] ** 2)))
    tau = np.asarray(logs["tau"])
    out["peak_torque_abs"] = np.abs(tau).max(axis=0).tolist()
    out["peak_tip_speed"] = float(np.linalg.norm(v, axis=1).max())
    return out


def ratios(summary: dict) -> dict:
    """Effort ratios between schemes (gmm against independent)."""
    ind, gmm = summary.get("independent", {}), summary.get("gmm", {})
    def ratio(key):
        a, b = gmm.get(key), ind.get(key)
        return float(a / b) if a is not None and b not in (None, 0) else None
    return {"effort_ratio_gmm_vs_independent": ratio("pull_work"),
            "mean_force_ratio_gmm_vs_independent": ratio("pull_force_mean")}


#: The rows of :func:`format_table`: metric key | label | digits after the point.
#: Metrics in metres (per second, per second squared) are shown in millimetres.
_ROWS_TABLE = """
pull_force_mean           | pull: mean hand force [N]                | 1
pull_force_peak           | pull: peak hand force [N]                | 1
pull_work                 | pull: hand work [J]                      | 2
push_speed                | free-space 10 N push: speed at 0.3 s [mm/s] | 0
push_coast                | free-space push: coast after it [mm]     | 1
push_rest_time            | free-space push: at rest after [s]       | 2
energy_pull               | injected energy: pull [J]                | 2
energy_after_release      | injected energy: 3 s after release [J]   | 2
energy_run                | injected energy: whole run [J]           | 2
power_peak                | peak injected power [W]                  | 1
tank_level_min            | energy tank: lowest level [J]            | 2
tank_margin_min           | tank invariant: least margin [J]         | 2
release_displacement      | after release: displacement in 3 s [mm]  | 1
release_speed_max         | after release: peak tip speed [mm/s]     | 1
release_settle_time       | commanded speed < 1 mm/s after [s]       | 2
drawn_mean_distance       | drawn B: mean distance to demos [mm]     | 1
drawn_arc_ratio           | drawn B: arc length / demos'             | 2
drawn_arc_ratio_remaining | drawn B: arc / demos' after release      | 2
drawn_end_error           | drawn B: end to demos' ends [mm]         | 1
rms_velocity_error        | RMS velocity error [mm/s]                | 1
rms_acceleration_error    | RMS acceleration error [mm/s^2]          | 0
peak_tip_speed            | peak tip speed [mm/s]                    | 0
"""


def _parse_rows(table: str):
    """(key, label, scale, format) per line of ``table``; scale 1e3 for millimetres."""
    rows = []
    for line in table.strip().splitlines():
        key, label, digits = (cell.strip() for cell in line.split("|"))
        scale = 1e3 if "[mm" in label else 1.0
        rows.append((key, label, scale, f"{{:.{int(digits)}f}}"))
    return rows


#: (metric key, label, scale from the metric's SI unit to the label's, format).
ROWS = _parse_rows(_ROWS_TABLE)


def format_table(summary: dict) -> str:
    """A plain-text table: one row per metric, one column per scheme."""
    schemes = [k for k in summary if not k.startswith("_")]
    width = max(len(r[1]) for r in ROWS)
    lines = [f"{'metric':{width}s} " + " ".join(f"{s:>12s}" for s in schemes)]
    for key, label, scale, fmt in ROWS:
        cells = []
        for s in schemes:
            v = summary[s].get(key)
            # A time that was measured but never came (None), against a metric not measured.
            measured = summary[s].get("release_displacement") is not None \
                if key == "release_settle_time" else key in summary[s]
            never = key in ("release_settle_time", "push_rest_time") and measured
            cells.append("-" if v is None and not never else "never" if v is None else
                         fmt.format(v * scale))
        lines.append(f"{label:{width}s} " + " ".join(f"{c:>12s}" for c in cells))
    return "\n".join(lines)
