"""The scenario reference: every key of a scenario YAML file, with its type, default and unit.

The types and defaults are read from the dataclasses of
:mod:`drake_flowfield.experiments.config` (the ones Drake's YAML loader fills);
only the unit and one line of meaning are written here, in :data:`KEYS`.
:func:`scenario_reference` renders the Markdown page of the docs
(``docs/guide/scenario.md`` is generated from it at build time) and raises
when a key of the dataclasses has no entry here, or an entry names no key,
so the reference cannot fall behind the code.
"""

from __future__ import annotations

import dataclasses as dc
import typing

import numpy as np

from drake_flowfield.experiments import config as C

__all__ = ["KEYS", "SECTIONS", "scenario_keys", "scenario_reference"]

#: The dataclass of each section of a scenario, by its key path ("" is the top level).
SECTIONS = {"": C.ScenarioConfig, "arm": C.ArmSpec, "skills[]": C.SkillConfig,
            "grasps[]": C.GraspConfig, "pushes[]": C.PushConfig, "gains": C.GainsConfig,
            "teaching": C.TeachingConfig}

#: Unit ("" for none) and meaning of every key, by its path.
KEYS = {
    "name": ("", "the scenario's name, in the output files' names"),
    "arm": ("", "the arm (section `arm`); all empty: the WAM"),
    "skills": ("", "the skills (section `skills[]`): built-in letters or learned files"),
    "weighting": ("", "`independent`, `gmm` or `gated`; empty: the scheme the skill files were "
                      "learned with, `independent` for the built-in letters alone"),
    "duration": ("s", "simulated time"),
    "start_skill": ("", "the skill whose start point the tip starts at"),
    "q0": ("rad", "initial posture, one angle per joint (give it here or as `arm.q0`); "
                  "empty: solved from the start point"),
    "p0": ("m", "initial tip position [x, y, z] in the world frame; empty: the start "
                "skill's start point"),
    "grasps": ("", "the hand's grasps (section `grasps[]`)"),
    "pushes": ("", "pushes on the tip (section `pushes[]`)"),
    "gains": ("", "impedance gains and the interaction's parameters (section `gains`)"),
    "teaching": ("", "kinesthetic teaching of the built-in letters (section `teaching`)"),
    "field_period": ("s", "period of the field's update"),
    "time_step": ("s", "the plant's discrete time step"),
    "torque_period": ("s", "period of the impedance controller"),
    "away_distance": ("m", "how far from every skill a grasp `to: away` takes the tip"),
    "max_speed": ("m/s", "bound on the commanded tip speed (ISO 10218-1's reduced speed by "
                         "default); 0: unbounded, as in the paper"),
    "max_acceleration": ("m/s^2", "bound on the commanded tip acceleration"),
    "away_direction": ("", "direction [x, y, z] in the world frame (normalised) in which a "
                           "grasp `to: away` takes the tip"),
    "arm.model": ("", "`wam`, `arm7`, a `package://` URL or a URDF/SDFormat file (relative to "
                      "the scenario file); empty: the WAM"),
    "arm.tip_frame": ("", "the frame T that follows the field; empty: the built-in arm's own"),
    "arm.q0": ("rad", "initial posture, one angle per joint; empty: solved from the start point"),
    "arm.board": ("", "add the WAM's writing board to the scene"),
    "skills[].name": ("", "`A` or `B` (taught in simulation), or any label with `file`"),
    "skills[].file": ("", "a learned skill file (.json, `drake-flowfield learn`), relative to "
                          "the scenario file"),
    "grasps[].t_start": ("s", "when the hand closes"),
    "grasps[].t_end": ("s", "when the hand releases"),
    "grasps[].waypoints": ("m", "hand positions (M, 3) in the world frame, evenly timed, "
                                "minimum jerk, over the first 80 % of the grasp"),
    "grasps[].to": ("", "a last target: `away`, a skill's name (its start) or `<skill>@<s>` "
                        "(the point at the fraction s of its mean path's arc)"),
    "grasps[].from_tip": ("", "the hand first closes on the tip where it is at `t_start`"),
    "grasps[].stiffness": ("N/m", "the hand's spring"),
    "grasps[].damping": ("N s/m", "the hand's damper"),
    "grasps[].max_force": ("N", "bound on the hand's force; 0: none"),
    "grasps[].interpolation": ("", "how the hand moves between waypoints: `min_jerk` (at "
                               "rest at each) or `spline` (a C2 path through all)"),
    "grasps[].refine": ("", "the grasp is a correction: the skill it guides the tip in is "
                        "refined by the tip's path at the release (docs/method.md, "
                        "section 12)"),
    "pushes[].t_start": ("s", "when the push starts"),
    "pushes[].t_end": ("s", "when it ends (the interval is [t_start, t_end))"),
    "pushes[].force": ("N", "the force [fx, fy, fz] in the world frame (or `direction` and "
                            "`magnitude`)"),
    "pushes[].direction": ("", "`away_from_board`, `into_board`, `up`, `down`, `left`, `right`"),
    "pushes[].magnitude": ("N", "the force along `direction`"),
    "pushes[].ramp": ("s", "linear rise and fall inside the interval; 0: a step"),
    "gains.K_trans": ("N/m", "translational stiffness"),
    "gains.D_trans": ("N s/m", "translational damping"),
    "gains.K_rot": ("N m/rad", "rotational stiffness about the tip frame's x, y, z"),
    "gains.D_rot": ("N m s/rad", "rotational damping about the tip frame's x, y, z"),
    "gains.null_damping": ("1/s", "null-space damping, mass-weighted"),
    "gains.from_covariances": ("", "translational gains from the active components' covariances "
                                   "(`CovarianceGains`)"),
    "gains.k_min": ("N/m", "softest component stiffness (with `from_covariances`)"),
    "gains.k_max": ("N/m", "stiffest component stiffness (with `from_covariances`)"),
    "gains.free_space_damping": ("N s/m", "translational damping where no skill is active"),
    "gains.free_space_friction": ("N", "a friction where no skill is active, a damping below "
                                       "5 mm/s"),
    "gains.energy_tank": ("", "the energy tank bounds the injected energy; false: the gate "
                              "open, the books kept"),
    "gains.tank_capacity": ("J", "the energy tank's capacity"),
    "gains.activation": ("", "how the weights schedule the gains: `smoothstep`, `linear` or "
                             "`constant` (the paper's constant gains)"),
    "gains.leash": ("m", "leash of the desired position's anchor to the tip; 0: anchored on "
                         "the tip"),
    "gains.reference_leash": ("m", "leash of the reference the field is evaluated at"),
    "gains.reference_memory": ("s", "how long the reference keeps its own way while the tip "
                                    "is held off it"),
    "gains.drag_release": ("", "along a hand's drag of the reference the damping is the "
                               "free-space damping"),
    "teaching.demonstrations": ("", "demonstrations per letter"),
    "teaching.letter_height": ("m", "height of a letter on the board"),
    "teaching.time_scale": ("", "how many times slower than the handwriting the hand moves"),
    "teaching.n_components": ("", "Gaussians per letter: an int, `bic` or `auto`"),
}


