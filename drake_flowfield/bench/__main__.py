"""``python -m drake_flowfield.bench``: the performance benchmarks.

Usage::

    python -m drake_flowfield.bench --json perf.json        # full sizes
    python -m drake_flowfield.bench --json perf.json --tiny # every size shrunk (a smoke run)
    python -m drake_flowfield.bench --results docs/results  # benchmarks.json and its page

Prints one line per benchmark against its target and writes every number
(medians with min and max, ratios measured side by side) to the JSON file.
The LASA benchmark is ``drake-flowfield bench lasa --out DIR``; where a control step's
time goes, ``python -m drake_flowfield.bench.breakdown``; what Python systems cost the
closed loop when they do nothing, ``python -m drake_flowfield.bench.floor``.
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m drake_flowfield.bench``."""
    parser = argparse.ArgumentParser(
        prog="python -m drake_flowfield.bench",
        description="Performance benchmarks: control step, closed loop against Drake's C++ "
                    "controller, field evaluation, fitting.")
    parser.add_argument("--json", metavar="FILE", help="results file to write")
    parser.add_argument("--results", metavar="DIR",
                        help="also write DIR/benchmarks.json and its page DIR/benchmarks.md "
                             "(drake_flowfield.results)")
    parser.add_argument("--tiny", action="store_true",
                        help="shrink every size (a smoke run; the numbers mean little)")
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    from pathlib import Path

    from drake_flowfield._validate import InputError
    from drake_flowfield.bench.perf import format_report, run_perf_benchmarks, write_json
    from drake_flowfield.results import Provenance, write_results

    if not args.json and not args.results:
        parser.error("give --json FILE, --results DIR or both")
    if args.results and not Path(args.results).is_dir():
        print(f"python -m drake_flowfield.bench: error: --results: {args.results!r} is not a "
              "folder", file=sys.stderr)
        return 2
    path = Path(args.json or Path(args.results) / "benchmarks.json")
    if path.is_dir() or not path.parent.is_dir():
        print(f"python -m drake_flowfield.bench: error: --json: cannot write {str(path)!r} "
              f"({'a folder' if path.is_dir() else 'its folder does not exist'})",
              file=sys.stderr)
        return 2
    provenance = Provenance(["python", "-m", "drake_flowfield.bench", *argv])
    result = run_perf_benchmarks(tiny=args.tiny,
                                 progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    result = {"kind": "benchmarks", "provenance": provenance.finish(), **result}
    try:
        if args.json:
            write_json(result, path)
        if args.results:
            path, page = write_results("benchmarks", result, args.results, provenance)
            print(f"wrote {page}")
    except (InputError, PermissionError) as err:
        print(f"python -m drake_flowfield.bench: error: {err}", file=sys.stderr)
        return 2
    print(format_report(result))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
