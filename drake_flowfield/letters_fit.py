"""Learn the bundled letters A and B with every weighting scheme and print the fit.

Run as ``python -m drake_flowfield.letters_fit``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from . import WEIGHTINGS, FlowField, demonstrations_to_xy, load_letter


def letter_fit_table(n_components: int = 8) -> list[dict]:
    """Fit each letter with each scheme; roll out from each demonstration's start.

    Returns
    -------
    list of dict
        One row per (letter, scheme): ``K``, ``c``, ``mean_distance`` (mean over
        demonstrations of the mean distance from a demonstration's points to
        the rollout) and ``end_error`` (distance between the end points), in
        the data's units (about cm).
    """
    rows = []
    for name in ("A", "B"):
        letter = load_letter(name)
        X, Xdot = demonstrations_to_xy(letter.demos, dt=letter.dt)
        for weighting in WEIGHTINGS:
            field = FlowField(n_components=n_components, weighting=weighting).fit(X, Xdot)
            dist, end = [], []
            for demo in letter.demos:
                path = field.rollout(demo[0], letter.dt, len(demo) - 1)
                dist.append(cdist(demo, path).min(axis=1).mean())
                end.append(np.linalg.norm(path[-1] - demo[-1]))
            rows.append(dict(letter=name, weighting=weighting, K=field.n_components_,
                             c=field.c_, mean_distance=float(np.mean(dist)),
                             end_error=float(np.mean(end))))
    return rows


def main() -> int:
    print(f"{'letter':6s} {'weighting':12s} {'K':>3s} {'c':>6s} {'mean dist':>10s} {'end error':>10s}")
    for r in letter_fit_table():
        print(f"{r['letter']:6s} {r['weighting']:12s} {r['K']:3d} {r['c']:6.3f} "
              f"{r['mean_distance']:10.3f} {r['end_error']:10.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
