"""Metrics of a stop-and-switch run, computed from its logs (numpy only).

Phases of the script (from the scenario's grasps): the first grasp pulls the
tip away and releases it; the last grasp that guides it to a skill (``to:``
a skill) releases it in that skill's region. Definitions, in SI units as
computed (:func:`scenario_metrics` returns them with the unit in the key and
the value in that unit, :data:`UNITS`: ``pull_work_J``, ``drawn_mean_distance_mm``,
``rms_velocity_error_mm_per_s``):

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
- ``drawn_mean_distance`` [m]: after that release, the mean distance
  from the drawn tip points to the nearest point of any demonstration of
  the target skill; ``drawn_arc_ratio``: the drawn path's arc length over the
  mean demonstration's (drawn points within 3 cm of the skill's
  demonstrations only, so that a tip that wanders away is not credited);
  ``drawn_arc_ratio_remaining``: the same arc over the mean length of the
  demonstrations from their points nearest the release position to their
  ends (the hand releases the tip a little way into the skill, so the full
  ratio cannot reach 1; the drawn path, smoother than a hand's, is shorter);
  ``drawn_arc_passed_remaining``: the share of those remaining arcs up to the
  furthest point the drawn path passes within 10 mm (the robustness
  campaign's "passed"; mean over the demonstrations); ``drawn_end_error`` [m]: the mean distance from the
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

__all__ = ["scenario_metrics", "skill_results", "skill_runs", "format_table", "ratios",
           "index_at", "actual_acceleration", "UNITS", "with_units"]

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


def skill_runs(cfg, t):
    """When each skill runs: ``{skill: (t_from, t_to)}`` [s], its last stretch of the run.

    The start skill (``start_skill``, else the first) runs from 0; a grasp ``to:`` a skill
    releases that skill at its end; every stretch ends where the next grasp starts, or at
    the end of the run. A correcting grasp (``refine: true``) does not end it: the skill
    goes on, refined, from its release.
    """
    names = [s.name for s in cfg.skills]
    starts = [(0.0, cfg.start_skill or names[0])]
    for g in cfg.grasps:
        if g.to:
            kind, skill, _ = parse_target(g.to, names)
            if kind == "skill":
                starts.append((float(g.t_end), skill))
    end = float(np.asarray(t).reshape(-1)[-1])
    out = {}
    for t_from, skill in sorted(starts):
        t_to = min([g.t_start for g in cfg.grasps if g.t_start > t_from and not g.refine]
                   + [end])
        out[skill] = (t_from, float(t_to))
    return out


def skill_results(cfg, logs, field) -> dict:
    """Per skill run (:func:`skill_runs`), what the robustness campaign measures, by its own
    code (:func:`~drake_flowfield.experiments.robustness.skill_progress`), with units:
    ``end_distance_mm`` (the tip's last position of the stretch to the skill's end),
    ``arc_passed_percent`` (of the reference arc from where it was released),
    ``time_to_rest_s`` (from the release; None if still moving when the stretch ends) and
    ``max_deviation_mm`` (the largest distance to the demonstrations, from the release, or
    1 s after it for a release inside the skill), with ``from_s`` and ``to_s``. A skill
    without stored demonstration paths is left out."""
    from drake_flowfield.experiments.robustness import release_phase, skill_progress

    t = np.asarray(logs["t"]).reshape(-1)
    p = np.asarray(logs["p_WT"])
    out = {}
    order = [s.name for s in cfg.skills]
    for skill, (t_from, t_to) in skill_runs(cfg, t).items():
        # A single skill file keeps its own name in the pooled field; else the scenario's.
        i = field.skill_names_.index(skill) if skill in field.skill_names_ else \
            order.index(skill) if len(order) == len(field.skill_names_) else None
        if i is None:
            continue
        name = field.skill_names_[i]
        if field.reference_paths_[i] is None or not len(field.demonstration_paths_[i]) \
                or not np.all(np.isfinite(field.reference_paths_[i])):
            continue
        upto = t <= t_to + 1e-9
        tt, pp = t[upto], p[upto]
        k0 = index_at(tt, t_from)
        phase = release_phase(field, name, pp[k0]) if t_from > 0 else 0.0
        settle = tt >= t_from + (1.0 if phase > 0 else 0.0) - 1e-9
        r = skill_progress(field, name, tt, pp, t_from, phase, settle=settle)
        out[skill] = {"from_s": t_from, "to_s": t_to,
                      "end_distance_mm": 1e3 * r["end_error"],
                      "arc_passed_percent": 100.0 * r["arc_passed"],
                      "time_to_rest_s": r["time_to_rest"] if r["at_rest"] else None,
                      "max_deviation_mm": 1e3 * r["max_deviation"]}
    return out


def scenario_metrics(cfg, logs, demos_by_skill, hold_window: float = 3.0, field=None) -> dict:
    """The run's metrics (see the module docstring) as a JSON-ready dict, each key
    carrying its unit (:func:`with_units`: ``release_displacement_mm``, ``pull_work_J``),
    with the scenario's name, scheme, skills and arm; with the pooled ``field``, also
    ``skill_results`` (:func:`skill_results`)."""
    t = np.asarray(logs["t"]).reshape(-1)
    p, v = logs["p_WT"], logs["v_WT"]
    f = logs["f_human"]
    vd = np.linalg.norm(logs["v_WT_desired"], axis=1)
    out = {"scenario": cfg.name, "weighting": cfg.weighting,
           "skills": [sk.name for sk in cfg.skills], "duration_s": float(t[-1])}
    arm = getattr(cfg, "arm", None)
    if arm is not None:
        out["arm"] = arm.label()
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
    # The skill drawn: that of the last grasp that guides the tip to a skill.
    guided = [g for g in grasps if g.to and g.to != "away"]
    target = parse_target(guided[-1].to, list(demos_by_skill))[1] if guided else ""
    if target in demos_by_skill:
        g2 = guided[-1]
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
        out["drawn_arc_passed_remaining"] = _passed(demos, p_rel, drawn)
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
    out = with_units(out)
    if field is not None:
        out["skill_results"] = skill_results(cfg, logs, field)
    return out


#: How close the tip must come to a demonstration's point to pass it [m] (the robustness
#: campaign's path tolerance).
PASS_DISTANCE = 0.010


def _passed(demos, p_rel, drawn) -> float:
    """Mean over the demonstrations, each from its point nearest ``p_rel`` to its end, of
    the fraction of that arc up to the furthest point the drawn path passes within
    :data:`PASS_DISTANCE` (the robustness campaign's "passed")."""
    tree = cKDTree(drawn)
    passed = []
    for x in demos:
        rem = x[int(np.argmin(np.linalg.norm(x - p_rel, axis=1))):]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(rem, axis=0), axis=1))])
        if len(rem) < 2 or not s[-1] > 0:
            continue
        near = tree.query(rem)[0] <= PASS_DISTANCE
        passed.append(float(s[near].max()) / float(s[-1]) if near.any() else 0.0)
    return float(np.mean(passed)) if passed else 0.0


