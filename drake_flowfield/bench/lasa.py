"""The LASA handwriting benchmark: every weighting scheme, free and chained, and GMR side by side.

Run as ``drake-flowfield bench lasa --out DIR`` (or :func:`main`), or from
Python with :func:`run_lasa_benchmark`.

Protocol (that of the LPV-DS evaluation, nbfigueroa/ds-opt,
``evaluation-scripts/evaluate_LPVDS.m``, sibling of its ``evaluate_SEDS.m``;
the settings are :class:`~drake_flowfield.bench.lasa_protocol.Protocol`):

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
  training data: there it has converged (a field converging at a rate of
  1/s is then within 1 % of a second's travel of its attractor), or stalled. Rollouts are integrated for all start points at once;
* methods (:data:`~drake_flowfield.bench.lasa_protocol.METHODS`): the
  paper's free local systems under independent, gmm and gated weights,
  GMR, and the chained fit (``FlowField(K, weighting, dynamics="chained",
  min_width="auto").fit(X, Xdot, groups=...)``, the demonstration of each
  training sample as ``groups``) under independent and gated weights,
  ``chained-independent`` and ``chained-gated`` (``learn``'s default);
* number of components: by BIC in 1..15 (``est_options.maxK = 15`` of the
  script) for the free fits and GMR, at a fixed K (8 by default) for every
  method, and ``"auto"`` for the chained methods (their own rule, one
  component per 0.3 lookahead distances of arc, ``learn``'s default; they
  have no BIC mode). The BIC search of the flow field
  is run once per (motion, split, seed) on the position mixture, which all
  three free schemes share (the weights do not enter EM), on every 2nd training
  sample (the script's ``discover_local_models(Xi_ref_train(:,
  1:sample:end))``), and the chosen K is then fitted on all training
  samples for each scheme; GMR searches K on its joint mixture likewise;
* seeds: the EM initialisation seed; the spread over seeds is reported;
* safety: :func:`~drake_flowfield.bench.metrics.far_field_speed` on a
  101 x 101 grid over a box twice the training data's extent, points more
  than 5 Mahalanobis units from every component (for the chained fits, of
  their covariances widened to the minimum width);
* target reaching (:func:`~drake_flowfield.bench.metrics.reaches_target`):
  a rollout reaches the target, the mean of the training demonstrations'
  last positions (the origin on LASA), when it ends within
  ``reach_fraction`` (3 %) of the motion's extent (the largest range of the
  training positions) of it, with the field's speed there below the stop
  speed above (at rest). Rates from the train and test starts above, and
  from ``n_perturbed`` (30) start points per motion and split
  (:func:`~drake_flowfield.bench.lasa_protocol.perturbed_starts`): points of
  the training demonstrations at uniform 5-95 % of their arc length, moved by
  up to twice the chained fits' minimum width (``perturb_widths`` x 5 % of the
  extent) in a uniform direction, uniform over that disc; the same points for
  every method and seed. The rates restricted to the start points inside each
  method's region (:func:`~drake_flowfield.bench.metrics.in_region`: gate
  open for gated weights, weight sum at least ``exp(-5**2 / 2)`` for
  independent weights, within 5 Mahalanobis units of a component for gmm and
  GMR) are reported too.

Outputs in ``out_dir``: ``results.csv`` (one row per motion x method x K
mode x split x seed, the reaching rates and counts included),
``summary.md`` (mean +- std over motions, with the SEDS numbers of the
LPV-DS authors beside ours, which have no reaching rates, and the reaching
counts pooled over motions and seeds) and ``rollouts.png``
(:mod:`drake_flowfield.bench.lasa_report`). No Drake import.

Command line: ``--methods`` and ``--k-modes`` run a subset (e.g.
``--methods chained-gated gated --k-modes auto bic``).
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

from drake_flowfield._validate import InputError, OneLineArgumentParser, integer, jobs_argument
from drake_flowfield.bench import metrics as M
from drake_flowfield.bench.lasa_protocol import (
    CHAINED_METHODS,
    K_MODES,
    METHODS,
    QUICK_MOTIONS,
    SPLITS,
    Protocol,
    fit_from_positions,
    fit_method,
    kept_demonstrations,
    method_k_modes,
    perturbed_starts,
    rollout_batch,
)
from drake_flowfield.bench.lasa_report import plot_rollouts, summary_markdown, write_csv
from drake_flowfield.data.lasa import (
    LASA_EXTRA_HINT,
    lasa_available,
    lasa_motion_names,
    lasa_single_shape_names,
    load_lasa_motion,
)
from drake_flowfield.learning.chain import auto_min_width
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.gmr import GMRField

__all__ = ["build_parser", "evaluate_motion", "main", "run_lasa_benchmark"]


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


def _choose_k(X, Xdot, seed, methods, protocol):
    """K by BIC for the flow fields (once: the schemes share the position mixture) and GMR.

    As the script's ``discover_local_models(Xi_ref_train(:, 1:sample:end), ...)``,
    the search sees every ``protocol.bic_step``-th training sample.

    Returns
    -------
    chosen, search_time : dict of {"ff", "gmr"} -> int, float [s]
    """
    Xs, Xdots = X[::protocol.bic_step], Xdot[::protocol.bic_step]
    searches = {}
    if any(m not in CHAINED_METHODS and m != "gmr" for m in methods):
        searches["ff"] = lambda: FlowField(n_components="bic", weighting="gmm", random_state=seed,
                                           max_components=protocol.max_components)
    if "gmr" in methods:
        searches["gmr"] = lambda: GMRField(n_components="bic", random_state=seed,
                                           max_components=protocol.max_components)
    chosen, search_time = {}, {}
    for family, make in searches.items():
        t = time.perf_counter()
        chosen[family] = make().fit(Xs, Xdots).n_components_
        search_time[family] = time.perf_counter() - t
    return chosen, search_time


def _rate(flags):
    """The fraction of True in ``flags``; "" (an empty cell) when there are none."""
    return float(np.mean(flags)) if len(flags) else ""


def _reaching(model, paths, starts, reach, protocol):
    """Reaching rate, fraction inside the region, rate inside it, and the counts.

    Parameters
    ----------
    model : fitted field
    paths : list of array, shape (n_i, 2)
        Rollouts from ``starts``.
    starts : array, shape (n, 2)
    reach : dict
        ``target`` (2,), ``tolerance`` [mm], ``stop_speed`` [mm/s].
    protocol : Protocol

    Returns
    -------
    rate, inside_fraction, rate_inside : float or ""
    n, n_inside : int
    """
    if not len(paths):
        return "", "", "", 0, 0
    reached = M.reaches_target(model, paths, reach["target"], reach["tolerance"],
                               reach["stop_speed"])
    inside = M.in_region(model, starts, protocol.region_radius)
    return (_rate(reached), _rate(inside), _rate(reached[inside]), len(reached),
            int(inside.sum()))


def _evaluate_model(model, X, Xdot, test_data, paths, refs, train, test, protocol, mean_speed,
                    starts, reach):
    """The metrics of one fitted model: velocities, rollouts (train and test), far field,
    target reaching (``paths`` and ``starts``: the demonstrations' starts, then the
    perturbed starts)."""
    far = M.far_field_speed(model, X, protocol.far_threshold, protocol.far_grid)
    dtw_tr, sea_tr, end_tr, steps_tr = _path_metrics(
        [paths[i] for i in train], [refs[i] for i in train])
    V = model.velocity(X)
    row = {
        "rmse_train": M.velocity_rmse(V, Xdot),
        "edot_train": M.direction_error(V, Xdot),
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
    n_demo = len(refs)
    reach_train = _reaching(model, [paths[i] for i in train], starts[train], reach, protocol)
    reach_test = _reaching(model, [paths[i] for i in test], starts[test], reach, protocol)
    reach_pert = _reaching(model, paths[n_demo:], starts[n_demo:], reach, protocol)
    for part, vals in (("train", reach_train), ("test", reach_test), ("perturbed", reach_pert)):
        rate, inside, rate_inside, n, n_inside = vals
        row.update({f"reach_{part}": rate, f"inside_{part}": inside,
                    f"reach_{part}_inside": rate_inside, f"n_{part}": n,
                    f"n_{part}_inside": n_inside})
    if test:
        Xt, Xdt = test_data
        Vt = model.velocity(Xt)
        dtw_te, sea_te, end_te, steps_te = _path_metrics(
            [paths[i] for i in test], [refs[i] for i in test])
        row.update(rmse_test=M.velocity_rmse(Vt, Xdt), edot_test=M.direction_error(Vt, Xdt),
                   dtw_test=dtw_te, sea_test=sea_te, endpoint_test=end_te,
                   rollout_steps_test=steps_te)
    return row


def _plot_mode(method, k_modes):
    """The K mode a method is drawn in: ``"auto"`` for the chained methods (``learn``'s
    default), else ``"fixed"``, else its first mode in ``k_modes``."""
    modes = [m for m in method_k_modes(method) if m in k_modes]
    for preferred in ("auto", "fixed"):
        if preferred in modes:
            return preferred
    return modes[0] if modes else None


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
        Subsets of :data:`METHODS`, :data:`K_MODES`, :data:`SPLITS`; each
        method runs in the modes of ``k_modes`` it has
        (:func:`~drake_flowfield.bench.lasa_protocol.method_k_modes`).
    protocol : Protocol
    with_plot : bool
        Also return what :func:`~drake_flowfield.bench.lasa_report.plot_rollouts`
        draws (first seed, the first split; each method at fixed K, the
        chained ones at K auto).

    Returns
    -------
    result : dict
        ``rows`` (list of dict, one per method x K mode x split x seed) and,
        if ``with_plot``, ``plot``.
    """
    motion = load_lasa_motion(name)
    demos = kept_demonstrations(motion, protocol.sample_step)
    kept_times = [t[::protocol.sample_step] for t in motion.times]
    s0 = protocol.start_index
    x0_all = np.array([p[s0] for p, _ in demos])
    refs = [p[s0:] for p, _ in demos]
    rows, plot = [], None
    for split in splits:
        n_train = SPLITS[split]
        train, test = list(range(n_train)), list(range(n_train, len(demos)))
        X = np.vstack([demos[i][0] for i in train])
        Xdot = np.vstack([demos[i][1] for i in train])
        groups = np.concatenate([np.full(len(demos[i][0]), i) for i in train])
        mean_speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        test_data = (np.vstack([demos[i][0] for i in test]),
                     np.vstack([demos[i][1] for i in test])) if test else None
        stop_speed = protocol.stop_speed_fraction * mean_speed
        reach = {"target": np.mean([demos[i][0][-1] for i in train], axis=0),
                 "tolerance": protocol.reach_fraction * M.data_extent(X),
                 "stop_speed": stop_speed}
        starts = np.vstack([x0_all, perturbed_starts(
            [demos[i][0] for i in train], protocol.n_perturbed,
            protocol.perturb_widths * auto_min_width(X), seed=protocol.perturb_seed)])
        for seed in seeds:
            chosen, search_time = (_choose_k(X, Xdot, seed, methods, protocol)
                                   if "bic" in k_modes else ({}, {}))
            for k_mode in k_modes:
                for method in methods:
                    if k_mode not in method_k_modes(method):
                        continue
                    fam = "gmr" if method == "gmr" else "ff"
                    k = {"bic": chosen.get(fam), "auto": "auto", "fixed": fixed_k}[k_mode]
                    t = time.perf_counter()
                    learned_from = "recorded velocities"
                    if protocol.from_positions and method in CHAINED_METHODS:
                        model, smoothing = fit_from_positions(
                            method, [demos[i][0] for i in train], [kept_times[i] for i in train],
                            k, seed)
                        learned_from = f"positions (window {smoothing.window})"
                    else:
                        model = fit_method(method, X, Xdot, k, seed, protocol.max_components,
                                           groups=groups)
                    fit_time = time.perf_counter() - t
                    paths = rollout_batch(model, starts, protocol.dt, protocol.max_steps,
                                          stop_speed)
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
                        "learned_from": learned_from,
                    }
                    row.update(_evaluate_model(model, X, Xdot, test_data, paths, refs, train,
                                               test, protocol, mean_speed, starts, reach))
                    rows.append(row)
                    if (with_plot and split == splits[0] and seed == seeds[0]
                            and k_mode == _plot_mode(method, k_modes)):
                        if plot is None:
                            plot = {"motion": name, "split": split,
                                    "demos": [p for p, _ in demos], "n_train": n_train,
                                    "fields": {}}
                        gx, gy, speed, rmin = _speed_grid(model, X)
                        plot["fields"][method] = {
                            "K": int(model.n_components_), "k_mode": k_mode,
                            "paths": paths[:len(demos)], "perturbed": paths[len(demos):],
                            "gx": gx, "gy": gy, "speed": speed, "rmin": rmin,
                            "mean_speed": mean_speed}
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
        Subsets of :data:`METHODS`, :data:`K_MODES`, :data:`SPLITS` (each
        method runs in the modes it has; at least one must run).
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
        raise InputError("motions: empty list")
    known = set(lasa_motion_names())
    for n in names:
        if n not in known:
            load_lasa_motion(n)  # raises the loader's error, with close matches
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise InputError("seeds: need at least one seed")
    if quick:
        seeds = seeds[:1]
    jobs = integer(jobs, "jobs", 1)
    fixed_k = integer(fixed_k, "fixed_k", 1)
    for arg, vals, allowed in (("methods", methods, METHODS), ("k_modes", k_modes, K_MODES),
                               ("splits", splits, tuple(SPLITS))):
        bad = [v for v in vals if v not in allowed]
        if bad or not vals:
            raise InputError(f"{arg}: expected a non-empty subset of {allowed}, got {tuple(vals)}")
    if not any(m in k_modes for method in methods for m in method_k_modes(method)):
        raise InputError(f"k_modes: none of the methods {tuple(methods)} runs in K modes "
                         f"{tuple(k_modes)} (the chained methods run in 'auto' and 'fixed', "
                         "the others in 'bic' and 'fixed')")
    if not lasa_available():
        raise ImportError(LASA_EXTRA_HINT)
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
    from drake_flowfield.experiments._jobs import progress_bar

    bar = progress_bar(len(tasks), "LASA", "task") if verbose else None
    try:
        for name, seed, res in iterator:
            results[name, seed] = res
            if bar is not None:
                bar.set_postfix_str(f"{name} seed {seed}: {res['time_s']:.1f} s")
                bar.update()
    finally:
        if bar is not None:
            bar.close()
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
            "summary": summary, "meta": meta}


