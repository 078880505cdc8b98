"""Results pages: every measured number of the docs, written by the command that measured it.

A measuring command given ``--results DIR`` (``drake-flowfield demo``,
``drake-flowfield robustness``, ``drake-flowfield bench lasa``,
``python -m drake_flowfield.bench``) writes two files in ``DIR``:

- ``<kind>.json``: the result record, ``{"kind": ..., "provenance": ...,
  "data": ...}`` (the performance benchmarks keep the layout of
  ``python -m drake_flowfield.bench --json``, with ``kind`` and ``provenance``
  added at the top level). ``provenance`` holds the command line as typed,
  the package's version, the date (UTC) and the machine: its cores, platform,
  Python and the 1-, 5- and 15-minute load averages when the command started
  and when it ended.
- ``<kind>.md``: the page, rendered from the JSON by :func:`render` alone, so
  ``python -m drake_flowfield.results DIR`` re-renders every page from its file
  and ``--check`` says which page differs from its file (a test does it byte
  for byte).

Timings on a page are always stated with the load average they were taken under.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shlex
import sys
from pathlib import Path

__all__ = ["KINDS", "Provenance", "write_results", "render", "render_file", "render_dir",
           "main"]

#: The kinds of result, each with its page ``<kind>.md``.
KINDS = ("benchmarks", "lasa", "robustness", "demo")

_TITLES = {"benchmarks": "Performance benchmarks", "lasa": "LASA handwriting benchmark",
           "robustness": "Robustness campaign", "demo": "The demo's table"}


def _load() -> list:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:                     # pragma: no cover (not on every platform)
        return []


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:                     # pragma: no cover
        pass
    return platform.processor() or "unknown"


class Provenance:
    """Where a result comes from: start it before measuring, :meth:`finish` after.

    Parameters
    ----------
    argv : list of str
        The command line as the user typed it, program name first (e.g.
        ``["drake-flowfield", "demo", "--out", "out", "--results", "docs/results"]``).
    """

    def __init__(self, argv):
        from drake_flowfield import __version__

        now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
        self.record = {
            "command": shlex.join(str(a) for a in argv),
            "version": __version__,
            "date": now.isoformat().replace("+00:00", "Z"),
            "machine": {"cpus": os.cpu_count(), "cpu": _cpu_model(),
                        "platform": platform.platform(), "python": platform.python_version(),
                        "load_average_start": _load()},
        }

    def finish(self) -> dict:
        """The record, with the load averages at the end."""
        self.record["machine"]["load_average_end"] = _load()
        return self.record


def write_results(kind: str, data: dict, out_dir, provenance: Provenance) -> tuple:
    """Write ``out_dir/<kind>.json`` (the record) and ``out_dir/<kind>.md`` (its page).

    Returns
    -------
    (json_path, page_path) : tuple of Path
    """
    from drake_flowfield._files import atomic_write_text
    from drake_flowfield._validate import InputError

    if kind not in KINDS:
        raise InputError(f"kind: {kind!r} is not one of {', '.join(KINDS)}")
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise InputError(f"--results: {str(out_dir)!r} is not a folder")
    if kind == "benchmarks":
        record = {"kind": kind, "provenance": provenance.finish(), **data}
    else:
        record = {"kind": kind, "provenance": provenance.finish(), "data": data}
    text = json.dumps(record, indent=1) + "\n"
    json_path = atomic_write_text(out_dir / f"{kind}.json", text)
    page = atomic_write_text(out_dir / f"{kind}.md", render(json.loads(text), json_path.name))
    return json_path, page


# ------------------------------------------------------------------ rendering
def _header(record: dict, source: str) -> list:
    p = record.get("provenance") or {}
    m = p.get("machine", {})
    kind = record["kind"]

    def load(key):
        values = m.get(key) or []
        return " / ".join(f"{v:.2f}" for v in values) if values else "not recorded"

    return [
        f"# {_TITLES[kind]}",
        "",
        f"<!-- Rendered from {source} by `python -m drake_flowfield.results`; do not edit. -->",
        "",
        "| | |",
        "|---|---|",
        f"| command | `{p.get('command', 'not recorded')}` |",
        f"| drake_flowfield version | {p.get('version', 'not recorded')} |",
        f"| date (UTC) | {p.get('date', 'not recorded')} |",
        f"| machine | {m.get('cpus', '?')} cores ({m.get('cpu', '?')}), "
        f"{m.get('platform', '?')}, Python {m.get('python', '?')} |",
        f"| load average (1, 5, 15 min) at the start | {load('load_average_start')} |",
        f"| load average (1, 5, 15 min) at the end | {load('load_average_end')} |",
        "",
        "Timings depend on the load: the machine above was shared as its load averages "
        "say (on 2 cores, a load of 2 means both were busy).",
        "",
    ]


def _render_benchmarks(record: dict) -> list:
    from drake_flowfield.bench.perf import format_report

    lines = []
    if record.get("tiny"):
        lines += ["**A smoke run (`--tiny`): every size shrunk, the numbers mean little.** "
                  "Regenerate with `python -m drake_flowfield.bench --results docs/results` "
                  "on a quiet machine.", ""]
    step, loop = record["control_step_us"], record["closed_loop"]
    targets, met = record.get("targets", {}), record.get("targets_met", {})

    def verdict(key):
        return "met" if met.get(key) else "missed"

    rows = [
        ("control step, median [us]", f"{step['median']:.1f}",
         f"<= {targets.get('control_step_median_us', '?')}: {verdict('control_step_median_us')}"),
        ("control step, p99 [us]", f"{step['p99']:.1f}",
         f"<= {targets.get('control_step_p99_us', '?')}: {verdict('control_step_p99_us')}"),
        ("closed loop, wall / simulated time, torque loop 1 ms", f"{loop['rtf_1ms']:.3f}", ""),
        ("closed loop, wall / simulated time, torque loop 10 ms", f"{loop['rtf_10ms']:.3f}", ""),
        ("per step / the plant alone, 1 ms", f"{loop['plant_ratio_1ms']:.2f}",
         f"<= {targets.get('plant_ratio_1ms', '?')}: {verdict('plant_ratio_1ms')}"),
        ("per step / Drake's C++ InverseDynamicsController, 1 ms",
         f"{loop['cpp_ratio_1ms']:.2f}", "none"),
        ("field, points per second", f"{record['field_points_per_s']:.3g}", ""),
        ("field, x the per-point loop", f"{record['field_speedup_vs_loop']:.0f}",
         f">= {targets.get('field_speedup_vs_loop', '?')}: {verdict('field_speedup_vs_loop')}"),
        ("fit [s]", f"{record['fit_s']:.3f}", f"< {targets.get('fit_s', '?')}: "
                                              f"{verdict('fit_s')}"),
    ]
    lines += ["| benchmark | measured | target |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    kernels = "compiled (numba)" if record.get("compiled_kernels") else "uncompiled (numpy)"
    lines += ["", f"Kernels: {kernels}. The benchmarks' report, as the command printed it:",
              "", "```text", format_report(record), "```", ""]
    return lines


def _demote(markdown: str) -> str:
    """Every heading one level down, under the page's own title."""
    return "\n".join("#" + line if line.startswith("#") else line
                     for line in markdown.split("\n"))


