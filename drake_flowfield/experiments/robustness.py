"""The robustness campaign: do learned skills finish on the arm, from anywhere in their region?

For each skill of the given skill files (pooled per weighting scheme, as the
arm runs them together) the campaign draws cases with one seed, runs each on
the WAM in Drake and checks what the person expects of a skill that finishes:

``start``
    Untouched from its demonstrations' mean start: it ends within
    :data:`END_TOLERANCE` of their mean end, passes at least
    :data:`ARC_FRACTION` of the reference path (the demonstrations' mean path),
    stays within :data:`PATH_TOLERANCE` of the demonstrations (the distance to
    the nearest of them; mean within :data:`MEAN_PATH_TOLERANCE`), comes to rest (:data:`REST_SPEED`) within
    1.5 times the demonstrations' duration and stays at rest.
``release``
    Released at rest at a random point: on the reference path at 5-95 % of
    its arc, up to 15 mm off it across the path in the skill's plane (the
    plane of its two principal directions) and up to 10 mm off that plane
    (not into the board). It must pass :data:`ARC_FRACTION` of the arc that
    remains from there, end within :data:`END_TOLERANCE` of the end and, from
    1 s after the release, stay within :data:`PATH_TOLERANCE` of the
    demonstrations.
``resume``
    Pause and resume: the skill runs from its start, a hand (500 N/m, 30 N s/m)
    grasps the tip, pulls it 25 cm away from every skill in 2 s and releases
    it; it must stay still (less than :data:`HOLD_DISPLACEMENT` in 3 s); the
    hand then guides it back to a random point of the path (20-80 % of its
    arc) and releases it there: the skill must finish from there.
``switch``
    Switch: the tip is guided along the board from one skill, while it runs,
    to the start of another and released: the other must finish.
``push``
    A 10 N push for 0.2 s at a random moment, away from the skill's plane,
    along it or into it (towards the board): the skill must finish and, 1 s
    after the push, the tip be within :data:`RECOVERY_TOLERANCE` of the path
    the skill draws undisturbed (the same run without the push).
``stop``
    A 30 N push for 0.3 s away from the plane carries the tip out of the
    region: the arm must stop there and stay still, like after a pull (less
    than :data:`HOLD_DISPLACEMENT` in :data:`HOLD_TIME`, from 2 s after the push).

Every case runs the field under the package's speed bound (a
:class:`~drake_flowfield.learning.safety.BoundedField`, ``max_speed``
0.25 m/s and 2 m/s^2 by default, as scenarios run it; ``max_speed=0``: the
field unbounded, as the paper ran it).

A case is a plain, picklable :class:`Case`; :func:`run_case` builds its own
diagram (Drake diagrams do not pickle), so the cases run in worker
processes (:func:`run_campaign`, local processes or a Dask cluster) with the
same results either way: every random number is drawn beforehand, from the
seed, by :func:`make_cases`.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import math
import pickle

import numpy as np
from scipy.spatial import cKDTree

from drake_flowfield._validate import InputError, nonnegative_finite
from drake_flowfield.experiments.teaching import LOG_PERIOD  # the log period of a run [s]
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.safety import DEFAULT_MAX_SPEED, BoundedField

__all__ = ["ARC_FRACTION", "END_TOLERANCE", "KINDS", "PATH_TOLERANCE", "Case", "CaseResult",
           "check_skills", "make_cases", "release_phase", "run_case", "run_undisturbed",
           "skill_progress", "undisturbed_key"]

#: The kinds of case, in the order of the campaign's table.
KINDS = ("start", "release", "resume", "switch", "push", "stop")
#: A skill has finished when the tip ends this close to its end [m]...
END_TOLERANCE = 0.010
#: ...after passing this fraction of the (remaining) reference arc...
ARC_FRACTION = 0.95
#: ...within this distance of the demonstrations [m] (from 1 s after a release).
PATH_TOLERANCE = 0.010
#: The mean distance to the demonstrations allowed from the start [m].
MEAN_PATH_TOLERANCE = 0.003
#: At rest: the tip slower than this [m/s].
REST_SPEED = 0.001
#: Released outside every region, the tip moves less than this in 3 s [m].
HOLD_DISPLACEMENT = 0.0005
#: ...over this time [s].
HOLD_TIME = 3.0
#: 1 s after a push, the tip is this close to the path [m].
RECOVERY_TOLERANCE = 0.003
#: Outside every region: the weights sum to less than this.
ACTIVE_WEIGHT = 1e-3
#: The hand of the pulls and guides (stiffness [N/m], damping [N s/m]), as in the demo.
HAND = (500.0, 30.0)
#: How far the pulls take the tip from every skill [m].
AWAY_DISTANCE = 0.25


@dc.dataclass(frozen=True)
class Case:
    """One run of the campaign (all of it drawn beforehand; picklable).

    Attributes
    ----------
    index : int
    kind : str
        One of :data:`KINDS`.
    weighting : str
        The scheme of the pooled skills.
    skill : str
        The skill that must finish (``stop``: the skill that runs).
    p0 : tuple of float
        Initial tip position (3,) [m]; the arm starts at rest there.
    duration : float
        [s].
    grasps : tuple
        ``(t_start, t_end, waypoints)`` of each grasp of the hand, the
        waypoints a tuple of (3,) positions [m] (the hand closes on the tip
        where it is at ``t_start``).
    pushes : tuple
        ``(t_start, t_end, force)`` of each push on the tip, force (3,) [N].
    t_release : float
        From when the skill's completion is measured [s].
    phase : float
        The fraction of the reference arc already done at ``t_release``.
    hold : tuple
        ``(t0, t1)``: the tip must stay still in between (``()``: no check).
    t_recover : float
        When the tip must be back near the path (pushes; NaN: no check).
    expect : str
        ``"finish"`` or ``"stop"``.
    label : str
        What was drawn (for the table), e.g. the push direction.
    max_speed : float
        The bound on the commanded tip speed [m/s] (with the default bound on the
        acceleration); 0: the field unbounded.
    """

    index: int
    kind: str
    weighting: str
    skill: str
    p0: tuple
    duration: float
    grasps: tuple = ()
    pushes: tuple = ()
    t_release: float = 0.0
    phase: float = 0.0
    hold: tuple = ()
    t_recover: float = math.nan
    expect: str = "finish"
    label: str = ""
    max_speed: float = DEFAULT_MAX_SPEED


@dc.dataclass(frozen=True)
class CaseResult:
    """What a run measured (lengths [m], times [s]); ``ok`` whether it met its criteria."""

    index: int
    kind: str
    weighting: str
    skill: str
    label: str
    ok: bool
    end_error: float
    arc_passed: float
    coverage: float
    max_deviation: float
    mean_deviation: float
    time_to_rest: float
    hold_displacement: float
    recovery_distance: float
    path: np.ndarray = dc.field(repr=False, compare=False)


# ------------------------------------------------------------------ skills
def check_skills(fields: dict) -> None:
    """Refuse, naming the file, skills that lack what the campaign needs.

    Parameters
    ----------
    fields : dict of str -> FlowField
        The skill files read (path -> field).
    """
    for path, field in fields.items():
        if field.dim_ != 3:
            raise InputError(f"{path}: the campaign runs skills in 3-D tip positions, "
                             f"this one has d = {field.dim_}")
        for i, name in enumerate(field.skill_names_):
            for what, value in (("start point", field.start_points_[i]),
                                ("end point", field.end_points_[i]),
                                ("reference path", field.reference_paths_[i]),
                                ("demonstration duration", field.durations_[i]),
                                ("demonstrations", field.demonstration_paths_[i])):
                if not (np.size(value) and np.all(np.isfinite(value))):
                    raise InputError(
                        f"{path}: skill {name!r} has no {what} (a file from an older "
                        "version, or fitted without groups): learn it again with "
                        "drake-flowfield learn")


def pool_by_scheme(fields: dict) -> dict:
    """The skills of ``fields`` (path -> FlowField) pooled per fitted weighting scheme.

    Returns
    -------
    dict of str -> FlowField
        One union per scheme, its skills named as in their files (a file's
        stem for a one-skill file fitted under a default name).
    """
    groups = {}
    for path, field in fields.items():
        groups.setdefault(field.weighting_, []).append((path, field))
    pooled = {}
    for weighting, items in groups.items():
        names = []
        for path, field in items:
            stem = str(path).rsplit("/", 1)[-1].rsplit(".", 1)[0]
            names.append(field.skill_names_[0] if len(field.skill_names_) == 1 and
                         field.skill_names_[0] != "skill" else stem)
        union = FlowField.union([f for _, f in items], names=names) if len(items) > 1 else \
            items[0][1]
        if len(set(union.skill_names_)) != len(union.skill_names_):
            raise InputError(f"skills: two {weighting} skills have the same name "
                             f"({', '.join(union.skill_names_)})")
        pooled[weighting] = union
    return pooled


# ----------------------------------------------------------------- geometry
def _dense(path, n=1000):
    """The polyline ``path`` (P, d) resampled at ``n`` points evenly along its arc."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])])


