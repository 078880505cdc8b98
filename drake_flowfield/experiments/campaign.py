"""Running the robustness campaign in parallel, and its table, figure and files.

:func:`run_campaign` runs :func:`~drake_flowfield.experiments.robustness.run_case`
for every case in local worker processes (each builds its own diagrams; a
worker is replaced after a few cases, since Python systems with periodic
events are not freed by the garbage collector in Drake 1.51) or on a running
Dask cluster (``scheduler="tcp://host:8786"``, the optional ``dask`` extra).
The runs without a hand that the push cases are measured against
(:func:`~drake_flowfield.experiments.robustness.run_undisturbed`) run first,
once per start, and travel with the push cases. The results are ordered by
case, so they are the same either way.
:func:`main_robustness` is the ``drake-flowfield robustness`` command.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path

import numpy as np

from drake_flowfield._files import atomic_write_text
from drake_flowfield._validate import InputError, integer
from drake_flowfield.experiments import robustness as R

__all__ = ["connect", "format_table", "main_robustness", "plot_campaign", "run_campaign", "summarize",
           "write_results"]

#: Cases a local worker process runs before it is replaced. Each case leaves about 4 MB
#: behind in the worker (Drake's diagrams of Python systems are not all freed: 265
#: objects and 3.5 MB of resident memory per release case, measured with gc.collect()
#: after each), so a worker is replaced after 64 cases (about 250 MB); a fresh one costs
#: about 1.4 s (the imports and the kernels read from numba's cache).
CASES_PER_WORKER = 64
#: The CSV's columns: (header, attribute, scale) [SI -> the header's unit].
_COLUMNS = (("index", "index", None), ("kind", "kind", None), ("weighting", "weighting", None),
            ("skill", "skill", None), ("label", "label", None), ("ok", "ok", None),
            ("end_error_mm", "end_error", 1e3), ("arc_passed", "arc_passed", 1.0),
            ("coverage", "coverage", 1.0), ("max_deviation_mm", "max_deviation", 1e3),
            ("mean_deviation_mm", "mean_deviation", 1e3), ("time_to_rest_s", "time_to_rest", 1.0),
            ("hold_displacement_mm", "hold_displacement", 1e3),
            ("recovery_distance_mm", "recovery_distance", 1e3))


def _progress_bar(total, desc):
    """A tqdm bar on a terminal, silent in a pipe."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", disable=None, leave=False)


def _run_case_args(args):
    return R.run_case(*args)


def _run_undisturbed_args(args):
    return R.run_undisturbed(*args)


def _undisturbed_cases(cases):
    """One case per distinct :func:`~drake_flowfield.experiments.robustness.undisturbed_key`:
    key -> case, in case order."""
    first = {}
    for c in cases:
        key = R.undisturbed_key(c)
        if key is not None:
            first.setdefault(key, c)
    return first


def _case_args(cases, data, undisturbed):
    return [(c, data[c.weighting], undisturbed.get(R.undisturbed_key(c))) for c in cases]


def _run_local(cases, data, jobs, bar):
    # multiprocessing.Pool, not ProcessPoolExecutor: the latter's max_tasks_per_child
    # hangs in Python 3.11.
    from multiprocessing import get_context

    results = []
    firsts = _undisturbed_cases(cases)
    with get_context("spawn").Pool(jobs, maxtasksperchild=CASES_PER_WORKER) as pool:
        # The runs without a hand that the push cases compare with, each once, first.
        paths = pool.map(_run_undisturbed_args, [(c, data[c.weighting]) for c in firsts.values()])
        undisturbed = dict(zip(firsts, paths))
        for result in pool.imap_unordered(_run_case_args, _case_args(cases, data, undisturbed)):
            results.append(result)
            bar.update(1)
    return results


