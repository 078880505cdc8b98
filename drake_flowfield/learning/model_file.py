"""The FlowField file format: versioned JSON, validated on reading, never unpickled.

A model file is a JSON object::

    {"format": "drake_flowfield.FlowField", "version": 2,
     "params": {...the constructor's keyword arguments...},
     "fitted": {"means": (K, d), "covariances": (K, d, d), "A": (K, d, d),
                "b": (K, d), "component_c": (K,), "component_skill": (K,),
                "skill_names": [n_skills strings],
                "weighting": the scheme the local systems were fitted under,
                "gate_radii": [inner, outer], the gate radii they were fitted under,
                "start_points": (n_skills, d), "end_points": (n_skills, d),
                "bic": float or null, "bic_scores": {"K": float, ...},
                "attractors": (K, d), "lookahead": float or null,
                "min_width": float or null,
                "reference_paths": (n_skills, 100, d), "durations": (n_skills,),
                "demonstration_paths": [(n_demonstrations, 100, d) per skill]}}

Arrays are nested lists. A start or end point that is not known is written
as ``null`` (a row of NaN in memory), as is a ``bic`` that is NaN. Floats are
written with Python's shortest round-trip repr, so loading gives bit-identical
arrays. Nothing in a file is ever executed or unpickled.

``gate_radii`` is optional too: a file without it (written before it was
stored) takes the radii of its ``params``. ``attractors`` (rows of null for
``"free"`` local systems), ``lookahead``,
``min_width``, ``reference_paths`` (null for a skill whose path is not
known), ``durations`` (null likewise) and ``demonstration_paths`` (an empty
list for a skill whose demonstrations are not known) are optional (absent:
not known).

Version 1 files (without ``weighting``, ``start_points``, ``end_points``,
``bic`` and ``bic_scores``) still load: the systems are taken as fitted under
the file's ``params.weighting``, the start and end points are unknown (NaN
rows), ``bic_`` is NaN and ``bic_scores_`` empty.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from drake_flowfield._files import atomic_write_text
from drake_flowfield._validate import InputError, ordered_pair
from drake_flowfield.learning.fitting import REFERENCE_POINTS
from drake_flowfield.learning.weighting import WEIGHTINGS

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "from_dict", "load", "save", "to_dict"]

#: The ``format`` field of a model file.
FORMAT_NAME = "drake_flowfield.FlowField"
#: The version this package writes (and the newest it reads).
FORMAT_VERSION = 2


def _rows(points) -> list:
    """(n, d) array as a list of rows, a row with a NaN as None."""
    return [None if np.any(np.isnan(p)) else p.tolist() for p in np.asarray(points)]


def _finite_or_none(value):
    return None if math.isnan(value) else float(value)


def to_dict(field) -> dict:
    """The fitted FlowField ``field`` as plain JSON-compatible data."""
    field._check_fitted()
    params = field.get_params()
    params["c_bounds"] = [float(v) for v in field.c_bounds]
    params["gate_radii"] = [float(v) for v in field.gate_radii]
    if isinstance(params["random_state"], np.integer):
        params["random_state"] = int(params["random_state"])
    out = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "params": params,
        "fitted": {
            "means": field.means_.tolist(),
            "covariances": field.covariances_.tolist(),
            "A": field.A_.tolist(),
            "b": field.b_.tolist(),
            "component_c": field.component_c_.tolist(),
            "component_skill": field.component_skill_.tolist(),
            "skill_names": list(field.skill_names_),
            "weighting": field.weighting_,
            "gate_radii": [float(v) for v in field.gate_radii_],
            "start_points": _rows(field.start_points_),
            "end_points": _rows(field.end_points_),
            "bic": _finite_or_none(field.bic_),
            "bic_scores": {str(k): float(v) for k, v in field.bic_scores_.items()},
            "attractors": _rows(field.attractors_),
            "lookahead": _finite_or_none(field.lookahead_),
            "min_width": _finite_or_none(field.min_width_),
            "reference_paths": [None if np.any(np.isnan(path)) else path.tolist()
                                for path in field.reference_paths_],
            "durations": [_finite_or_none(v) for v in field.durations_],
            "demonstration_paths": [p.tolist() for p in field.demonstration_paths_],
        },
    }
    corrections = getattr(field, "corrections_", None)
    if corrections:        # (a refined skill: what each correction did, in time order)
        out["fitted"]["corrections"] = [_plain(dict(c), f"corrections[{i}]")
                                        for i, c in enumerate(corrections)]
    return out


def _plain(value, what):
    """``value`` as JSON data (str, finite numbers, lists and str-keyed objects of them)."""
    if isinstance(value, (str, bool)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise InputError(f"{what}: not a finite number ({value})")
        return float(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v, what) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, f"{what}.{k}") for k, v in value.items()}
    raise InputError(f"{what}: {type(value).__name__} is not JSON data")


def save(field, path) -> Path:
    """Write ``field`` to ``path`` as JSON (a temporary file, then renamed); return the path."""
    data = to_dict(field)
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"path: the folder {str(path.parent)!r} does not exist")
    return atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False))


def load(cls, path):
    """Read a model of class ``cls`` from the file ``path`` (see :func:`from_dict`).

    Raises
    ------
    InputError
        If the file is not a model file (binary, corrupt, truncated, another
        format), is of a newer version, or holds inconsistent or non-finite arrays.
    FileNotFoundError
        If there is no file at ``path``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"path: no model file at {str(path)!r}")
    raw = path.read_bytes()
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a FlowField model file (binary content, not JSON text; "
                         "pickles and other binary formats are never loaded)") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: not a valid FlowField model file (corrupt or truncated JSON: "
                         f"{err.msg} at line {err.lineno})") from None
    return from_dict(cls, data, source=str(path))


