"""The LASA handwriting benchmark: every weighting scheme and GMR side by side.

Run as ``drake-flowfield bench lasa --out DIR`` (or :func:`main`), or from
Python with :func:`run_lasa_benchmark`.

Protocol (that of the LPV-DS evaluation, nbfigueroa/ds-opt,
``evaluation-scripts/evaluate_LPVDS.m``, sibling of the ``evaluate_SEDS.m``
the issue cites):

* every 2nd sample of each demonstration is kept (500 of 1000);
* split ``"4/3"``: fit on demonstrations 1-4, metrics on them (train) and on
  5-7 (test); split ``"7/0"``: fit on all 7, train metrics only;
* velocity RMSE and direction error at every kept sample;
* rollouts start at each demonstration's 20th kept sample (``x0_all`` of
  the script) and are compared with the rest of that demonstration (kept
  samples 20 to 500): DTW distance, swept error area, end-point error (see
  :mod:`drake_flowfield.bench.metrics` for the definitions and sources);
* rollouts: explicit Euler, step 0.01 s, at most 3000 steps, as the
  ``Simulation.m`` of the SEDS package (fixed step, Euler). A rollout
  stops early, at the first sample where the commanded speed falls below
  ``stop_speed_fraction`` (1 %) of the mean demonstration speed of the
  training data (0.1 to 0.3 mm/s on LASA): there it has converged (a field
  converging at a rate of 1/s is then 0.1 to 0.3 mm from its attractor), or
  stalled (moving less than 3 mm per 10 s). Rollouts are integrated for all start points at once;
* number of components: by BIC in 1..15 (``est_options.maxK = 15`` of the
  script) and at a fixed K (8 by default). The BIC search of the flow field
  is run once per (motion, split, seed) on the position mixture, which all
  three schemes share (the weights do not enter EM), on every 2nd training
  sample (the script's ``discover_local_models(Xi_ref_train(:,
  1:sample:end))``), and the chosen K is then fitted on all training
  samples for each scheme; GMR searches K on its joint mixture likewise;
* seeds: the EM initialisation seed; the spread over seeds is reported;
* safety: :func:`~drake_flowfield.bench.metrics.far_field_speed` on a
  101 x 101 grid over a box twice the training data's extent, points more
  than 5 Mahalanobis units from every component.

Outputs in ``out_dir``: ``results.csv`` (one row per motion x method x K
mode x split x seed), ``summary.md`` (mean +- std over motions, with the
SEDS numbers of the LPV-DS authors beside ours) and ``rollouts.png``.
No Drake import.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from drake_flowfield.bench import metrics as M
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.gmr import GMRField
from drake_flowfield.data.lasa import (
    lasa_motion_names,
    lasa_single_shape_names,
    load_lasa_motion,
)

__all__ = [
    "METHODS",
    "K_MODES",
    "SEDS_REFERENCE",
    "Protocol",
    "evaluate_motion",
    "fit_method",
    "kept_demonstrations",
    "main",
    "rollout_batch",
    "run_lasa_benchmark",
]

#: The methods compared: the three weighting schemes and the GMR baseline.
METHODS = ("independent", "gmm", "gated", "gmr")
#: How K is chosen.
K_MODES = ("bic", "fixed")
#: Splits: fit on the first ``n`` demonstrations, test on the rest.
SPLITS = {"4/3": 4, "7/0": 7}
#: Motions of ``--quick``.
QUICK_MOTIONS = ("Angle", "Sine", "Worm")

#: SEDS on the 26 single shapes, from the LPV-DS authors' stored results
#: (nbfigueroa/ds-opt, results/seds_stats_all.mat): mean and std.
SEDS_REFERENCE = {
    "rmse_train": (3.58, 1.21),
    "rmse_test": (6.34, 6.71),
    "edot_train": (0.066, 0.071),
    "edot_test": (0.099, 0.062),
}

# Rollout coordinates are clipped here [mm] so that a diverging field stays
# finite (the flow field refuses inputs beyond 1e12).
_CLIP = 1e9


@dataclass(frozen=True)
class Protocol:
    """Settings of the benchmark protocol (defaults: the LPV-DS evaluation).

    Attributes
    ----------
    sample_step : int
        Keep every ``sample_step``-th sample.
    start_index : int
        Rollouts start at this kept sample (0-based; 19 is the 20th).
    dt : float
        Rollout step [s].
    max_steps : int
        Rollout length limit.
    stop_speed_fraction : float
        A rollout stops when its speed is below this fraction of the mean
        training speed.
    far_threshold : float
        Mahalanobis radius of the far-field metric.
    far_grid : int
        Grid points per axis of the far-field metric.
    max_components : int
        Upper end of the BIC search.
    bic_step : int
        The BIC search sees every ``bic_step``-th training sample (2, as the
        LPV-DS script); the chosen K is then fitted on all of them.
    """

    sample_step: int = 2
    start_index: int = 19
    dt: float = 0.01
    max_steps: int = 3000
    stop_speed_fraction: float = 1e-2
    far_threshold: float = 5.0
    far_grid: int = 101
    max_components: int = 15
    bic_step: int = 2


# --------------------------------------------------------------- building
def kept_demonstrations(motion, sample_step: int = 2):
    """Every ``sample_step``-th sample of each demonstration.

    Parameters
    ----------
    motion : LasaMotion
    sample_step : int

    Returns
    -------
    demos : list of (positions, velocities)
        Arrays of shape (ceil(1000 / sample_step), 2), [mm] and [mm/s].
    """
    return [(p[::sample_step], v[::sample_step]) for p, v in zip(motion.positions, motion.velocities)]


def fit_method(method: str, X, Xdot, n_components, seed: int, max_components: int = 15):
    """Fit one method.

    Parameters
    ----------
    method : {"independent", "gmm", "gated", "gmr"}
    X, Xdot : array, shape (N, 2)
        Training positions [mm] and velocities [mm/s].
    n_components : int or "bic"
    seed : int
        EM seed.
    max_components : int

    Returns
    -------
    model : FlowField or GMRField
        Fitted.
    """
    if method == "gmr":
        model = GMRField(n_components=n_components, random_state=seed, max_components=max_components)
    elif method in METHODS:
        model = FlowField(n_components=n_components, weighting=method, random_state=seed,
                          max_components=max_components)
    else:
        raise ValueError(f"method: unknown {method!r}; choose one of {', '.join(METHODS)}")
    return model.fit(X, Xdot)


def rollout_batch(model, X0, dt: float, max_steps: int, stop_speed: float):
    """Euler rollouts of a field from several start points at once.

    Parameters
    ----------
    model : object with ``velocity(X) -> (N, d)``
    X0 : array, shape (n, d)
        Start points.
    dt : float
        Step [s].
    max_steps : int
    stop_speed : float
        A rollout ends at the first sample whose commanded speed is below
        this (units of velocity); that sample is its last.

    Returns
    -------
    paths : list of array, shape (n_i, d)
        ``n_i <= max_steps + 1``; ``paths[j][0] = X0[j]``.
    """
    X0 = np.array(X0, dtype=float)
    n, d = X0.shape
    out = np.empty((max_steps + 1, n, d))
    out[0] = X0
    lengths = np.full(n, max_steps + 1)
    active = np.ones(n, dtype=bool)
    x = X0.copy()
    for i in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        v = np.asarray(model.velocity(x[idx]), dtype=float)
        slow = np.linalg.norm(v, axis=1) < stop_speed
        lengths[idx[slow]] = i + 1
        active[idx[slow]] = False
        move = idx[~slow]
        x[move] = np.clip(x[move] + dt * v[~slow], -_CLIP, _CLIP)
        out[i + 1] = x
    return [out[: lengths[j], j].copy() for j in range(n)]


# ------------------------------------------------------------- evaluation
def _path_metrics(paths, refs):
    dtw = [M.dtw_distance(p, r) for p, r in zip(paths, refs)]
    sea = [M.swept_error_area(p, r) for p, r in zip(paths, refs)]
    end = [M.end_point_error(p, r[-1]) for p, r in zip(paths, refs)]
    steps = [len(p) - 1 for p in paths]
    return float(np.mean(dtw)), float(np.mean(sea)), float(np.mean(end)), float(np.mean(steps))


def _speed_grid(model, X, n=70):
    lo, hi = X.min(axis=0), X.max(axis=0)
    c, h = 0.5 * (lo + hi), (hi - lo)  # box twice the extent
    gx = np.linspace(c[0] - h[0], c[0] + h[0], n)
    gy = np.linspace(c[1] - h[1], c[1] + h[1], n)
    P = np.stack(np.meshgrid(gx, gy, indexing="xy"), axis=-1).reshape(-1, 2)
    speed = np.linalg.norm(model.velocity(P), axis=1).reshape(n, n)
    rmin = np.min(model.mahalanobis(P), axis=1).reshape(n, n)
    return gx, gy, speed, rmin


def evaluate_motion(name: str, seeds=(0, 1, 2), fixed_k: int = 8, methods=METHODS,
                    k_modes=K_MODES, splits=("4/3", "7/0"), protocol: Protocol = Protocol(),
                    with_plot: bool = True) -> dict:
    """Run the whole protocol on one motion.

    Parameters
    ----------
    name : str
        LASA motion name.
    seeds : sequence of int
    fixed_k : int
        K of the ``"fixed"`` mode.
    methods, k_modes, splits : sequences of str
        Subsets of :data:`METHODS`, :data:`K_MODES`, :data:`SPLITS`.
    protocol : Protocol
    with_plot : bool
        Also return what :func:`plot_rollouts` draws (first seed, fixed K,
        the first split).

    Returns
    -------
    result : dict
        ``rows`` (list of dict, one per method x K mode x split x seed) and,
        if ``with_plot``, ``plot``.
    """
    motion = load_lasa_motion(name)
    demos = kept_demonstrations(motion, protocol.sample_step)
    s0 = protocol.start_index
    x0_all = np.array([p[s0] for p, _ in demos])
    refs = [p[s0:] for p, _ in demos]
    rows, plot = [], None
    plot_mode = "fixed" if "fixed" in k_modes else k_modes[0]
    for split in splits:
        n_train = SPLITS[split]
        train, test = list(range(n_train)), list(range(n_train, len(demos)))
        X = np.vstack([demos[i][0] for i in train])
        Xdot = np.vstack([demos[i][1] for i in train])
        mean_speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        if test:
            Xt = np.vstack([demos[i][0] for i in test])
            Xdt = np.vstack([demos[i][1] for i in test])
        stop_speed = protocol.stop_speed_fraction * mean_speed
        for seed in seeds:
            chosen, search_time = {}, {}
            if "bic" in k_modes:
                # K is chosen on every 2nd training sample, as the script's
                # discover_local_models(Xi_ref_train(:, 1:sample:end), ...).
                Xs, Xdots = X[::protocol.bic_step], Xdot[::protocol.bic_step]
                t = time.perf_counter()
                chosen["ff"] = FlowField(n_components="bic", weighting="gmm", random_state=seed,
                                         max_components=protocol.max_components).fit(Xs, Xdots).n_components_
                search_time["ff"] = time.perf_counter() - t
                if "gmr" in methods:
                    t = time.perf_counter()
                    chosen["gmr"] = GMRField(n_components="bic", random_state=seed,
                                             max_components=protocol.max_components).fit(Xs, Xdots).n_components_
                    search_time["gmr"] = time.perf_counter() - t
            for k_mode in k_modes:
                for method in methods:
                    fam = "gmr" if method == "gmr" else "ff"
                    k = chosen[fam] if k_mode == "bic" else fixed_k
                    t = time.perf_counter()
                    model = fit_method(method, X, Xdot, k, seed, protocol.max_components)
                    fit_time = time.perf_counter() - t
                    paths = rollout_batch(model, x0_all, protocol.dt, protocol.max_steps, stop_speed)
                    far = M.far_field_speed(model, X, protocol.far_threshold, protocol.far_grid)
                    dtw_tr, sea_tr, end_tr, steps_tr = _path_metrics(
                        [paths[i] for i in train], [refs[i] for i in train])
                    row = {
                        "motion": name,
                        "single_shape": name in lasa_single_shape_names(),
                        "method": method,
                        "k_mode": k_mode,
                        "split": split,
                        "seed": seed,
                        "K": int(model.n_components_),
                        "c": float(getattr(model, "c_", float("nan"))) if method != "gmr" else "",
                        "fit_time_s": fit_time,
                        "bic_search_time_s": search_time.get(fam, "") if k_mode == "bic" else "",
                        "mean_demo_speed": mean_speed,
                        "rmse_train": M.velocity_rmse(model.velocity(X), Xdot),
                        "edot_train": M.direction_error(model.velocity(X), Xdot),
                        "dtw_train": dtw_tr,
                        "sea_train": sea_tr,
                        "endpoint_train": end_tr,
                        "rollout_steps_train": steps_tr,
                        "rmse_test": "", "edot_test": "", "dtw_test": "", "sea_test": "",
                        "endpoint_test": "", "rollout_steps_test": "",
                        "far_max": far["max"],
                        "far_median": far["median"],
                        "far_max_rel": far["max"] / mean_speed,
                        "far_median_rel": far["median"] / mean_speed,
                        "far_n": far["n_far"],
                        "far_grid_n": far["n_grid"],
                    }
                    if test:
                        V = model.velocity(Xt)
                        dtw_te, sea_te, end_te, steps_te = _path_metrics(
                            [paths[i] for i in test], [refs[i] for i in test])
                        row.update(rmse_test=M.velocity_rmse(V, Xdt), edot_test=M.direction_error(V, Xdt),
                                   dtw_test=dtw_te, sea_test=sea_te, endpoint_test=end_te,
                                   rollout_steps_test=steps_te)
                    rows.append(row)
                    if with_plot and split == splits[0] and seed == seeds[0] and k_mode == plot_mode:
                        if plot is None:
                            plot = {"motion": name, "split": split, "k_mode": k_mode,
                                    "demos": [p for p, _ in demos], "n_train": n_train, "fields": {}}
                        gx, gy, speed, rmin = _speed_grid(model, X)
                        plot["fields"][method] = {
                            "K": int(model.n_components_), "paths": paths,
                            "gx": gx, "gy": gy, "speed": speed, "rmin": rmin, "mean_speed": mean_speed}
    out = {"rows": rows}
    if with_plot:
        out["plot"] = plot
    return out


def _evaluate_job(args):
    """One (motion, seed) task; BLAS single-threaded (the matrices are 2x2
    to 4x4: threads only add overhead, and the workers already fill the
    cores)."""
    name, seed, kwargs = args
    from threadpoolctl import threadpool_limits  # noqa: PLC0415 (a scikit-learn dependency)

    t = time.perf_counter()
    with threadpool_limits(limits=1):
        res = evaluate_motion(name, seeds=(seed,), **kwargs)
    res["time_s"] = time.perf_counter() - t
    return name, seed, res


# ---------------------------------------------------------------- outputs
CSV_COLUMNS = (
    "motion", "single_shape", "method", "k_mode", "split", "seed", "K", "c",
    "fit_time_s", "bic_search_time_s", "mean_demo_speed",
    "rmse_train", "rmse_test", "edot_train", "edot_test",
    "dtw_train", "dtw_test", "sea_train", "sea_test", "endpoint_train", "endpoint_test",
    "rollout_steps_train", "rollout_steps_test",
    "far_max", "far_median", "far_max_rel", "far_median_rel", "far_n", "far_grid_n",
)


def write_csv(rows, path) -> Path:
    """Write every row to ``path`` (columns :data:`CSV_COLUMNS`)."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


