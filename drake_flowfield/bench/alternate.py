"""Side by side: the control step of two source trees, in alternating processes.

Run as::

    python -m drake_flowfield.bench.alternate OLD_TREE NEW_TREE [--rounds 3] [--steps 10000]
        [--closed-loop] [--json FILE]

Each round runs :func:`drake_flowfield.bench.perf.bench_control_step` (one
field update, one source step and one controller update of the WAM, K = 18,
the letters field unbounded, 3 repeats of ``--steps`` steps) in a fresh
process for OLD_TREE, then for NEW_TREE (each tree's package first on the
path), so both see the same machine at nearly the same time. It prints the
median over the rounds of each tree's median and p99 with their ranges, the
torque checksums (equal when both trees command the same torques) and the
1-minute load average before and after, with the CPU's name.

With ``--closed-loop`` each round instead runs each tree's
:func:`~drake_flowfield.bench.perf.bench_closed_loop` (3 s simulated, one
repeat: the pooled letters field, a hand that grasps, pulls and releases, 1 ms
plant and controller) and prints the medians of its wall time per simulated
second, of the same plant alone fed the logged torques and hand force (a tree
whose benchmark has no such replay is divided by the other tree's plant alone
of the same round) and of Drake's C++ controller, with the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

_SNIPPET = (
    "import json, sys; from drake_flowfield.bench.perf import bench_control_step; "
    "r = bench_control_step(int(sys.argv[1]), repeats=3); "
    "print(json.dumps({k: r[k] for k in ('median', 'p99', 'tau_checksum')}))")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


_LOOP_SNIPPET = (
    "import json; from drake_flowfield.bench.perf import bench_closed_loop; "
    "r = bench_closed_loop(3.0, repeats=1); "
    "print(json.dumps({k: r.get(k) for k in ('rtf_1ms', 'plant_rtf', 'cpp_rtf')}))")


def _run(tree: Path, steps: int, snippet: str = _SNIPPET) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", snippet, str(steps)], env=env, check=True,
                         capture_output=True, text=True, cwd=str(tree))
    return json.loads(out.stdout.strip().splitlines()[-1])


def _closed_loop(args) -> int:
    """The ``--closed-loop`` rounds: each tree's closed loop, side by side."""
    load_before = os.getloadavg()[0]
    runs = {"old": [], "new": []}
    for _ in range(args.rounds):
        for key, tree in (("old", args.old), ("new", args.new)):
            runs[key].append(_run(tree.resolve(), 0, _LOOP_SNIPPET))
    load_after = os.getloadavg()[0]
    result = {"cpu": _cpu(), "cores": os.cpu_count(), "load_1min_before": load_before,
              "load_1min_after": load_after, "rounds": args.rounds,
              "trees": {"old": str(args.old), "new": str(args.new)}, "runs": runs}
    for key, other in (("old", "new"), ("new", "old")):
        plant = [r["plant_rtf"] if r["plant_rtf"] is not None else o["plant_rtf"]
                 for r, o in zip(runs[key], runs[other])]
        for name, values in (
                ("rtf_1ms", [r["rtf_1ms"] for r in runs[key]]),
                ("plant_ratio", [r["rtf_1ms"] / p for r, p in zip(runs[key], plant)]),
                ("cpp_ratio", [r["rtf_1ms"] / r["cpp_rtf"] for r in runs[key]])):
            result[f"{key}_{name}"] = {"median": float(np.median(values)),
                                       "min": float(min(values)), "max": float(max(values))}
        print(f"{key} ({result['trees'][key]}): " + ", ".join(
            f"{name} {result[f'{key}_{name}']['median']:.3f} "
            f"({result[f'{key}_{name}']['min']:.3f}-{result[f'{key}_{name}']['max']:.3f})"
            for name in ("rtf_1ms", "plant_ratio", "cpp_ratio")))
    print(f"{result['cpu']}, {result['cores']} cores, 1-minute load {load_before:.2f} before, "
          f"{load_after:.2f} after")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the first source tree (a checkout's top)")
    parser.add_argument("new", type=Path, help="the second source tree")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--closed-loop", action="store_true",
                        help="time the closed loop (and the plant alone) instead of the step")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    if args.closed_loop:
        return _closed_loop(args)
    load_before = os.getloadavg()[0]
    runs = {"old": [], "new": []}
    for _ in range(args.rounds):
        for key, tree in (("old", args.old), ("new", args.new)):
            runs[key].append(_run(tree.resolve(), args.steps))
    load_after = os.getloadavg()[0]
    result = {"cpu": _cpu(), "cores": os.cpu_count(), "load_1min_before": load_before,
              "load_1min_after": load_after, "rounds": args.rounds, "steps": args.steps,
              "trees": {"old": str(args.old), "new": str(args.new)}, "runs": runs}
    for key in ("old", "new"):
        for stat in ("median", "p99"):
            values = [r[stat] for r in runs[key]]
            result[f"{key}_{stat}_us"] = {"median": float(np.median(values)),
                                          "min": float(min(values)), "max": float(max(values))}
        result[f"{key}_checksum"] = sorted({round(r["tau_checksum"], 6) for r in runs[key]})
    for key in ("old", "new"):
        m, p = result[f"{key}_median_us"], result[f"{key}_p99_us"]
        print(f"{key} ({result['trees'][key]}): control step median {m['median']:.1f} us "
              f"({m['min']:.1f}-{m['max']:.1f}), p99 {p['median']:.1f} us "
              f"({p['min']:.1f}-{p['max']:.1f}); torque checksum {result[f'{key}_checksum']}")
    print(f"{result['cpu']}, {result['cores']} cores, 1-minute load {load_before:.2f} before, "
          f"{load_after:.2f} after")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