def ratios(summary: dict) -> dict:
    """Effort ratios between schemes (gmm against independent)."""
    ind, gmm = summary.get("independent", {}), summary.get("gmm", {})
    def ratio(key):
        a, b = gmm.get(key), ind.get(key)
        return float(a / b) if a is not None and b not in (None, 0) else None
    return {"effort_ratio_gmm_vs_independent": ratio("pull_work_J"),
            "mean_force_ratio_gmm_vs_independent": ratio("pull_force_mean_N")}


#: The unit of each metric in ``summary.json`` and in the printed table: metric
#: (as computed, SI) -> (unit suffix of its key, scale from SI). Ratios keep
#: their names; every other key gets ``_<unit>``.
UNITS = {
    "pull_force_mean": ("N", 1.0), "pull_force_peak": ("N", 1.0),
    "pull_work": ("J", 1.0), "pull_net_work": ("J", 1.0),
    "release_point": ("mm", 1e3), "release_speed_max": ("mm_per_s", 1e3),
    "release_displacement": ("mm", 1e3), "release_settle_time": ("s", 1.0),
    "release_distance_to_skills": ("mm", 1e3),
    "drawn_mean_distance": ("mm", 1e3), "demo_arc_length": ("mm", 1e3),
    "drawn_end_error": ("mm", 1e3),
    "rms_velocity_error": ("mm_per_s", 1e3), "rms_acceleration_error": ("mm_per_s2", 1e3),
    "rms_desired_speed": ("mm_per_s", 1e3),
    "peak_torque_abs": ("N_m", 1.0), "peak_tip_speed": ("mm_per_s", 1e3),
    "energy_pull": ("J", 1.0), "energy_after_release": ("J", 1.0), "energy_run": ("J", 1.0),
    "power_peak": ("W", 1.0), "tank_level_min": ("J", 1.0), "tank_margin_min": ("J", 1.0),
    "push_speed": ("mm_per_s", 1e3), "push_coast": ("mm", 1e3), "push_rest_time": ("s", 1.0),
}


def with_units(metrics: dict) -> dict:
    """``metrics`` (SI, as :func:`scenario_metrics` computes them) with each key of
    :data:`UNITS` renamed ``<key>_<unit>`` and its value scaled to that unit (None stays
    None); other keys unchanged."""
    out = {}
    for key, value in metrics.items():
        if key not in UNITS:
            out[key] = value
            continue
        unit, scale = UNITS[key]
        if value is not None:
            value = (np.asarray(value, dtype=float) * scale).tolist()
        out[f"{key}_{unit}"] = value
    return out