def _per_motion(rows, key):
    """Mean over seeds of ``key`` for each motion (skipping empty cells)."""
    by = {}
    for r in rows:
        v = r[key]
        if v == "" or v is None:
            continue
        by.setdefault(r["motion"], []).append(float(v))
    return {m: float(np.mean(v)) for m, v in by.items()}


def _seed_spread(rows, key):
    """Mean over motions of the std over seeds of ``key`` (NaN with one seed)."""
    by = {}
    for r in rows:
        if r[key] != "":
            by.setdefault(r["motion"], []).append(float(r[key]))
    stds = [np.std(v) for v in by.values() if len(v) > 1]
    return float(np.mean(stds)) if stds else float("nan")


def _fmt(mean, std, digits=3):
    if not np.isfinite(mean):
        return "n/a"
    def f(x):
        return f"{x:.{digits}g}" if abs(x) < 10 ** digits else f"{x:.3e}"
    return f"{f(mean)} ± {f(std)}"


def _mean_std(values):
    v = np.asarray(list(values), dtype=float)
    return (float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0) if len(v) else (
        float("nan"), float("nan"))


SUMMARY_METRICS = (
    ("rmse", "velocity RMSE [mm/s]"),
    ("edot", "direction error [-]"),
    ("dtw", "DTW [mm]"),
    ("sea", "swept area [mm²]"),
    ("endpoint", "end-point error [mm]"),
)