def _render_lasa(record: dict) -> list:
    from drake_flowfield.bench.lasa_report import summary_markdown

    data = record["data"]
    meta = data["meta"]
    return [f"{meta['n_motions']} motions, seeds {', '.join(str(s) for s in meta['seeds'])}, "
            f"wall time {meta['wall_time_s']:.0f} s with {meta['jobs']} workers.", "",
            _demote(summary_markdown(data["rows"], meta)).rstrip("\n"), ""]


def _render_robustness(record: dict) -> list:
    from drake_flowfield.experiments.campaign import format_table

    data = record["data"]
    meta, summary = data["meta"], data["summary"]
    ok = sum(row["ok"] for w in summary.values() for s in w.values() for row in s.values())
    runs = sum(row["runs"] for w in summary.values() for s in w.values() for row in s.values())
    files = ", ".join(f"`{Path(f).name}`" for f in meta["skill_files"])
    bound = meta.get("max_speed_m_per_s")
    lines = [f"Skills {files}; `--n {meta['n']}`, `--seed {meta['seed']}`, "
             f"speed bound {bound:g} m/s (0: none), {meta['cases']} cases on "
             f"{meta['scheduler']}"
             + (f", wall time {meta['wall_time_s']:.0f} s" if "wall_time_s" in meta else "")
             + f". **{ok} of {runs} runs met their criteria.**", "",
             format_table(summary).rstrip("\n"), ""]
    return lines