def _version(data, source) -> int:
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise InputError(f"{source}: not a FlowField model (missing format {FORMAT_NAME!r})")
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise InputError(f"{source}: the format version is missing or not an integer")
    if version > FORMAT_VERSION:
        raise InputError(f"{source}: format version {version} is newer than this "
                         f"drake_flowfield reads (<= {FORMAT_VERSION}); upgrade drake_flowfield")
    if version < 1:
        raise InputError(f"{source}: invalid format version {version}")
    return version


def _model(cls, params, source):
    """An unfitted ``cls(**params)``, its parameters checked."""
    unknown = set(params) - set(cls().get_params())
    if unknown:
        raise InputError(f"{source}: unknown parameters {sorted(unknown)}")
    try:
        model = cls(**params)
        model._check_params()
    except (TypeError, ValueError) as err:
        raise InputError(f"{source}: invalid parameters ({err})") from None
    return model


class _Fitted:
    """Reads the arrays of a file's ``fitted`` object, naming what is wrong."""

    def __init__(self, fitted, source):
        self.fitted, self.source = fitted, source

    def fail(self, what):
        raise InputError(f"{self.source}: fitted.{what}")

    def array(self, key, shape=None, ndim=None, dtype=float):
        if key not in self.fitted:
            self.fail(f"{key} is missing")
        try:
            a = np.array(self.fitted[key], dtype=dtype)
        except (TypeError, ValueError):
            self.fail(f"{key} is not a numeric array")
        ndim = len(shape) if shape is not None else ndim
        if a.ndim != ndim:
            self.fail(f"{key} must have {ndim} dimensions, got {a.ndim}")
        if shape is not None and a.shape != shape:
            self.fail(f"{key} has shape {a.shape}, expected {shape}")
        if dtype is float and not np.all(np.isfinite(a)):
            self.fail(f"{key} contains NaN or inf")
        return a

    def points(self, key, n, d, per="skill"):
        """(n, d) rows, each a list of d finite numbers or null (NaN)."""
        rows = self.fitted.get(key)
        if not isinstance(rows, list) or len(rows) != n:
            self.fail(f"{key} must be a list of {n} points (one per {per})")
        out = np.full((n, d), np.nan)
        for i, row in enumerate(rows):
            if row is not None:
                out[i] = _Fitted({key: row}, self.source).array(key, (d,))
        return out

    def paths(self, key, n, d):
        """(n, P, d): one path per skill, each a (P, d) list of finite numbers or null (NaN)."""
        rows = self.fitted.get(key)
        if not isinstance(rows, list) or len(rows) != n:
            self.fail(f"{key} must be a list of {n} paths (one per skill)")
        out = np.full((n, REFERENCE_POINTS, d), np.nan)
        for i, path in enumerate(rows):
            if path is not None:
                out[i] = _Fitted({key: path}, self.source).array(key, (REFERENCE_POINTS, d))
        return out

    def demonstration_paths(self, n, d):
        """n lists of (REFERENCE_POINTS, d) paths of finite numbers (``demonstration_paths``)."""
        key = "demonstration_paths"
        skills = self.fitted.get(key)
        if not isinstance(skills, list) or len(skills) != n:
            self.fail(f"{key} must be a list of {n} lists of paths (one per skill)")
        out = []
        for paths in skills:
            if not isinstance(paths, list):
                self.fail(f"{key} must hold one list of paths per skill")
            arr = _Fitted({key: paths}, self.source).array(key, ndim=3) if paths else \
                np.zeros((0, REFERENCE_POINTS, d))
            if arr.shape[1:] != (REFERENCE_POINTS, d):
                self.fail(f"{key}: each path must have shape ({REFERENCE_POINTS}, {d})")
            out.append(arr)
        return out

    def numbers(self, key, n):
        """(n,): one finite number >= 0 or null (NaN) per skill."""
        values = self.fitted.get(key)
        if not isinstance(values, list) or len(values) != n:
            self.fail(f"{key} must be a list of {n} numbers (one per skill)")
        return np.array([_Fitted({key: v}, self.source).number(key) for v in values])

    def number(self, key):
        """An optional finite number >= 0 (absent or null: NaN)."""
        value = self.fitted.get(key)
        if value is None:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not math.isfinite(value) or value < 0:
            self.fail(f"{key} must be a finite number >= 0 or null")
        return float(value)

    def gate_radii(self):
        """The fitted gate radii (inner, outer), 0 < inner < outer."""
        try:
            return ordered_pair(self.fitted["gate_radii"], "gate_radii", ("inner", "outer"))
        except InputError as err:
            self.fail(str(err))

    def bic(self):
        bic = self.fitted.get("bic")
        scores = self.fitted.get("bic_scores")
        if not (bic is None or (isinstance(bic, (int, float)) and not isinstance(bic, bool))):
            self.fail("bic must be a number or null")
        if not isinstance(scores, dict):
            self.fail("bic_scores must be an object")
        try:
            scores = {int(k): float(v) for k, v in scores.items()}
        except (TypeError, ValueError):
            self.fail("bic_scores must map numbers of components to numbers")
        return (math.nan if bic is None else float(bic)), scores