def build_parser():
    """The parser of ``drake-flowfield bench lasa``."""
    p = OneLineArgumentParser(prog="drake-flowfield bench lasa",
                                description="LASA handwriting benchmark of the flow-field schemes (free and "
                                            "chained local systems) and GMR.")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--quick", action="store_true", help=f"{len(QUICK_MOTIONS)} motions, 1 seed")
    p.add_argument("--motions", nargs="+", metavar="NAME",
                   help="LASA motion names (comma- or space-separated); default all 30")
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="number of seeds 0..N-1 (default 3)")
    p.add_argument("--jobs", type=jobs_argument, default=2, metavar="N",
                   help="worker processes (default 2)")
    p.add_argument("--fixed-k", type=int, default=8, metavar="K", help="K of the fixed mode (default 8)")
    p.add_argument("--methods", nargs="+", metavar="NAME", dest="methods",
                   help=f"methods (comma- or space-separated); default all: {', '.join(METHODS)}")
    p.add_argument("--k-modes", nargs="+", metavar="MODE", dest="k_modes",
                   help=f"K modes (comma- or space-separated); default all: {', '.join(K_MODES)}")
    p.add_argument("--from-positions", action="store_true",
                   help="the chained methods learn from the kept positions alone, in metres, "
                        "through drake-flowfield learn's own code path (--dim 2, the velocities' "
                        "smoothing chosen from the data), scored against the recorded "
                        "velocities; default methods chained-gated, K auto, split 4/3")
    p.add_argument("--results", type=Path, metavar="DIR", default=None,
                   help="also write the result record DIR/lasa.json, with this command line, "
                        "the version, the machine, its load and the date, and its page "
                        "DIR/lasa.md (e.g. docs/results)")
    return p