#: The rows of :func:`format_table`: key in ``summary.json`` | label | digits after the
#: point. ``{skill}`` is the skill drawn after the last guided release.
_ROWS_TABLE = """
pull_force_mean_N                 | first grasp: mean hand force [N]          | 1
pull_force_peak_N                 | first grasp: peak hand force [N]          | 1
pull_work_J                       | first grasp: hand work [J]                | 2
push_speed_mm_per_s               | free-space 10 N push: speed at 0.3 s [mm/s] | 0
push_coast_mm                     | free-space push: coast after it [mm]       | 1
push_rest_time_s                  | free-space push: at rest after [s]         | 2
energy_pull_J                     | injected energy: first grasp [J]           | 2
energy_after_release_J            | injected energy: 3 s after release [J]     | 2
energy_run_J                      | injected energy: whole run [J]             | 2
power_peak_W                      | peak injected power [W]                    | 1
tank_level_min_J                  | energy tank: lowest level [J]              | 2
tank_margin_min_J                 | tank invariant: least margin [J]           | 2
release_displacement_mm           | after release: displacement in 3 s [mm]    | 1
release_speed_max_mm_per_s        | after release: peak tip speed [mm/s]       | 1
release_settle_time_s             | commanded speed < 1 mm/s after [s]         | 2
drawn_mean_distance_mm            | drawn {skill}: mean distance to demos [mm] | 1
drawn_arc_ratio                   | drawn {skill}: arc length / demos'         | 2
drawn_arc_ratio_remaining         | drawn {skill}: arc / demos' after release  | 2
drawn_arc_passed_remaining        | drawn {skill}: share of the rest passed    | 2
drawn_end_error_mm                | drawn {skill}: end to demos' ends [mm]     | 1
rms_velocity_error_mm_per_s       | RMS velocity error [mm/s]                  | 1
rms_acceleration_error_mm_per_s2  | RMS acceleration error [mm/s^2]            | 0
peak_tip_speed_mm_per_s           | peak tip speed [mm/s]                      | 0
"""


def _parse_rows(table: str):
    """(key, label, format) per line of ``table``."""
    rows = []
    for line in table.strip().splitlines():
        key, label, digits = (cell.strip() for cell in line.split("|"))
        rows.append((key, label, f"{{:.{int(digits)}f}}"))
    return rows


#: (key in summary.json, label, format).
ROWS = _parse_rows(_ROWS_TABLE)


def format_table(summary: dict) -> str:
    """A plain-text table of :func:`scenario_metrics` results: one row per metric, one
    column per scheme; the skills and the drawn skill named as in the summaries."""
    schemes = [k for k in summary if not k.startswith("_")]
    first = summary[schemes[0]] if schemes else {}
    drawn = first.get("drawn_skill") or "skill"
    labels = [label.format(skill=drawn) for _, label, _ in ROWS]
    width = max(len(label) for label in labels)
    lines = []
    if first.get("skills"):
        lines.append(f"{first.get('scenario', 'scenario')}: skills {', '.join(first['skills'])}"
                     + (f" on {first['arm']}" if first.get("arm") else ""))
    lines.append(f"{'metric':{width}s} " + " ".join(f"{s:>12s}" for s in schemes))
    for (key, _, fmt), label in zip(ROWS, labels):
        cells = []
        for s in schemes:
            v = summary[s].get(key)
            # A time measured but never reached (None), against a metric not measured.
            measured = (summary[s].get("release_displacement_mm") is not None
                        if key == "release_settle_time_s" else key in summary[s])
            never = key in ("release_settle_time_s", "push_rest_time_s") and measured
            cells.append("-" if v is None and not never else "never" if v is None else
                         fmt.format(v))
        if any(c != "-" for c in cells):
            lines.append(f"{label:{width}s} " + " ".join(f"{c:>12s}" for c in cells))
    skills = list(dict.fromkeys(k for sch in schemes
                                for k in summary[sch].get("skill_results", {})))
    for skill in skills:
        for key, label, fmt in _SKILL_ROWS:
            cells = []
            for sch in schemes:
                r = summary[sch].get("skill_results", {}).get(skill)
                v = None if r is None else r[key]
                cells.append("-" if r is None else "never" if v is None else fmt.format(v))
            lines.append(f"{label.format(skill=skill):{width}s} "
                         + " ".join(f"{c:>12s}" for c in cells))
    return "\n".join(lines)


#: The rows of each skill run in :func:`format_table` (key of ``skill_results``, label,
#: format).
_SKILL_ROWS = (
    ("end_distance_mm", "{skill}: end to the skill's end [mm]", "{:.1f}"),
    ("arc_passed_percent", "{skill}: arc passed [%]", "{:.0f}"),
    ("time_to_rest_s", "{skill}: time to rest [s]", "{:.2f}"),
    ("max_deviation_mm", "{skill}: largest deviation from demos [mm]", "{:.1f}"),
)