def from_dict(cls, data, *, source="data"):
    """A fitted ``cls`` from :func:`to_dict`'s output (version 1 or 2), validating everything."""
    version = _version(data, source)
    params, fitted = data.get("params"), data.get("fitted")
    if not isinstance(params, dict) or not isinstance(fitted, dict):
        raise InputError(f"{source}: 'params' and 'fitted' must be objects")
    model = _model(cls, params, source)
    read = _Fitted(fitted, source)
    means = read.array("means", ndim=2)
    K, d = means.shape
    if K < 1 or d < 1:
        read.fail("means is empty")
    values = {key: read.array(key, shape) for key, shape in (
        ("covariances", (K, d, d)), ("A", (K, d, d)), ("b", (K, d)), ("component_c", (K,)))}
    skill = read.array("component_skill", (K,), dtype=int)
    names = fitted.get("skill_names")
    if not isinstance(names, list) or not all(isinstance(s, str) for s in names):
        read.fail("skill_names must be a list of strings")
    if np.any(values["component_c"] <= 0):
        read.fail("component_c must be > 0")
    if np.any(skill < 0) or np.any(skill >= len(names)):
        read.fail("component_skill indexes outside skill_names")
    extra = {}
    if version >= 2:
        if fitted.get("weighting") not in WEIGHTINGS:
            read.fail(f"weighting must be one of {', '.join(WEIGHTINGS)}")
        if fitted["weighting"] != model.weighting:
            read.fail(f"weighting: the local systems were fitted under {fitted['weighting']!r} "
                      f"weights, not under params.weighting {model.weighting!r}")
        extra = dict(weighting=fitted["weighting"],
                     start_points=read.points("start_points", len(names), d),
                     end_points=read.points("end_points", len(names), d))
        extra["bic"], extra["bic_scores"] = read.bic()
        if "gate_radii" in fitted:
            extra["gate_radii"] = read.gate_radii()
            params_radii = tuple(float(v) for v in model.gate_radii)
            if fitted["weighting"] == "gated" and extra["gate_radii"] != params_radii:
                read.fail(f"gate_radii: the gated local systems were fitted under gate radii "
                          f"{extra['gate_radii']}, not under params.gate_radii {params_radii}")
        if "attractors" in fitted:
            extra["attractors"] = read.points("attractors", K, d, per="component")
        for key in ("lookahead", "min_width"):
            extra[key] = read.number(key)
        if "reference_paths" in fitted:
            extra["reference_paths"] = read.paths("reference_paths", len(names), d)
        if "durations" in fitted:
            extra["durations"] = read.numbers("durations", len(names))
        if "demonstration_paths" in fitted:
            extra["demonstration_paths"] = read.demonstration_paths(len(names), d)
    model._set_fitted(means=means, component_skill=skill, skill_names=names, **values, **extra)
    if "corrections" in fitted:
        corrections = fitted["corrections"]
        if not isinstance(corrections, list) or not all(isinstance(c, dict) for c in corrections):
            read.fail("corrections must be a list of objects (one per correction)")
        model.corrections_ = [_plain(c, f"{source}: fitted.corrections[{i}]")
                              for i, c in enumerate(corrections)]
    return model