def _parse(argv):
    return build_parser().parse_args(argv)


def _listed(items):
    """Comma- or space-separated command-line items as one list (None stays None)."""
    return None if not items else [m for item in items for m in item.split(",") if m]


def main(argv: list[str] | None = None, command=None) -> int:
    """Command-line entry: ``drake-flowfield bench lasa --out DIR [...]``.

    ``command`` is the command line as typed, for the results record (default:
    ``python -m drake_flowfield.bench.lasa`` and ``argv``).

    Returns
    -------
    status : int
        0 on success, 2 on bad arguments or a missing data extra (one line
        ``drake-flowfield: error: ...``). Any other error propagates.
    """
    from drake_flowfield.results import Provenance, write_results

    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parse(argv)
    provenance = Provenance(command or ["python", "-m", "drake_flowfield.bench.lasa", *argv])
    if args.results is not None and not args.results.is_dir():
        print(f"drake-flowfield: error: --results: {str(args.results)!r} is not a folder",
              file=sys.stderr)
        return 2
    motions, methods, k_modes = _listed(args.motions), _listed(args.methods), _listed(args.k_modes)
    methods = [m.lower() for m in methods] if methods else methods      # case-insensitive
    k_modes = [m.lower() for m in k_modes] if k_modes else k_modes
    extra = {}
    if args.from_positions:
        methods = methods or ["chained-gated"]
        k_modes = k_modes or ["auto"]
        extra = {"splits": ("4/3",), "protocol": Protocol(from_positions=True)}
    try:
        if args.seeds < 1:
            raise InputError("--seeds: need at least 1")
        if args.from_positions and not set(methods) <= set(CHAINED_METHODS):
            raise InputError(f"--methods: with --from-positions only the chained methods "
                             f"({', '.join(CHAINED_METHODS)}) learn from positions")
        res = run_lasa_benchmark(args.out, motions=motions, seeds=tuple(range(args.seeds)),
                                 quick=args.quick, jobs=args.jobs, fixed_k=args.fixed_k,
                                 methods=methods or METHODS, k_modes=k_modes or K_MODES,
                                 verbose=True, **extra)
    except ImportError as err:
        if lasa_available():
            raise                         # not the missing extra: a bug
        print(f"drake-flowfield: error: {err}", file=sys.stderr)
        return 2
    except InputError as err:
        print(f"drake-flowfield: error: {err}", file=sys.stderr)
        return 2
    print(res["summary"])
    if args.results is not None:
        _, page = write_results("lasa", {"meta": res["meta"], "rows": res["rows"]}, args.results,
                                provenance)
        print(f"wrote {page}")
    print(f"wrote {', '.join(str(p) for p in res['paths'].values())} in {res['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    import matplotlib

    matplotlib.use("Agg")  # the command draws to files only
    sys.exit(main())