def connect(scheduler: str):
    """A Dask client of the scheduler at ``scheduler``; InputError if there is none."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--scheduler: Dask is not installed; pip install "
                         "'drake_flowfield[dask]'") from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"--scheduler: cannot reach a Dask scheduler at {scheduler!r} "
                         f"({type(err).__name__}: {err})") from None


def _run_dask(cases, data, client, bar):
    from dask.distributed import as_completed

    results = []
    firsts = _undisturbed_cases(cases)
    paths = client.gather(client.map(R.run_undisturbed, list(firsts.values()),
                                     [data[c.weighting] for c in firsts.values()], pure=False))
    undisturbed = dict(zip(firsts, paths))
    args = _case_args(cases, data, undisturbed)
    if not args:
        return results
    futures = client.map(R.run_case, *zip(*args), pure=False)
    for future in as_completed(futures):
        results.append(future.result())
        bar.update(1)
    return results


def run_campaign(cases, pooled: dict, *, jobs: int = 2, client=None,
                 progress=True) -> list:
    """Run every case; the results in case order.

    Parameters
    ----------
    cases : list of Case
    pooled : dict of str -> FlowField
        The pooled skills per scheme (:func:`~drake_flowfield.experiments.robustness.pool_by_scheme`).
    jobs : int
        Local worker processes (1: in this process).
    client : dask.distributed.Client, optional
        Run on its cluster (see :func:`connect`) instead of local processes.
    progress : bool
        A progress bar on a terminal.

    Returns
    -------
    list of CaseResult
    """
    jobs = integer(jobs, "jobs", 1)
    data = {w: f.to_dict() for w, f in pooled.items()}
    bar = _progress_bar(len(cases), "robustness") if progress else None

    class _Quiet:
        def update(self, n):
            pass

        def close(self):
            pass

    bar = bar or _Quiet()
    try:
        if client is not None:
            results = _run_dask(cases, data, client, bar)
        elif jobs == 1:
            results = []
            for args in _case_args(cases, data, {}):   # each undisturbed run once, as it comes
                results.append(R.run_case(*args))
                bar.update(1)
        else:
            results = _run_local(cases, data, jobs, bar)
    finally:
        bar.close()
    return sorted(results, key=lambda r: r.index)


# ------------------------------------------------------------------ reports
def _finite(values):
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    return v if v.size else np.array([math.nan])


def summarize(results) -> dict:
    """Per scheme, skill and kind: runs, finished, and the medians and maxima of the measures.

    Returns
    -------
    dict
        ``{weighting: {skill: {kind: {...}}}}`` with ``runs``, ``ok``,
        ``completion``, ``end_error_mm``, ``time_to_rest_s``,
        ``max_deviation_mm`` (each ``[median, max]``).
    """
    out = {}
    for r in results:
        out.setdefault(r.weighting, {}).setdefault(r.skill, {}).setdefault(r.kind, []).append(r)
    table = {}
    for w, skills in out.items():
        for skill, kinds in skills.items():
            for kind, rs in kinds.items():
                def stat(attr, scale=1.0):
                    v = _finite([getattr(r, attr) * scale for r in rs])
                    return [float(np.median(v)), float(np.max(v))]
                table.setdefault(w, {}).setdefault(skill, {})[kind] = {
                    "runs": len(rs), "ok": sum(r.ok for r in rs),
                    "completion": sum(r.ok for r in rs) / len(rs),
                    "end_error_mm": stat("end_error", 1e3),
                    "time_to_rest_s": stat("time_to_rest"),
                    "max_deviation_mm": stat("max_deviation", 1e3)}
    return table


def format_table(summary: dict) -> str:
    """The summary as a Markdown table (one row per scheme, skill and kind)."""
    lines = ["| scheme | skill | case | passed | end error [mm] median / max | "
             "time to rest [s] median / max | max deviation [mm] median / max |",
             "|---|---|---|---|---|---|---|"]
    for w in sorted(summary):
        for skill in sorted(summary[w]):
            for kind in R.KINDS:
                row = summary[w][skill].get(kind)
                if row is None:
                    continue
                e, t, d = row["end_error_mm"], row["time_to_rest_s"], row["max_deviation_mm"]
                lines.append(f"| {w} | {skill} | {kind} | {row['ok']}/{row['runs']} | "
                             f"{e[0]:.1f} / {e[1]:.1f} | {t[0]:.1f} / {t[1]:.1f} | "
                             f"{d[0]:.1f} / {d[1]:.1f} |")
    return "\n".join(lines) + "\n"


def plot_campaign(results, pooled: dict, path):
    """Every run's tip path over the skills' reference paths (front view), per scheme.

    Green: finished (or stopped as it should); red: not.
    """
    import matplotlib.pyplot as plt

    schemes = sorted(pooled)
    fig, axes = plt.subplots(len(schemes), 1, figsize=(9, 4.2 * len(schemes)), squeeze=False)
    for ax, w in zip(axes[:, 0], schemes):
        field = pooled[w]
        for i, name in enumerate(field.skill_names_):
            ref = field.reference_paths_[i]
            ax.plot(-ref[:, 1] * 1e3, ref[:, 2] * 1e3, "k-", lw=2.5, alpha=0.35,
                    label="reference paths" if i == 0 else None)
            ax.annotate(name, (-ref[0, 1] * 1e3, ref[0, 2] * 1e3), fontsize=12)
        for r in (r for r in results if r.weighting == w):
            ax.plot(-r.path[:, 1] * 1e3, r.path[:, 2] * 1e3, lw=0.6,
                    color="tab:green" if r.ok else "tab:red", alpha=0.8 if not r.ok else 0.4)
        n_ok = sum(r.ok for r in results if r.weighting == w)
        n = sum(1 for r in results if r.weighting == w)
        ax.set_title(f"{w} weights: {n_ok} of {n} runs met their criteria (red: not)")
        ax.set_xlabel("-y [mm] (the board's horizontal, as seen from the arm)")
        ax.set_ylabel("z [mm]")
        ax.set_aspect("equal")
        ax.legend(loc="lower right")
    fig.tight_layout()
    from drake_flowfield._files import atomic_path

    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def write_results(out: Path, results, pooled: dict, meta: dict) -> dict:
    """``robustness.csv``, ``robustness.md``, ``robustness.png`` and ``summary.json`` in ``out``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([h for h, _, _ in _COLUMNS])
    for r in results:
        row = []
        for _, attr, scale in _COLUMNS:
            v = getattr(r, attr)
            row.append(v if scale is None else ("" if math.isnan(v) else f"{v * scale:.4g}"))
        writer.writerow(row)
    atomic_write_text(out / "robustness.csv", buf.getvalue())
    summary = summarize(results)
    atomic_write_text(out / "robustness.md", format_table(summary))
    atomic_write_text(out / "summary.json", json.dumps({"meta": meta, "summary": summary},
                                                       indent=1))
    plot_campaign(results, pooled, out / "robustness.png")
    return summary