def summary_markdown(rows, meta) -> str:
    """The Markdown summary of the rows (see :func:`run_lasa_benchmark`)."""
    lines = ["# LASA handwriting benchmark", ""]
    lines += [
        f"Motions: {meta['n_motions']} ({meta['n_single']} single shapes); seeds {meta['seeds']}; "
        f"fixed K = {meta['fixed_k']}; BIC over K = 1..{meta['protocol']['max_components']}. "
        f"Wall time {meta['wall_time_s']:.0f} s with {meta['jobs']} worker(s).",
        "",
        "Protocol of the LPV-DS evaluation (nbfigueroa/ds-opt): every 2nd sample; fit on "
        "demonstrations 1-4, test on 5-7; rollouts (Euler, 0.01 s, at most 3000 steps, stopped "
        f"when the speed falls below {meta['protocol']['stop_speed_fraction']:g} of the mean "
        "demonstration speed) from each "
        "demonstration's 20th kept sample. Numbers are mean ± std over motions of the per-motion "
        "mean over seeds; 'seed spread' is the mean over motions of the std over seeds.",
        "Far field: commanded speed on the points of a 101 x 101 grid over a box twice the "
        "training data's extent that are more than 5 Mahalanobis units from every component, "
        "relative to the mean demonstration speed (max and median over those points).",
        "",
    ]
    groups = [("26 single shapes (comparable to SEDS)", True)]
    if meta["n_motions"] > meta["n_single"]:
        groups.append(("all motions (26 single shapes + 4 Multi_Models)", None))
    for title, single in groups:
        sel = [r for r in rows if r["split"] == "4/3" and (single is None or r["single_shape"])]
        if not sel:
            continue
        n_m = len({r["motion"] for r in sel})
        lines += [f"## Split 4/3, {title}: {n_m} motion(s)", ""]
        head = ["method", "K mode", "K"]
        for key, label in SUMMARY_METRICS:
            head += [f"{label} train", f"{label} test"]
        head += ["far max / mean speed", "far median / mean speed", "fit time [s]"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for k_mode in K_MODES:
            for method in METHODS:
                rs = [r for r in sel if r["method"] == method and r["k_mode"] == k_mode]
                if not rs:
                    continue
                cells = [method, k_mode, _fmt(*_mean_std(_per_motion(rs, "K").values()), digits=3)]
                for key, _ in SUMMARY_METRICS:
                    for part in ("train", "test"):
                        cells.append(_fmt(*_mean_std(_per_motion(rs, f"{key}_{part}").values())))
                cells.append(_fmt(*_mean_std(_per_motion(rs, "far_max_rel").values())))
                cells.append(_fmt(*_mean_std(_per_motion(rs, "far_median_rel").values())))
                cells.append(_fmt(*_mean_std(_per_motion(rs, "fit_time_s").values()), digits=2))
                lines.append("| " + " | ".join(cells) + " |")
        if single:
            ref = ["SEDS (reference)", "-", "-"]
            for key, _ in SUMMARY_METRICS:
                for part in ("train", "test"):
                    m = SEDS_REFERENCE.get(f"{key}_{part}")
                    ref.append(_fmt(*m) if m else "-")
            ref += ["-", "-", "-"]
            lines.append("| " + " | ".join(ref) + " |")
            lines += ["", "SEDS: velocity RMSE and direction error on the 26 single shapes, from "
                      "the LPV-DS authors' stored results (nbfigueroa/ds-opt, "
                      "results/seds_stats_all.mat).", ""]
        else:
            lines.append("")
        # Medians: one diverging rollout dominates a mean.
        lines += ["Median over motions of the rollout metrics (a diverging rollout dominates the "
                  "means above):", ""]
        head = ["method", "K mode"] + [f"{label} {part}" for key, label in SUMMARY_METRICS[2:]
                                       for part in ("train", "test")]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for k_mode in K_MODES:
            for method in METHODS:
                rs = [r for r in sel if r["method"] == method and r["k_mode"] == k_mode]
                if rs:
                    cells = [method, k_mode]
                    for key, _ in SUMMARY_METRICS[2:]:
                        for part in ("train", "test"):
                            v = list(_per_motion(rs, f"{key}_{part}").values())
                            cells.append(f"{np.median(v):.4g}" if v else "n/a")
                    lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        # Seed spread, test velocity RMSE and far-field maximum.
        lines += ["Seed spread (std over seeds, mean over motions):", ""]
        lines.append("| method | K mode | velocity RMSE test | DTW test | far max / mean speed |")
        lines.append("|---|---|---|---|---|")
        for k_mode in K_MODES:
            for method in METHODS:
                rs = [r for r in sel if r["method"] == method and r["k_mode"] == k_mode]
                if rs:
                    cells = [_seed_spread(rs, key) for key in ("rmse_test", "dtw_test", "far_max_rel")]
                    cells = ["n/a (1 seed)" if not np.isfinite(v) else f"{v:.3g}" for v in cells]
                    lines.append(f"| {method} | {k_mode} | " + " | ".join(cells) + " |")
        lines.append("")
    sel = [r for r in rows if r["split"] == "7/0"]
    if sel:
        lines += [f"## Split 7/0 (fit on all 7 demonstrations), all {len({r['motion'] for r in sel})} "
                  "motion(s), train metrics", ""]
        head = ["method", "K mode", "K"] + [label for _, label in SUMMARY_METRICS] + [
            "far max / mean speed", "fit time [s]"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for k_mode in K_MODES:
            for method in METHODS:
                rs = [r for r in sel if r["method"] == method and r["k_mode"] == k_mode]
                if not rs:
                    continue
                cells = [method, k_mode, _fmt(*_mean_std(_per_motion(rs, "K").values()))]
                for key, _ in SUMMARY_METRICS:
                    cells.append(_fmt(*_mean_std(_per_motion(rs, f"{key}_train").values())))
                cells.append(_fmt(*_mean_std(_per_motion(rs, "far_max_rel").values())))
                cells.append(_fmt(*_mean_std(_per_motion(rs, "fit_time_s").values()), digits=2))
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_rollouts(plots, path, blocks_per_row: int = 3) -> Path:
    """Grid of rollouts over the demonstrations, the field's speed behind.

    One block of four panels (the methods) per motion; the background is
    the commanded speed over the box twice the data's extent (the box of
    the far-field metric), white where the field is still; the dashed line
    is the 5-standard-deviation boundary of the mixture.
    """
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.colors import LinearSegmentedColormap, PowerNorm  # noqa: PLC0415

    plots = [p for p in plots if p]
    n = len(plots)
    n_methods = max(len(p["fields"]) for p in plots)
    bpr = max(1, min(blocks_per_row, 1 if n <= 3 else 2 if n <= 8 else 3, n))
    n_rows = math.ceil(n / bpr)
    height = 2.05 * n_rows + 1.2  # [in]: panels, title above, colour bar below
    fig, axes = plt.subplots(n_rows, bpr * n_methods, figsize=(1.9 * bpr * n_methods, height),
                             squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    # White where the field is still, darkening red with speed.
    cmap = LinearSegmentedColormap.from_list(
        "speed", ["#ffffff", "#fee8c8", "#fdbb84", "#e34a33", "#7f0000"])
    image = None
    for b, pl in enumerate(plots):
        r, c0 = divmod(b, bpr)
        for j, method in enumerate(METHODS):
            if method not in pl["fields"]:
                continue
            fd = pl["fields"][method]
            ax = axes[r, c0 * n_methods + j]
            ax.set_axis_on()
            rel = fd["speed"] / fd["mean_speed"]
            image = ax.pcolormesh(fd["gx"], fd["gy"], rel, cmap=cmap,
                                  norm=PowerNorm(0.5, vmin=0.0, vmax=3.0), shading="auto",
                                  rasterized=True)
            ax.contour(fd["gx"], fd["gy"], fd["rmin"], levels=[5.0], colors="tab:purple",
                       linewidths=0.7, linestyles="--")
            for i, demo in enumerate(pl["demos"]):
                ax.plot(demo[:, 0], demo[:, 1], color="0.15" if i < pl["n_train"] else "tab:green",
                        lw=0.6)
            for p in fd["paths"]:
                ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.9, alpha=0.85)
                ax.plot(p[-1, 0], p[-1, 1], "o", color="tab:blue", ms=2.5)
            ax.plot(0, 0, "k*", ms=5)
            ax.set_xlim(fd["gx"][0], fd["gx"][-1])
            ax.set_ylim(fd["gy"][0], fd["gy"][-1])
            ax.set_aspect("equal", adjustable="box")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{pl['motion']}\n{method}, K={fd['K']}" if j == 0 else f"\n{method}, K={fd['K']}",
                         fontsize=7, loc="left")
    fig.subplots_adjust(left=0.01, right=0.99, top=1 - 0.5 / height, bottom=0.8 / height,
                        wspace=0.05, hspace=0.35)
    if image is not None:
        cax = fig.add_axes([0.2, 0.5 / height, 0.6, 0.1 / height])
        cb = fig.colorbar(image, cax=cax, orientation="horizontal")
        cb.set_label("commanded speed / mean demonstration speed (white: still). Black: training "
                     "demos; green: test demos; blue: rollouts (dot: end); purple dashed: 5σ boundary",
                     fontsize=7)
        cb.ax.tick_params(labelsize=6)
    fig.suptitle("LASA rollouts (split 4/3, fixed K, first seed) over the fields' speed", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ----------------------------------------------------------------- runner
def run_lasa_benchmark(out_dir, motions=None, seeds=(0, 1, 2), quick: bool = False, jobs: int = 2,
                       fixed_k: int = 8, methods=METHODS, k_modes=K_MODES, splits=("4/3", "7/0"),
                       protocol: Protocol = Protocol(), plot: bool = True, verbose: bool = False) -> dict:
    """Run the benchmark and write ``results.csv``, ``summary.md``, ``rollouts.png``.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    motions : sequence of str, optional
        LASA motion names; all 30 by default, :data:`QUICK_MOTIONS` with
        ``quick``.
    seeds : sequence of int, default (0, 1, 2)
        EM seeds; ``quick`` keeps only the first.
    quick : bool
        3 motions, 1 seed.
    jobs : int, default 2
        Worker processes (parallel over motions); 1 runs in this process.
    fixed_k : int, default 8
    methods, k_modes, splits : sequences of str
    protocol : Protocol
    plot : bool
        Write ``rollouts.png``.
    verbose : bool
        Print one line per finished motion.

    Returns
    -------
    result : dict
        ``rows`` (list of dict), ``paths`` (dict of written files),
        ``wall_time_s``, ``motion_time_s`` (dict: CPU-side time per motion,
        summed over seeds), ``summary`` (str).
    """
    names = list(motions) if motions is not None else (list(QUICK_MOTIONS) if quick else lasa_motion_names())
    if not names:
        raise ValueError("motions: empty list")
    known = set(lasa_motion_names())
    for n in names:
        if n not in known:
            load_lasa_motion(n)  # raises the loader's error with close matches
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds: need at least one seed")
    if quick:
        seeds = seeds[:1]
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs: expected an int >= 1, got {jobs!r}")
    if not isinstance(fixed_k, int) or isinstance(fixed_k, bool) or fixed_k < 1:
        raise ValueError(f"fixed_k: expected an int >= 1, got {fixed_k!r}")
    for arg, vals, allowed in (("methods", methods, METHODS), ("k_modes", k_modes, K_MODES),
                               ("splits", splits, tuple(SPLITS))):
        bad = [v for v in vals if v not in allowed]
        if bad or not vals:
            raise ValueError(f"{arg}: expected a non-empty subset of {allowed}, got {tuple(vals)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kwargs = dict(fixed_k=fixed_k, methods=tuple(methods), k_modes=tuple(k_modes),
                  splits=tuple(splits), protocol=protocol)
    t0 = time.perf_counter()
    # One task per (motion, seed), so that two workers stay balanced; the
    # first seed's task also returns the plot data.
    tasks = [(n, s, {**kwargs, "with_plot": plot and s == seeds[0]}) for n in names for s in seeds]
    results = {}
    if jobs == 1 or len(tasks) == 1:
        pool, iterator = None, map(_evaluate_job, tasks)
    else:
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)))
        iterator = pool.map(_evaluate_job, tasks)
    try:
        for name, seed, res in iterator:
            results[name, seed] = res
            if verbose:
                print(f"{name} seed {seed}: {res['time_s']:.1f} s", flush=True)
    finally:
        if pool is not None:
            pool.shutdown()
    wall = time.perf_counter() - t0
    rows = [r for n in names for s in seeds for r in results[n, s]["rows"]]
    meta = {"n_motions": len(names), "n_single": sum(n in lasa_single_shape_names() for n in names),
            "seeds": list(seeds), "fixed_k": fixed_k, "protocol": asdict(protocol),
            "wall_time_s": wall, "jobs": jobs}
    paths = {"csv": write_csv(rows, out_dir / "results.csv")}
    summary = summary_markdown(rows, meta)
    paths["summary"] = out_dir / "summary.md"
    paths["summary"].write_text(summary + "\n", encoding="utf-8")
    if plot:
        paths["png"] = plot_rollouts([results[n, seeds[0]].get("plot") for n in names],
                                     out_dir / "rollouts.png")
    motion_time = {n: float(sum(results[n, s]["time_s"] for s in seeds)) for n in names}
    return {"rows": rows, "paths": paths, "wall_time_s": wall, "motion_time_s": motion_time,
            "summary": summary}