def _render_demo(record: dict) -> list:
    from drake_flowfield.experiments.metrics import format_table
    from drake_flowfield.learning.flowfield import WEIGHTINGS

    data = record["data"]
    info = data.get("_info", {})
    schemes = [w for w in WEIGHTINGS if w in data]
    walls = info.get("wall_time_s", {})
    lines = [f"The stop-and-switch script under {', '.join(schemes)} weights; energy tank "
             f"{'on' if info.get('energy_tank', True) else 'off'}, speed bound "
             f"{info.get('max_speed_m_per_s', float('nan')):g} m/s (0: none), demonstrations "
             + ", ".join(f"{k}: {v}" for k, v in info.get("demonstrations", {}).items()) + ".",
             ""]
    if walls:
        lines += ["Simulation wall time per run [s]: "
                  + ", ".join(f"{w} {walls[w]:.1f}" for w in schemes if w in walls) + ".", ""]
    lines += ["```text", format_table({w: data[w] for w in schemes}), "```", ""]
    ratios = data.get("_ratios", {})
    if "effort_ratio_gmm_vs_independent" in ratios:
        lines += [f"Pulling away with gmm weights costs "
                  f"{ratios['effort_ratio_gmm_vs_independent']:.1f} times the hand's work of "
                  "independent weights.", ""]
    return lines


_RENDERERS = {"benchmarks": _render_benchmarks, "lasa": _render_lasa,
              "robustness": _render_robustness, "demo": _render_demo}


def render(record: dict, source: str = "its JSON file") -> str:
    """The Markdown page of a result record (``kind`` and ``provenance`` at its top level)."""
    kind = record.get("kind")
    if kind not in _RENDERERS:
        from drake_flowfield._validate import InputError

        raise InputError(f"results: unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    return "\n".join(_header(record, source) + _RENDERERS[kind](record)).rstrip("\n") + "\n"


def render_file(json_path) -> str:
    """The page of the result file ``json_path``."""
    json_path = Path(json_path)
    return render(json.loads(json_path.read_text(encoding="utf-8")), json_path.name)


def render_dir(results_dir, check: bool = False) -> list:
    """Render every ``<kind>.json`` of ``results_dir`` to ``<kind>.md``.

    With ``check`` nothing is written; returns the pages that differ from
    their files (otherwise the pages written).
    """
    from drake_flowfield._files import atomic_write_text

    out = []
    for kind in KINDS:
        source = Path(results_dir) / f"{kind}.json"
        if not source.is_file():
            continue
        page, text = source.with_suffix(".md"), render_file(source)
        if check:
            if not page.is_file() or page.read_text(encoding="utf-8") != text:
                out.append(page)
        else:
            out.append(atomic_write_text(page, text))
    return out


def main(argv=None) -> int:
    """``python -m drake_flowfield.results [--check] DIR``: re-render the results pages."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m drake_flowfield.results",
                                     description="Render every results page of DIR from its "
                                                 "JSON file.")
    parser.add_argument("dir", nargs="?", default="docs/results", help="default: docs/results")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a page differs from its file")
    args = parser.parse_args(argv)
    pages = render_dir(args.dir, check=args.check)
    for page in pages:
        print(f"{'differs' if args.check else 'wrote'}: {page}")
    return 1 if args.check and pages else 0


if __name__ == "__main__":
    sys.exit(main())