def _type_name(tp) -> str:
    if tp is np.ndarray:
        return "list of numbers"
    origin = typing.get_origin(tp)
    if origin in (list, typing.List):
        (arg,) = typing.get_args(tp)
        return f"list of {_type_name(arg)}" if not dc.is_dataclass(arg) else "list of mappings"
    if origin is typing.Union:
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if dc.is_dataclass(tp):
        return "mapping"
    return {float: "float", int: "int", str: "str", bool: "bool"}.get(tp, getattr(tp, "__name__",
                                                                                  str(tp)))


def _default(field) -> str:
    if field.default is not dc.MISSING:
        value = field.default
    elif field.default_factory is not dc.MISSING:
        value = field.default_factory()
    else:                               # pragma: no cover (every key has a default)
        return "(required)"
    if dc.is_dataclass(value):
        return "(section)"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list):
        if value and dc.is_dataclass(value[0]):
            return "[" + ", ".join("{" + ", ".join(f"{k}: {v}" for k, v in dc.asdict(x).items()
                                                   if v) + "}" for x in value) + "]"
        return "[]" if not value else "[" + ", ".join(f"{v:g}" if isinstance(v, float) else
                                                     str(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"' if value else '"" (empty)'
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def scenario_keys() -> dict:
    """Every key path of a scenario (``"gains.leash"``, ``"grasps[].to"``, ...) and its
    dataclass field."""
    keys = {}
    for section, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for field in dc.fields(cls):
            path = f"{section}.{field.name}" if section else field.name
            keys[path] = (field, hints[field.name])
    return keys


def scenario_reference() -> str:
    """The scenario reference as Markdown, one table per section.

    Raises
    ------
    KeyError
        If a key of the dataclasses has no entry in :data:`KEYS`, or an entry of
        :data:`KEYS` names no key.
    """
    keys = scenario_keys()
    missing = sorted(set(keys) - set(KEYS))
    stale = sorted(set(KEYS) - set(keys))
    if missing or stale:
        raise KeyError(f"scenario reference: keys without an entry in KEYS: {missing}; "
                       f"entries of KEYS that are no key: {stale}")
    lines = ["# Scenario reference", "",
             "<!-- Generated by drake_flowfield.experiments.scenario_reference from the "
             "dataclasses of drake_flowfield/experiments/config.py; do not edit. -->", "",
             "A scenario file (`drake-flowfield run SCENARIO.yaml`) is YAML read by Drake's "
             "typed loader (`pydrake.common.yaml.yaml_load_typed`) into "
             "`drake_flowfield.experiments.config.ScenarioConfig`. Every key is optional; an "
             "unknown key, or a value of the wrong type, is refused with a message naming it. "
             "Positions and directions are in the world frame W. Lists of sections "
             "(`skills`, `grasps`, `pushes`) are YAML sequences of mappings.", ""]
    for section, cls in SECTIONS.items():
        title = "Top level" if not section else f"`{section}`"
        doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        doc = doc.replace("``", "`")
        lines += [f"## {title}", "", doc, "", "| key | type | default | unit | meaning |",
                  "|---|---|---|---|---|"]
        for path, (field, tp) in keys.items():
            if not (path.rpartition(".")[0] == section if section else "." not in path):
                continue
            unit, meaning = KEYS[path]
            default = _default(field).replace("|", "\\|")
            lines.append(f"| `{field.name}` | {_type_name(tp)} | `{default}` | "
                         f"{unit or '-'} | {meaning} |")
        lines.append("")
    lines += ["## An example", "", "```yaml", "name: resume", "skills:", "  - {name: A}",
              "duration: 14.0", "grasps:", "  - {t_start: 3.0, t_end: 6.0, to: away}",
              "  - {t_start: 8.0, t_end: 10.0, to: A@0.5}", "pushes:",
              "  - {t_start: 11.0, t_end: 11.2, direction: away_from_board, magnitude: 10.0}",
              "gains: {leash: 0.003, tank_capacity: 2.0}", "```", ""]
    return "\n".join(lines)