def _parse(argv):
    p = argparse.ArgumentParser(prog="drake-flowfield bench lasa",
                                description="LASA handwriting benchmark of the flow-field schemes and GMR.")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--quick", action="store_true", help=f"{len(QUICK_MOTIONS)} motions, 1 seed")
    p.add_argument("--motions", nargs="+", metavar="NAME",
                   help="LASA motion names (comma- or space-separated); default all 30")
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="number of seeds 0..N-1 (default 3)")
    p.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes (default 2)")
    p.add_argument("--fixed-k", type=int, default=8, metavar="K", help="K of the fixed mode (default 8)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: ``drake-flowfield bench lasa --out DIR [...]``.

    Returns
    -------
    status : int
        0 on success, 2 on bad arguments or a missing data extra.
    """
    args = _parse(argv)
    motions = None
    if args.motions:
        motions = [m for item in args.motions for m in item.split(",") if m]
    if args.seeds < 1:
        print("error: --seeds: need at least 1", file=sys.stderr)
        return 2
    try:
        res = run_lasa_benchmark(args.out, motions=motions, seeds=tuple(range(args.seeds)),
                                 quick=args.quick, jobs=args.jobs, fixed_k=args.fixed_k, verbose=True)
    except ImportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {', '.join(str(p) for p in res['paths'].values())} in {res['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
