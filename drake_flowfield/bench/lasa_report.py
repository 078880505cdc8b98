"""The LASA benchmark's outputs: the CSV of every run, the Markdown summary, the figure.

:func:`write_csv` writes one row per motion x method x K mode x split x seed
(columns :data:`CSV_COLUMNS`: ``reach_P`` the fraction of the rollouts from
the start points P (train, test, perturbed) that reach the target,
``inside_P`` the fraction of those start points inside the method's region,
``reach_P_inside`` the reaching rate of those inside, ``n_P`` and
``n_P_inside`` the counts); :func:`summary_markdown` gives mean +- std over
motions, medians of the rollout metrics, the spread over seeds and the
pooled reaching counts, with the SEDS numbers of the LPV-DS authors beside
ours; :func:`plot_rollouts` draws the rollouts over each field's speed. No
Drake import.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from drake_flowfield.bench.lasa_protocol import K_MODES, METHODS, SEDS_REFERENCE

__all__ = ["CSV_COLUMNS", "REACH_COLUMNS", "SUMMARY_METRICS", "write_csv", "summary_markdown",
           "plot_rollouts"]

CSV_COLUMNS = (
    "motion", "single_shape", "method", "k_mode", "split", "seed", "K", "c",
    "fit_time_s", "bic_search_time_s", "mean_demo_speed", "learned_from",
    "rmse_train", "rmse_test", "edot_train", "edot_test",
    "dtw_train", "dtw_test", "sea_train", "sea_test", "endpoint_train", "endpoint_test",
    "rollout_steps_train", "rollout_steps_test",
    "far_max", "far_median", "far_max_rel", "far_median_rel", "far_n", "far_grid_n",
    *(f"{col}_{part}{suffix}" for part in ("train", "test", "perturbed")
      for col, suffix in (("reach", ""), ("inside", ""), ("reach", "_inside"), ("n", ""),
                          ("n", "_inside"))),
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
_PARTS = ("train", "test")


def _groups(sel):
    """(method, K mode, rows) for each method and K mode that has rows, in table order."""
    for k_mode in K_MODES:
        for method in METHODS:
            rs = [r for r in sel if r["method"] == method and r["k_mode"] == k_mode]
            if rs:
                yield method, k_mode, rs


def _mean_cell(rows, key, digits=3):
    """Mean ± std over motions of the per-motion mean of ``key``."""
    return _fmt(*_mean_std(_per_motion(rows, key).values()), digits=digits)


def _rate_cell(rows, key):
    """Mean ± std over motions of the per-motion mean of the rate ``key``, in %."""
    mean, std = _mean_std(_per_motion(rows, key).values())
    return "n/a" if not np.isfinite(mean) else f"{100 * mean:.1f} ± {100 * std:.1f}"


def _count_cell(rows, part, inside=False):
    """Pooled over motions and seeds: reached / start points (and the %)."""
    rate, n = (f"reach_{part}_inside", f"n_{part}_inside") if inside else (
        f"reach_{part}", f"n_{part}")
    total = sum(int(r[n]) for r in rows if r[n] not in ("", None))
    hit = sum(round(float(r[rate]) * int(r[n])) for r in rows
              if r[n] not in ("", None) and r[rate] not in ("", None))
    return f"{hit}/{total} ({100 * hit / total:.1f} %)" if total else "-"


#: The reaching columns of the means tables: (CSV key, header).
REACH_COLUMNS = (
    ("reach_test", "reach test [%]"),
    ("reach_test_inside", "reach test, inside region [%]"),
    ("reach_perturbed", "reach perturbed [%]"),
)


def _median_cell(rows, key):
    """Median over motions of the per-motion mean of ``key``."""
    v = list(_per_motion(rows, key).values())
    return f"{np.median(v):.4g}" if v else "n/a"


def _table(head, body):
    """Markdown lines of a table."""
    return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            + ["| " + " | ".join(cells) + " |" for cells in body])


def _reach_section(sel):
    """Pooled reaching counts and the fraction of start points inside each region."""
    lines = ["Target reaching, pooled over motions and seeds (reached / start points): test "
             "starts, those inside the method's region, perturbed starts, those inside; and "
             "the motions whose test or perturbed rate (mean over seeds) is below 95 % "
             "(named, with both rates, when at most 8):", ""]
    head = ["method", "K mode", "test", "test, inside region", "perturbed",
            "perturbed, inside region", "test starts inside [%]", "perturbed inside [%]",
            "motions below 95 %"]
    body = []
    for method, k_mode, rs in _groups(sel):
        motions = list(dict.fromkeys(r["motion"] for r in rs))
        low = []
        for motion in motions:
            mine = [r for r in rs if r["motion"] == motion]
            rates = [np.mean([float(r[k]) for r in mine if r[k] != ""] or [np.nan])
                     for k in ("reach_test", "reach_perturbed")]
            if any(v < 0.95 for v in rates if np.isfinite(v)):
                shown = [f"{100 * v:.0f} %" if np.isfinite(v) else "-" for v in rates]
                low.append(f"{motion} ({' / '.join(shown)})")
        below = "none" if not low else f"{len(low)} of {len(motions)}" + (
            ": " + ", ".join(low) if len(low) <= 8 else "")
        body.append([method, k_mode, _count_cell(rs, "test"), _count_cell(rs, "test", True),
                     _count_cell(rs, "perturbed"), _count_cell(rs, "perturbed", True),
                     _rate_cell(rs, "inside_test"), _rate_cell(rs, "inside_perturbed"), below])
    return lines + _table(head, body) + [""]


def _headline_table(sel, single):
    """The README's table: each method with its own K (BIC for the free fits and GMR, auto
    for the chained fits), the reaching rates, SEDS beside them."""
    head = ["method (K: BIC; chained: auto)", "K", "velocity RMSE train [mm/s]", "test",
            "direction error train", "test", "median DTW test [mm]",
            "median end-point error test [mm]", "far-field max / median speed",
            "reach test [%]", "reach test, inside region [%]", "reach perturbed [%]"]
    body = []
    for method, k_mode, rs in _groups(sel):
        if k_mode not in ("bic", "auto"):
            continue
        far = [np.mean(list(_per_motion(rs, key).values())) for key in ("far_max_rel",
                                                                       "far_median_rel")]
        body.append([method, _mean_cell(rs, "K"), _mean_cell(rs, "rmse_train"),
                     _mean_cell(rs, "rmse_test"), _mean_cell(rs, "edot_train"),
                     _mean_cell(rs, "edot_test"), _median_cell(rs, "dtw_test"),
                     _median_cell(rs, "endpoint_test"),
                     " / ".join("0" if v == 0 else f"{v:.3g}" for v in far)]
                    + [_rate_cell(rs, key) for key, _ in REACH_COLUMNS])
    if single:
        body.append(["SEDS (reference)", "-"]
                    + [_fmt(*SEDS_REFERENCE[key]) for key in ("rmse_train", "rmse_test",
                                                              "edot_train", "edot_test")]
                    + ["-"] * 6)
    return (["Each method with its own choice of K (the README's table):", ""]
            + _table(head, body) + [""])


def _split_43_section(sel, title, single):
    """Split 4/3: the means table (and SEDS on the single shapes), medians, seed spread."""
    lines = [f"## Split 4/3, {title}: {len({r['motion'] for r in sel})} motion(s)", ""]
    lines += _headline_table(sel, single)
    lines += ["Every method and K mode:", ""]
    head = (["method", "K mode", "K"]
            + [f"{label} {part}" for _, label in SUMMARY_METRICS for part in _PARTS]
            + [label for _, label in REACH_COLUMNS]
            + ["far max / mean speed", "far median / mean speed", "fit time [s]"])
    body = [[method, k_mode, _mean_cell(rs, "K")]
            + [_mean_cell(rs, f"{key}_{part}") for key, _ in SUMMARY_METRICS for part in _PARTS]
            + [_rate_cell(rs, key) for key, _ in REACH_COLUMNS]
            + [_mean_cell(rs, "far_max_rel"), _mean_cell(rs, "far_median_rel"),
               _mean_cell(rs, "fit_time_s", digits=2)]
            for method, k_mode, rs in _groups(sel)]
    if single:
        body.append(["SEDS (reference)", "-", "-"]
                    + [_fmt(*SEDS_REFERENCE[f"{key}_{part}"]) if f"{key}_{part}" in SEDS_REFERENCE
                       else "-" for key, _ in SUMMARY_METRICS for part in _PARTS]
                    + ["-"] * len(REACH_COLUMNS) + ["-", "-", "-"])
    lines += _table(head, body)
    if single:
        lines += ["", "SEDS: velocity RMSE and direction error on the 26 single shapes, from "
                  "the LPV-DS authors' stored results (nbfigueroa/ds-opt, "
                  "results/seds_stats_all.mat).", ""]
    else:
        lines.append("")
    lines += _reach_section(sel)
    # Medians: one diverging rollout dominates a mean.
    lines += ["Median over motions of the rollout metrics (a diverging rollout dominates the "
              "means above):", ""]
    rollout_metrics = SUMMARY_METRICS[2:]
    head = ["method", "K mode"] + [f"{label} {part}" for _, label in rollout_metrics
                                   for part in _PARTS]
    lines += _table(head, [[method, k_mode] + [_median_cell(rs, f"{key}_{part}")
                                               for key, _ in rollout_metrics for part in _PARTS]
                           for method, k_mode, rs in _groups(sel)])
    lines.append("")
    # Seed spread, test velocity RMSE and far-field maximum.
    lines += ["Seed spread (std over seeds, mean over motions):", ""]
    body = []
    for method, k_mode, rs in _groups(sel):
        spreads = [_seed_spread(rs, key) for key in ("rmse_test", "dtw_test", "far_max_rel")]
        body.append([method, k_mode] + ["n/a (1 seed)" if not np.isfinite(v) else f"{v:.3g}"
                                        for v in spreads])
    lines += _table(["method", "K mode", "velocity RMSE test", "DTW test",
                     "far max / mean speed"], body)
    lines.append("")
    return lines


def _split_70_section(sel):
    """Split 7/0: train metrics of the fits on all 7 demonstrations."""
    lines = [f"## Split 7/0 (fit on all 7 demonstrations), all {len({r['motion'] for r in sel})} "
             "motion(s), train metrics", ""]
    head = ["method", "K mode", "K"] + [label for _, label in SUMMARY_METRICS] + [
        "reach train [%]", "reach perturbed [%]", "far max / mean speed", "fit time [s]"]
    body = [[method, k_mode, _mean_cell(rs, "K")]
            + [_mean_cell(rs, f"{key}_train") for key, _ in SUMMARY_METRICS]
            + [_rate_cell(rs, "reach_train"), _rate_cell(rs, "reach_perturbed"),
               _mean_cell(rs, "far_max_rel"), _mean_cell(rs, "fit_time_s", digits=2)]
            for method, k_mode, rs in _groups(sel)]
    return lines + _table(head, body) + [""]


def summary_markdown(rows, meta) -> str:
    """The Markdown summary of the rows (see :func:`~drake_flowfield.bench.lasa.run_lasa_benchmark`)."""
    p = meta["protocol"]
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
        f"Methods: the free fits (independent, gmm, gated; K by BIC or fixed), GMR, and the "
        f"chained fits (chained-independent, chained-gated: dynamics='chained', "
        f"min_width='auto', K 'auto' or fixed). Target reaching: the rollout ends within "
        f"{p['reach_fraction']:g} of the motion's extent (largest range of the training "
        f"positions) of the target (the origin) with its speed below the stop speed; from the "
        f"test starts and from {p['n_perturbed']} perturbed starts per motion (training-"
        f"demonstration points at 5-95 % of their arc moved by up to {p['perturb_widths']:g} "
        f"x 5 % of the extent, the same points for every method); 'inside region': start "
        f"points where the gate is open (gated), the weights sum to at least "
        f"exp(-{p['region_radius']:g}²/2) (independent), or within {p['region_radius']:g} "
        f"Mahalanobis units of a component (gmm, GMR).",
        "",
    ]
    if p.get("from_positions"):
        windows = sorted({r["learned_from"] for r in rows if r.get("learned_from", "")
                          .startswith("positions")})
        lines += [
            "Velocities: the chained methods learned from the kept positions alone, in metres, "
            "through drake-flowfield learn's own code path (--dim 2, the velocities' smoothing "
            "chosen from the data: " + ", ".join(windows) + "); every error is against the "
            "recorded velocities [mm/s].",
            "",
        ]
    groups = [("26 single shapes (comparable to SEDS)", True)]
    if meta["n_motions"] > meta["n_single"]:
        groups.append(("all motions (26 single shapes + 4 Multi_Models)", None))
    for title, single in groups:
        sel = [r for r in rows if r["split"] == "4/3" and (single is None or r["single_shape"])]
        if sel:
            lines += _split_43_section(sel, title, single)
    sel = [r for r in rows if r["split"] == "7/0"]
    if sel:
        lines += _split_70_section(sel)
    return "\n".join(lines)


def plot_rollouts(plots, path, blocks_per_row: int = 3) -> Path:
    """Grid of rollouts over the demonstrations, the field's speed behind.

    One block of panels (one per method) per motion; the background is
    the commanded speed over the box twice the data's extent (the box of
    the far-field metric), white where the field is still; the dashed line
    is the 5-standard-deviation boundary of the mixture. Blue: the rollouts
    from the demonstrations' starts; orange, thin: those from the perturbed
    starts (dot: where each ends).
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the backend is the caller's)
    from matplotlib.colors import LinearSegmentedColormap, PowerNorm  # noqa: PLC0415

    plots = [p for p in plots if p]
    n = len(plots)
    methods = [m for m in METHODS if any(m in p["fields"] for p in plots)]   # a subset run
    n_methods = len(methods)
    blocks_per_row = max(1, min(blocks_per_row, 12 // n_methods))  # at most ~12 panels a row
    bpr = max(1, min(blocks_per_row, 1 if n <= 3 else 2 if n <= 8 else 3, n))
    n_rows = math.ceil(n / bpr)
    height = 2.05 * n_rows + 1.4  # [in]: panels, title above, colour bar below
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
        for j, method in enumerate(methods):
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
            for p in fd.get("perturbed", ()):
                ax.plot(p[:, 0], p[:, 1], color="tab:orange", lw=0.4, alpha=0.6)
                ax.plot(p[-1, 0], p[-1, 1], "o", color="tab:orange", ms=1.2)
            for p in fd["paths"]:
                ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.9, alpha=0.85)
                ax.plot(p[-1, 0], p[-1, 1], "o", color="tab:blue", ms=2.5)
            ax.plot(0, 0, "k*", ms=5)
            ax.set_xlim(fd["gx"][0], fd["gx"][-1])
            ax.set_ylim(fd["gy"][0], fd["gy"][-1])
            ax.set_aspect("equal", adjustable="box")
            ax.set_xticks([])
            ax.set_yticks([])
            label = f"{method}, K={fd['K']}" + (f" ({fd['k_mode']})" if "k_mode" in fd else "")
            ax.set_title(f"{pl['motion']}\n{label}" if j == 0 else f"\n{label}",
                         fontsize=7 if n_methods <= 4 else 6, loc="left")
    fig.subplots_adjust(left=0.01, right=0.99, top=1 - 0.7 / height, bottom=0.8 / height,
                        wspace=0.05, hspace=0.35)
    if image is not None:
        cax = fig.add_axes([0.2, 0.5 / height, 0.6, 0.1 / height])
        cb = fig.colorbar(image, cax=cax, orientation="horizontal")
        cb.set_label("commanded speed / mean demonstration speed (white: still). Black: training "
                     "demos; green: test demos; blue: rollouts (dot: end); orange: from perturbed "
                     "starts; purple dashed: 5σ boundary", fontsize=7)
        cb.ax.tick_params(labelsize=6)
    fig.suptitle("LASA rollouts (split 4/3, first seed; the K mode in each panel's title) over "
                 "the fields' speed", fontsize=9, y=1 - 0.15 / height, va="top")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
