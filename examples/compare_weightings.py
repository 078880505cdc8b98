"""Compare the weighting schemes on your own demonstrations (learning core only, no Drake)
=======================================================================================

For a demonstration file (``.npz`` or ``.csv``, any dimension d; see
``drake_flowfield.data.demos.load_demonstrations``), or a built-in letter
(``--letter A``), or a LASA motion (``--lasa Angle``, with the ``lasa``
extra), each scheme (``independent``, ``gmm``, ``gated``) is fitted on all
demonstrations but one and evaluated on the held-out one, in turn:

- velocity RMSE at the held-out demonstration's points (units of the data
  per second), and the direction error ``|1 - cos|``;
- a rollout from the held-out demonstration's first point (RK4, the
  demonstrations' own duration): mean distance to the demonstration and
  end-point error;
- the commanded speed far from the data: the maximum over the points of a grid
  over twice the data's extent that are more than 5 Mahalanobis units from
  every component, relative to the mean demonstration speed.

It prints a table (mean over the held-out folds) and writes
``OUT/compare.png`` (the 2-D fields with their rollouts, d = 2 only) and
``OUT/compare.json``.

Run::

    python examples/compare_weightings.py --letter B --out out_cmp
    python examples/compare_weightings.py --demos my_demos.csv --components bic --out out_cmp
"""

from __future__ import annotations

import argparse
import sys
import json
from pathlib import Path

import numpy as np

from drake_flowfield import WEIGHTINGS, FlowField, InputError, demonstrations_to_xy, load_letter
from drake_flowfield._validate import writable_folder
from drake_flowfield.bench.metrics import direction_error, far_field_speed, velocity_rmse
from drake_flowfield.data.demos import load_demonstrations


def _demos(args):
    """(demos (list of (T_i, d)), times (list of (T_i,)), label)."""
    if args.demos:
        demos, times = load_demonstrations(args.demos)
        return demos, times, str(args.demos)
    if args.lasa:
        from drake_flowfield.data.lasa import load_lasa_motion

        m = load_lasa_motion(args.lasa)
        return list(m.positions), [np.asarray(t) for t in m.times], f"LASA {args.lasa}"
    letter = load_letter(args.letter)
    times = [np.arange(len(d)) * letter.dt for d in letter.demos]
    return list(letter.demos), times, f"letter {args.letter}"


def evaluate(demos, times, n_components=8, seed=0, folds=None):
    """Leave-one-demonstration-out comparison; dict scheme -> dict of mean metrics.

    ``folds``: hold out only the first ``folds`` demonstrations (default all).
    """
    if len(demos) < 2:
        raise InputError("demos: need at least 2 demonstrations (one is held out in turn)")
    rows = {w: [] for w in WEIGHTINGS}
    for k in range(len(demos) if folds is None else min(folds, len(demos))):
        train = [d for i, d in enumerate(demos) if i != k]
        t_train = [t for i, t in enumerate(times) if i != k]
        X, Xdot = demonstrations_to_xy(train, times=t_train)
        Xk, Xdot_k = demonstrations_to_xy([demos[k]], times=[times[k]])
        mean_speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        duration = float(times[k][-1] - times[k][0])
        dt = duration / 1000.0
        for w in WEIGHTINGS:
            f = FlowField(n_components, w, random_state=seed).fit(X, Xdot)
            path = f.rollout(demos[k][0], dt, 1000)
            d_path = np.min(np.linalg.norm(demos[k][:, None, :] - path[None, :, :], axis=2),
                            axis=1)
            far = far_field_speed(f, X, n_per_axis=41 if X.shape[1] <= 2 else 15)
            rows[w].append({
                "velocity_rmse": velocity_rmse(f.velocity(Xk), Xdot_k),
                "direction_error": direction_error(f.velocity(Xk), Xdot_k),
                "rollout_mean_distance": float(d_path.mean()),
                "end_point_error": float(np.linalg.norm(path[-1] - demos[k][-1])),
                "far_max_speed_rel": (far["max"] / mean_speed) if far["n_far"] else float("nan"),
                "K": int(f.n_components_),
            })
    return {w: {key: float(np.nanmean([r[key] for r in rs])) for key in rs[0]}
            for w, rs in rows.items()}