def main_robustness(skill_files, n: int, out, *, jobs: int = 2, scheduler: str = "",
                    seed: int = 0, kinds=R.KINDS, max_speed: float = R.DEFAULT_MAX_SPEED,
                    prepare_out=Path, record=None) -> int:
    """``drake-flowfield robustness SKILLS... --n N --out DIR``: run, print, write.

    ``record`` (a dict), if given, is filled with what ``summary.json`` holds
    (for the results page, :mod:`drake_flowfield.results`).

    Everything is checked (the skill files, ``n``, ``jobs``, the scheduler)
    before ``prepare_out(out)`` makes the output folder, so a bad command
    leaves nothing behind.
    """
    from drake_flowfield.learning.flowfield import FlowField

    n = integer(n, "--n", 1)
    jobs = integer(jobs, "--jobs", 1)
    fields = {str(p): FlowField.load(p) for p in skill_files}
    if not fields:
        raise InputError("SKILLS: give at least one skill file")
    R.check_skills(fields)
    pooled = R.pool_by_scheme(fields)
    cases = R.make_cases(pooled, n, seed, kinds, max_speed=max_speed)
    client = connect(scheduler) if scheduler else None
    t0 = time.perf_counter()
    try:
        out = Path(prepare_out(out))
        results = run_campaign(cases, pooled, jobs=jobs, client=client)
    finally:
        if client is not None:
            client.close()
    meta = {"skill_files": [str(p) for p in skill_files], "n": n, "seed": seed,
            "max_speed_m_per_s": cases[0].max_speed if cases else max_speed,
            "cases": len(cases), "scheduler": scheduler or f"{jobs} local processes",
            "wall_time_s": time.perf_counter() - t0}
    summary = write_results(out, results, pooled, meta)
    if record is not None:
        record.update({"meta": meta, "summary": summary})
    print(format_table(summary))
    failed = [r for r in results if not r.ok]
    print(f"{len(results) - len(failed)} of {len(results)} runs met their criteria; "
          f"outputs in {out}")
    return 0