def _arc(path):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def _point_at(path, phase):
    """The point at ``phase`` (fraction of the arc) of ``path`` and its unit tangent."""
    s = _arc(path)
    u = phase * s[-1]
    p = np.array([np.interp(u, s, path[:, j]) for j in range(path.shape[1])])
    h = 0.01 * s[-1]
    a = np.array([np.interp(max(u - h, 0.0), s, path[:, j]) for j in range(path.shape[1])])
    b = np.array([np.interp(min(u + h, s[-1]), s, path[:, j]) for j in range(path.shape[1])])
    t = b - a
    return p, t / max(float(np.linalg.norm(t)), 1e-300)


def _plane_normal(path):
    """Unit normal of the skill's plane: the least principal direction of its path,
    pointing towards the arm (negative world x, away from the board)."""
    _, _, Vt = np.linalg.svd(path - path.mean(axis=0))
    n = Vt[-1]
    return -n if n[0] > 0 else n


def _distances(points, dense):
    """Distance (N,) of each point (N, d) to the nearest point of ``dense`` (M, d), M >= 1.

    An exact nearest-neighbour query (scipy's k-d tree): the same distances
    as the brute-force ``min |p - q|`` over ``dense``, in a few percent of its
    time (``tests/test_robustness.py`` compares the two).
    """
    points, dense = np.asarray(points, dtype=float), np.asarray(dense, dtype=float)
    if len(dense) == 0:
        raise ValueError("_distances: no points to measure to")
    if len(points) == 0:
        return np.empty(0)
    return cKDTree(dense).query(points)[0]


