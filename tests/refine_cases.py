"""Hand paths that correct a skill: a stretch of its own path pushed outward (tests, examples)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from drake_flowfield import FlowField
from drake_flowfield.learning.refine import own_path

GOLDEN = Path(__file__).parent / "golden"


def smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def bulge(field, arc=(0.62, 0.88), height=0.02, centre=None, ramp=0.4, skill=0, period=0.01,
          direction=None):
    """The skill's own path over the arc fractions ``arc``, pushed ``height`` [m] outward
    from ``centre`` in the board plane (y, z of W; away from the stretch's mean by default),
    or along ``direction`` (3,), rising and falling over ``ramp`` of the stretch each side.
    Returns (X (N, 3), t (N,))."""
    P, s = own_path(field, skill)
    S = s[-1]
    sel = (s >= arc[0] * S) & (s <= arc[1] * S)
    X = P[sel].copy()
    u = (s[sel] - arc[0] * S) / ((arc[1] - arc[0]) * S)
    c = X.mean(axis=0) if centre is None else np.asarray(centre, dtype=float)
    out = X[:, 1:] - c[1:]
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    if direction is not None:
        out[:] = np.asarray(direction, dtype=float)[1:] / np.linalg.norm(direction)
    X[:, 1:] += (height * smoothstep(u / ramp) * smoothstep((1.0 - u) / ramp))[:, None] * out
    return X, np.arange(len(X)) * period


def distances(A, B):
    """For each point of A (N, d), the distance [m] to the polyline's nearest vertex in B."""
    return np.array([np.min(np.linalg.norm(B - a, axis=1)) for a in A])


def skill(name):
    return FlowField.load(GOLDEN / f"skill_{name}_gated.json")


#: The shipped corrections on the arm: skill -> (scenario, grasp's t_start, t_end [s], the
#: untouched run's duration [s]).
ARM_CASES = {"B": ("refine_B.yaml", 4.0, 6.0, 8.0), "A": ("refine_A.yaml", 0.44, 1.68, 9.0)}


def refine_scenario(refine=True, duration=None, grasps=True, skill_file=None, name="B"):
    """examples/refine_<name>.yaml (:data:`ARM_CASES`) on the golden skill (or
    ``skill_file``): B's lower bowl guided 2 cm outward from 4 to 6 s, or A's left leg 2 cm
    across from 0.44 to 1.68 s (``refine`` as given; no grasp with ``grasps=False``)."""
    from drake_flowfield.experiments.config import SkillConfig, load_scenario

    scenario, _, _, default_duration = ARM_CASES[name]
    cfg = load_scenario(Path(__file__).parents[1] / "examples" / scenario)
    cfg.skills = [SkillConfig(name, str(skill_file or GOLDEN / f"skill_{name}_gated.json"))]
    cfg.duration = default_duration if duration is None else duration
    cfg.grasps = cfg.grasps if grasps else []
    for g in cfg.grasps:
        g.refine = refine
    return cfg.validate(f"refine_{name}")


def run(cfg, tmp_path):
    """run_scenario of ``cfg`` (file skills only): (logs, skills)."""
    from drake_flowfield.experiments._jobs import Progress
    from drake_flowfield.experiments.runs import run_scenario
    from drake_flowfield.experiments.teaching import teach_and_learn

    demos, per_scheme = teach_and_learn(cfg, tmp_path, Progress(io.StringIO()), jobs=1)
    logs, _, _ = run_scenario(cfg, per_scheme[cfg.weighting], demos)
    return logs, per_scheme[cfg.weighting]


def arm_runs(name, tmp_path):
    """The four runs of a shipped correction (:data:`ARM_CASES`) on the arm: the correction
    (``refined``), the same grasp with ``refine: false`` (``pulled``), the skill untouched
    before (``before``) and, refined, after (``after``); with the refined skill
    (``skill``, saved at ``path``), the original (``original``) and the grasp's
    ``t_start``, ``t_end`` [s]."""
    from drake_flowfield.experiments.runs import refined_skills

    refined, skills = run(refine_scenario(True, name=name), tmp_path)
    pulled, _ = run(refine_scenario(False, name=name), tmp_path)
    new = refined_skills(refine_scenario(True, name=name), skills, refined)[name]
    path = new.save(tmp_path / f"{name}_refined.json")
    before, _ = run(refine_scenario(grasps=False, name=name), tmp_path)
    after, _ = run(refine_scenario(grasps=False, skill_file=path, name=name), tmp_path)
    _, t_start, t_end, _ = ARM_CASES[name]
    return dict(name=name, refined=refined, pulled=pulled, before=before, after=after,
                skill=new, original=skills[name], path=path, t_start=t_start, t_end=t_end)