def _figure(demos, times, n_components, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X, Xdot = demonstrations_to_xy(demos, times=times)
    lo, hi = X.min(axis=0), X.max(axis=0)
    pad = 0.25 * (hi - lo)
    gx, gy = np.meshgrid(np.linspace(lo[0] - pad[0], hi[0] + pad[0], 120),
                         np.linspace(lo[1] - pad[1], hi[1] + pad[1], 120))
    G = np.column_stack([gx.ravel(), gy.ravel()])
    # Each panel keeps the frame of the data: a rollout that diverges (gmm's may) leaves
    # it rather than squeezing the fields into a corner.
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    duration = float(times[0][-1] - times[0][0])
    for ax, w in zip(axes, WEIGHTINGS):
        f = FlowField(n_components, w).fit(X, Xdot)
        speed = np.linalg.norm(f.velocity(G), axis=1).reshape(gx.shape)
        im = ax.pcolormesh(gx, gy, speed, shading="auto", cmap="viridis")
        left = 0
        for d in demos:
            ax.plot(d[:, 0], d[:, 1], color="0.85", lw=0.8)
            r = f.rollout(d[0], duration / 1000.0, 1000)
            ax.plot(r[:, 0], r[:, 1], color="tab:red", lw=1.0)
            left += bool(np.any((r < lo - pad) | (r > hi + pad)))
        ax.set_title(f"{w} weights" + (f" ({left} rollouts leave the frame)" if left else ""))
        ax.set_xlim(gx[0, 0], gx[0, -1])
        ax.set_ylim(gy[0, 0], gy[-1, 0])
        ax.set_xlabel("x [data units]")
        ax.set_ylabel("y [data units]")
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, shrink=0.8, label="commanded speed [data units/s]")
    fig.suptitle("fields (colour: speed), demonstrations (light grey), rollouts (red)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


class _OneLineErrors(argparse.ArgumentParser):
    """User errors as one line ``<prog>: error: ...`` and exit status 2 (no usage block)."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> dict:
    p = _OneLineErrors(description=(__doc__ or "").partition("\n")[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--demos", type=Path, help="your demonstrations (.npz or .csv)")
    src.add_argument("--letter", default="A", type=str.upper, choices=["A", "B"],
                     help="a built-in letter")
    src.add_argument("--lasa", metavar="MOTION", help="a LASA motion (needs the lasa extra)")
    p.add_argument("--components", default="8", help="K, or 'bic' (default 8)")
    p.add_argument("--folds", type=int, help="hold out only the first N demonstrations")
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    args = p.parse_args(argv)
    try:
        writable_folder(args.out)
    except InputError as err:
        p.error(str(err))
    try:
        K = args.components.lower() if args.components.lower() == "bic" else \
            int(args.components) if args.components == "bic" else int(args.components)
    except ValueError:
        p.error(f"--components: expected an int or 'bic', got {args.components!r}")
    if args.folds is not None and args.folds < 1:
        p.error("--folds: must be >= 1")
    try:
        demos, times, label = _demos(args)
    except (InputError, FileNotFoundError, ImportError) as err:   # ImportError: the lasa extra
        p.error(str(err))
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        result = evaluate(demos, times, K, folds=args.folds)
    except InputError as err:
        p.error(str(err))
    keys = [("velocity_rmse", "velocity RMSE (held out)", "{:.4g}"),
            ("direction_error", "direction error |1 - cos|", "{:.3f}"),
            ("rollout_mean_distance", "rollout: mean distance", "{:.4g}"),
            ("end_point_error", "rollout: end-point error", "{:.4g}"),
            ("far_max_speed_rel", "far (> 5 sd): max speed / mean", "{:.3g}")]
    print(f"{label}: {len(demos)} demonstrations, d = {demos[0].shape[1]}, K = {K}, "
          "each held out in turn")
    print(f"{'':34s}" + "".join(f"{w:>13s}" for w in WEIGHTINGS))
    for key, name, fmt in keys:
        print(f"{name:34s}" + "".join(f"{fmt.format(result[w][key]):>13s}" for w in WEIGHTINGS))
    (args.out / "compare.json").write_text(json.dumps({"source": label, **result}, indent=1))
    if demos[0].shape[1] == 2:
        _figure(demos, times, K, args.out / "compare.png")
    return result


if __name__ == "__main__":
    main()