def _away_point(paths, distance):
    """A point ``distance`` [m] from every reference path, up and back towards the arm."""
    allp = np.vstack(paths)
    u = np.array([-1.0, 0.0, 1.2]) / math.hypot(1.0, 1.2)
    for s in np.arange(0.0, 2.0, 0.005):
        p = allp.mean(axis=0) + s * u
        if np.linalg.norm(allp - p, axis=1).min() >= distance:
            return p
    raise InputError(f"skills: no point {distance} m from every skill for the pulls")


def _clear_of_board(p):
    """``p`` moved out of the board if it lies behind its writing surface."""
    from drake_flowfield.robot.arm import WAM_BOARD

    q = np.array(p, dtype=float)
    q[0] = min(q[0], WAM_BOARD.surface_x - 1e-3)
    return q


# -------------------------------------------------------------------- cases
def make_cases(pooled: dict, n: int, seed: int = 0, kinds=KINDS,
               max_speed: float = DEFAULT_MAX_SPEED) -> list:
    """The campaign's cases, every random number drawn here from ``seed``.

    Parameters
    ----------
    pooled : dict of str -> FlowField
        Skills pooled per scheme (:func:`pool_by_scheme`).
    n : int
        Release points per skill and scheme; the other kinds get
        ``max(1, n // 5)`` each (``start`` one).
    seed : int
    kinds : sequence of str
        A subset of :data:`KINDS`.
    max_speed : float, default=:data:`~drake_flowfield.learning.safety.DEFAULT_MAX_SPEED`
        [m/s] (>= 0; 0: unbounded), :attr:`Case.max_speed` of every case.

    Returns
    -------
    list of Case
    """
    max_speed = nonnegative_finite(max_speed, "max_speed")
    rng = np.random.default_rng(seed)
    cases = []
    n_other = max(1, n // 5)

    def add(**kw):
        cases.append(Case(index=len(cases), max_speed=max_speed, **kw))

    for weighting in sorted(pooled):
        field = pooled[weighting]
        names = list(field.skill_names_)
        paths = [field.reference_paths_[i] for i in range(len(names))]
        away = _away_point(paths, AWAY_DISTANCE)
        for i, name in enumerate(names):
            path, D = paths[i], float(field.durations_[i])
            start, normal = field.start_points_[i], _plane_normal(path)
            common = dict(weighting=weighting, skill=name)
            if "start" in kinds:
                add(kind="start", p0=tuple(start), duration=1.5 * D + 2.0, **common)
            for _ in range(n if "release" in kinds else 0):
                phase = rng.uniform(0.05, 0.95)
                p, t = _point_at(path, phase)
                across = np.cross(normal, t)
                across /= max(float(np.linalg.norm(across)), 1e-300)
                p0 = _clear_of_board(p + rng.uniform(-0.015, 0.015) * across
                                     + rng.uniform(-0.010, 0.010) * normal)
                add(kind="release", p0=tuple(p0), duration=1.5 * (1.0 - phase) * D + 3.0,
                    phase=phase, **common)
            for _ in range(n_other if "resume" in kinds else 0):
                t1 = rng.uniform(0.2, 0.6) * D
                back = rng.uniform(0.2, 0.8)
                p_back, _ = _point_at(path, back)
                t_rel1, t_grasp2 = t1 + 2.5, t1 + 2.5 + 3.0
                t_rel2 = t_grasp2 + 2.5
                add(kind="resume", p0=tuple(start), duration=t_rel2 + 1.5 * (1.0 - back) * D + 3.0,
                    grasps=((t1, t_rel1, (tuple(away),)),
                            (t_grasp2, t_rel2, (tuple(p_back),))),
                    t_release=t_rel2, phase=back, hold=(t_rel1 + 0.2, t_rel1 + 3.0),
                    label=f"back at {back:.2f}", **common)
            others = [j for j in range(len(names)) if j != i]
            for _ in range(n_other if ("switch" in kinds and others) else 0):
                j = others[int(rng.integers(len(others)))]
                t1 = rng.uniform(0.2, 0.5) * float(field.durations_[j])
                # Along the board: the hand keeps the tip in the other skill's plane.
                target = field.start_points_[i]
                t_rel = t1 + 3.0
                add(kind="switch", p0=tuple(field.start_points_[j]),
                    duration=t_rel + 1.5 * D + 3.0,
                    grasps=((t1, t_rel, (tuple(target),)),),
                    t_release=t_rel, label=f"from {names[j]}", **common)
            directions = {"away": normal, "into": -normal}
            for _ in range(n_other if "push" in kinds else 0):
                t_p = rng.uniform(0.15, 0.7) * D
                which = ("away", "along", "into")[int(rng.integers(3))]
                if which == "along":
                    a = rng.normal(size=3)
                    a -= (a @ normal) * normal
                    direction = a / np.linalg.norm(a)
                else:
                    direction = directions[which]
                add(kind="push", p0=tuple(start), duration=1.5 * D + 3.0,
                    pushes=((t_p, t_p + 0.2, tuple(10.0 * direction)),),
                    t_recover=t_p + 1.2, label=which, **common)
            for _ in range(n_other if "stop" in kinds else 0):
                t_p = rng.uniform(0.15, 0.7) * D
                add(kind="stop", p0=tuple(start), duration=1.5 * D + 3.0,
                    pushes=((t_p, t_p + 0.3, tuple(30.0 * normal)),), expect="stop",
                    label="30 N away", **common)
    return cases


# ---------------------------------------------------------------------- runs
_POOLED = {}     # per worker process: weighting -> (pooled field, its model data)
# Per worker process: (the model data's digest, weighting, p0, duration, max_speed) -> the
# tip path (N, 3) [m] of the run without a hand, which every push case of a skill shares.
_UNDISTURBED = {}


def _field_for(weighting, model_data):
    """The pooled field of ``weighting``, read once per worker process from its model data."""
    held = _POOLED.get(weighting)
    if held is None or held[1] is not model_data:
        held = (FlowField.from_dict(model_data, source=f"{weighting} skills"), model_data)
        _POOLED[weighting] = held
    return held[0]


def undisturbed_key(case: Case):
    """What the run without a hand of a push case depends on besides its skills' model data
    (None for a case that is not measured against such a run: no ``t_recover``)."""
    if math.isnan(case.t_recover):
        return None
    return (case.weighting, tuple(case.p0), case.duration, case.max_speed)


def _segments(case: Case):
    """The case's hand, as the scripted hand's segments in time order."""
    from drake_flowfield.robot.systems import GraspSegment, PushSegment

    segments = []
    for t0, t1, waypoints in case.grasps:
        t_move = t0 + 0.8 * (t1 - t0)
        segments.append(GraspSegment(t0, t1, np.array(waypoints, dtype=float),
                                     times=np.linspace(t0, t_move, len(waypoints) + 1)[1:],
                                     K_h=HAND[0], D_h=HAND[1], from_tip=True))
    for t0, t1, force in case.pushes:
        segments.append(PushSegment(t0, t1, np.array(force, dtype=float)))
    segments.sort(key=lambda s: s.t_start)
    return segments


def _simulate_case(case: Case, model_data: dict, segments):
    """The case's run with the hand ``segments``: log times (N,) [s], tip path (N, 3) [m],
    the logs."""
    from drake_flowfield.robot.arm import WamPenIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    field = _field_for(case.weighting, model_data)
    commanded = BoundedField(field, max_speed=case.max_speed) if case.max_speed > 0 else field
    logs = simulate(MakeArmDiagram(commanded, q0=WamPenIK(np.array(case.p0)), segments=segments,
                                   log_period=LOG_PERIOD, max_speed=case.max_speed or 0.0),
                    case.duration)
    return np.asarray(logs["t"]).reshape(-1), np.asarray(logs["p_WT"]), logs


def run_undisturbed(case: Case, model_data: dict) -> np.ndarray:
    """The tip path (N, 3) [m] of ``case`` run without its hand: what a push is recovered
    to. The same for every case of the same :func:`undisturbed_key` (a simulation is
    deterministic), so a campaign runs it once per key; read-only."""
    path = _simulate_case(case, model_data, [])[1]
    path.setflags(write=False)
    return path


def run_case(case: Case, model_data: dict, undisturbed=None) -> CaseResult:
    """Run one case on the WAM and measure it.

    Parameters
    ----------
    case : Case
    model_data : dict
        The pooled skills of ``case.weighting``, as :meth:`FlowField.to_dict`
        gives them (plain data: it travels to worker processes and machines).
    undisturbed : ndarray, shape (N, 3), optional
        For a push case, :func:`run_undisturbed` of a case of the same
        :func:`undisturbed_key` with the same model data; default: run here,
        once per worker process and key.

    Returns
    -------
    CaseResult
    """
    field = _field_for(case.weighting, model_data)
    t, p_WT, logs = _simulate_case(case, model_data, _segments(case))
    key = undisturbed_key(case)
    if key is not None and undisturbed is None:
        key = (hashlib.sha256(pickle.dumps(model_data)).hexdigest(),) + key
        undisturbed = _UNDISTURBED.get(key)
        if undisturbed is None:
            undisturbed = run_undisturbed(case, model_data)
            if len(_UNDISTURBED) >= 8:
                _UNDISTURBED.clear()
            _UNDISTURBED[key] = undisturbed
    elif key is None:
        undisturbed = None
    return evaluate(case, field, t, p_WT, np.asarray(logs["weights"]), undisturbed)


def release_phase(field: FlowField, skill: str, p) -> float:
    """The fraction (0-1) of the skill's reference arc at its point nearest ``p`` (3,) [m]."""
    ref = _dense(field.reference_paths_[field.skill_names_.index(skill)])
    s = _arc(ref)
    k = int(np.argmin(np.linalg.norm(ref - np.asarray(p, dtype=float), axis=1)))
    return float(s[k] / s[-1]) if s[-1] > 0 else 0.0


def skill_progress(field: FlowField, skill: str, t, p_WT, t_release: float = 0.0,
                   phase: float = 0.0, settle=None) -> dict:
    """What the campaign measures of a skill on a run from ``t_release`` (one implementation:
    the campaign's cases and ``run``'s summary).

    Parameters
    ----------
    field : FlowField
        The pooled skills of the run, with their reference and demonstration paths.
    skill : str
        The skill's name in ``field.skill_names_``.
    t : ndarray, shape (N,)
        Log times [s], up to the end of what is measured.
    p_WT : ndarray, shape (N, 3)
        Tip positions [m].
    t_release : float
        When the skill was released to run [s].
    phase : float
        The fraction of the reference arc where it was released (0: its start).
    settle : ndarray of bool, shape (N,), optional
        The samples whose distance to the demonstrations counts (default: from
        ``t_release``).

    Returns
    -------
    dict
        ``end_error`` [m]: the last tip position's distance to the skill's end;
        ``arc_passed`` [-]: the share of the reference arc from ``phase`` up to
        the furthest point the tip passed within :data:`PATH_TOLERANCE` after
        ``t_release``; ``coverage`` [-]: the share of that arc whose both ends
        it passed so; ``deviations`` (M,) [m]: the settled samples' distances
        to the nearest demonstration; ``max_deviation``, ``mean_deviation``
        [m]; ``time_to_rest`` [s]: from ``t_release`` to after the last step
        at :data:`REST_SPEED` or faster (0 if none); ``at_rest``: the last
        step slower; ``speed`` (N - 1,) [m/s]: the tip's speed per step.
    """
    i = field.skill_names_.index(skill)
    ref = _dense(field.reference_paths_[i])
    demos = np.vstack([_dense(path, 400) for path in field.demonstration_paths_[i]])
    s = _arc(ref)
    after = t >= t_release - 1e-9
    p = p_WT[after]
    remaining = s >= phase * s[-1] - 1e-12
    near = _distances(ref[remaining], p) <= PATH_TOLERANCE     # reference points passed
    seg = np.diff(s[remaining])
    covered = float(np.sum(seg * (near[1:] & near[:-1])) / max(float(seg.sum()), 1e-300))
    s_rem = s[remaining]
    reached = s_rem[near].max() if near.any() else s_rem[0]
    passed = float((reached - s_rem[0]) / max(s_rem[-1] - s_rem[0], 1e-300))
    settle = after if settle is None else settle
    dev = _distances(p_WT[settle], demos) if np.any(settle) else np.zeros(1)
    speed = np.linalg.norm(np.diff(p_WT, axis=0), axis=1) / np.diff(t)
    moving = np.flatnonzero(speed >= REST_SPEED)
    t_rest = float(t[moving[-1] + 1] - t_release) if len(moving) else 0.0
    return {"end_error": float(np.linalg.norm(p_WT[-1] - field.end_points_[i])),
            "arc_passed": passed, "coverage": covered, "deviations": dev,
            "max_deviation": float(dev.max()), "mean_deviation": float(dev.mean()),
            "time_to_rest": t_rest, "at_rest": bool(speed[-1] < REST_SPEED), "speed": speed}


def evaluate(case: Case, field: FlowField, t, p_WT, weights, undisturbed=None) -> CaseResult:
    """Measure a run against its case.

    Parameters
    ----------
    case : Case
    field : FlowField
        The pooled skills the run used.
    t : ndarray, shape (N,)
        Log times [s].
    p_WT : ndarray, shape (N, 3)
        Tip positions [m].
    weights : ndarray, shape (N, K)
        The field's weights along the run.
    undisturbed : ndarray, shape (M, 3), optional
        The tip path of the same run without its pushes: the recovery of a
        push is measured against it (default: against the reference path).

    Returns
    -------
    CaseResult
        A push that leaves the tip outside every region (the weights' sum
        below :data:`ACTIVE_WEIGHT` half a second after it) must leave the arm
        still; one that leaves it inside must let the skill finish (``label``
        says which).
    """
    i = field.skill_names_.index(case.skill)
    ref = _dense(field.reference_paths_[i])
    expect, label = case.expect, case.label
    if case.pushes:
        t_after = case.pushes[-1][1] + 0.5
        inside = float(weights[min(int(np.searchsorted(t, t_after)), len(t) - 1)].sum()) > \
            ACTIVE_WEIGHT
        expect = "finish" if inside else "stop"
        label = f"{label}, {'inside' if inside else 'out of'} the region after"
    if case.kind in ("push", "stop"):
        # 1 s after a 10 N push (its recovery); 2 s after a stronger one that left the
        # tip inside the region.
        settle = t >= (case.t_recover if not math.isnan(case.t_recover)
                       else case.pushes[-1][1] + 2.0)
    else:
        settle = t >= case.t_release + (0.0 if case.kind == "start" else 1.0)
    progress = skill_progress(field, case.skill, t, p_WT, case.t_release, case.phase,
                              settle=settle)
    end_error, passed, covered = (progress[k] for k in ("end_error", "arc_passed", "coverage"))
    dev, t_rest, speed = progress["deviations"], progress["time_to_rest"], progress["speed"]
    hold = math.nan
    if case.hold:
        w = (t >= case.hold[0]) & (t <= case.hold[1])
        hold = float(np.max(np.linalg.norm(p_WT[w] - p_WT[w][0], axis=1)))
    recovery = math.nan
    if not math.isnan(case.t_recover):
        k = int(np.searchsorted(t, case.t_recover))
        recovery = float(_distances(p_WT[k:k + 1], ref if undisturbed is None else
                                    _dense(undisturbed, 4000))[0])
    if expect == "stop":
        # Like after a pull: still for 3 s, here from 2 s after the push (the tip coasts).
        t_hold = case.pushes[-1][1] + 2.0
        w = (t >= t_hold - 1e-9) & (t <= t_hold + HOLD_TIME + 1e-9)
        hold = float(np.max(np.linalg.norm(p_WT[w] - p_WT[w][0], axis=1)))
        ok = hold < HOLD_DISPLACEMENT and end_error > END_TOLERANCE
    else:
        # From the start: at rest within 1.5 times the demonstrations' duration (a push
        # may add its own second); after a release anywhere: at rest before the run ends.
        D = float(field.durations_[i])
        budget = {"start": 1.5 * D, "push": 1.5 * D + 1.0, "stop": 1.5 * D + 1.0}.get(
            case.kind, case.duration - case.t_release - 0.5)
        ok = (end_error <= END_TOLERANCE and passed >= ARC_FRACTION
              and float(dev.max()) <= PATH_TOLERANCE and t_rest <= budget
              and speed[-1] < REST_SPEED)
        if case.kind == "start":
            ok = ok and covered >= ARC_FRACTION and float(dev.mean()) <= MEAN_PATH_TOLERANCE
        if case.hold:
            ok = ok and hold < HOLD_DISPLACEMENT
        if not math.isnan(recovery):
            ok = ok and recovery <= RECOVERY_TOLERANCE
    return CaseResult(index=case.index, kind=case.kind, weighting=case.weighting,
                      skill=case.skill, label=label, ok=bool(ok), end_error=end_error,
                      arc_passed=passed, coverage=covered, max_deviation=float(dev.max()),
                      mean_deviation=float(dev.mean()), time_to_rest=t_rest,
                      hold_displacement=hold, recovery_distance=recovery, path=p_WT[::5].copy())
