"""Pooling separately learned skills into one flow field (docs/method.md, section 3).

The union's weights per scheme:

- ``independent``: each component keeps its own ``c S_k``, so each weight is
  exactly the weight it had in its own skill; the union's region is the
  union of the skills' regions.
- ``gmm``: the likelihoods are renormalised over all K components, so the
  skills compete and one of them is active everywhere.
- ``gated``: the gmm weights of the union times the gate over all
  components: 1 near any skill, 0 beyond ``gate_radii[1]`` of all.

The local systems of a skill were fitted under its own scheme's weights, so
skills pool only under the scheme they were fitted under: another scheme needs
a refit. numpy only.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._validate import InputError

__all__ = ["union"]


def _common(fields, attribute, what):
    values = {getattr(f, attribute) for f in fields}
    if len(values) != 1:
        raise InputError(f"fields: {what} differ ({sorted(values)})")
    return values.pop()


def _skill_names(fields, names):
    """The union's skill names and, per field, its components' skill indices."""
    if names is None:
        names = [f"skill{i}" for i in range(len(fields))]
    names = [str(n) for n in names]
    if len(names) != len(fields):
        raise InputError(f"names: {len(names)} names for {len(fields)} fields")
    skill_names, skill_index = [], []
    for f, base in zip(fields, names):
        own = f.skill_names_ if len(fields) == 1 else [base] if len(f.skill_names_) == 1 else \
            [f"{base}.{s}" for s in f.skill_names_]
        skill_index.append(np.asarray(f.component_skill_) + len(skill_names))
        skill_names += own
    return skill_names, np.concatenate(skill_index)


def union(cls, fields, *, names=None, weighting=None):
    """Pool the components of fitted fields of class ``cls`` into one field.

    Parameters
    ----------
    cls : type
        The FlowField class.
    fields : sequence of FlowField
        Fitted fields of the same dimension and gate radii, fitted under the
        same weighting scheme.
    names : sequence of str, optional
        One name per field (default ``skill0``, ``skill1``, ...); a field
        that is itself a union of several skills names them ``name.skill``.
    weighting : str, optional
        The union's scheme: the one the fields were fitted under (the
        default); any other is refused, since the local systems would have to
        be refitted under its weights.

    Returns
    -------
    FlowField
        With the fields' components, local systems, scale factors, and start
        and end points (one row per skill), in order.

    Raises
    ------
    InputError
        No fields, a field that is not a fitted FlowField, or fields that
        differ in dimension, gate radii or fitted scheme, or a ``weighting``
        other than the fitted one.
    """
    fields = list(fields)
    if not fields:
        raise InputError("fields: need at least one fitted FlowField")
    for i, f in enumerate(fields):
        if not isinstance(f, cls):
            raise InputError(f"fields[{i}]: expected a FlowField, got {type(f).__name__}")
        f._check_fitted()
    _common(fields, "dim_", "dimensions")
    schemes = {f.weighting_ for f in fields}
    if len(schemes) != 1:
        raise InputError(f"fields: fitted under different weighting schemes ({sorted(schemes)}); "
                         "refit them under one scheme to pool them")
    fitted = schemes.pop()
    if weighting is not None and weighting != fitted:
        raise InputError(f"weighting: the fields' local systems were fitted under {fitted!r} "
                         f"weights; refit the fields with weighting={weighting!r} to pool them "
                         "under that scheme")
    radii = {tuple(map(float, f.gate_radii)) for f in fields}
    if len(radii) != 1:
        raise InputError(f"fields: gate_radii differ ({sorted(radii)})")
    skill_names, component_skill = _skill_names(fields, names)
    params = fields[0].get_params()
    params.update(weighting=fitted, n_components=int(sum(f.n_components_ for f in fields)))
    out = cls(**params)

    def stacked(attribute):
        return np.concatenate([getattr(f, attribute) for f in fields])

    out._set_fitted(means=stacked("means_"), covariances=stacked("covariances_"),
                    A=stacked("A_"), b=stacked("b_"), component_c=stacked("component_c_"),
                    component_skill=component_skill, skill_names=skill_names,
                    start_points=stacked("start_points_"), end_points=stacked("end_points_"),
                    weighting=fitted, attractors=stacked("attractors_"),
                    reference_paths=stacked("reference_paths_"), durations=stacked("durations_"),
                    demonstration_paths=[p for f in fields for p in f.demonstration_paths_])
    return out
