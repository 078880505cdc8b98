"""Torque smoothness in the demo's pull: the stop-and-switch run logged every 1 ms
===============================================================================

    python examples/pull_torque.py DEMO_DIR [--weightings independent gated gmm]
                                   [--max-speed 0] [--until 7.0] [--json FILE]

DEMO_DIR is what ``drake-flowfield demo --out DEMO_DIR`` wrote (its skill and
demonstration files). For each scheme it runs the demo's scenario
(``examples/stop_and_switch.yaml``) up to ``--until`` [s] with the run logged
every 1 ms, and prints the RMS of the second difference of every joint
torque over the first grasp (its first and last 50 ms left out) [N m], the
measure of docs/method.md, section 11 (the README's torque rows).
``--max-speed`` replaces the scenario's bound on the commanded speed, 0.25 m/s [m/s]
(0: unbounded, as the paper ran it).
"""

import argparse
import json

import numpy as np

from drake_flowfield.experiments import runs
from drake_flowfield.experiments.demo import demo_scenario
from drake_flowfield.learning.flowfield import FlowField


def pull_torque(demo_dir, weighting, max_speed=None, until=7.0) -> dict:
    """The RMS second difference (7,) [N m] of the joint torques in the first grasp, under
    the scenario's speed bound or ``max_speed`` [m/s] (0: unbounded)."""
    cfg = demo_scenario(weighting, max_speed=max_speed)
    g = cfg.grasps[0]
    cfg.duration = max(float(until), g.t_end)
    demos = {}
    for name in "AB":
        with np.load(f"{demo_dir}/demos_{name}.npz") as d:
            demos[name] = [d[k] for k in sorted(d.files) if k.startswith("demo_")]
    skills = {name: FlowField.load(f"{demo_dir}/skill_{name}_{weighting}.json") for name in "AB"}
    period, runs.LOG_PERIOD = runs.LOG_PERIOD, 1e-3
    try:
        logs, _, _ = runs.run_scenario(cfg, skills, demos)
    finally:
        runs.LOG_PERIOD = period
    t = np.asarray(logs["t"]).reshape(-1)
    i0, i1 = np.searchsorted(t, g.t_start + 0.05), np.searchsorted(t, g.t_end - 0.05)
    tau = np.asarray(logs["tau"])[i0:i1]
    d2 = np.sqrt(np.mean(np.diff(tau, 2, axis=0) ** 2, axis=0))
    return {"weighting": weighting, "max_speed_m_per_s": cfg.max_speed,
            "grasp_s": [g.t_start, g.t_end], "rms_second_difference_N_m": d2.tolist(),
            "worst_joint": int(np.argmax(d2)) + 1, "worst_N_m": float(d2.max()),
            "commanded_speed_max_m_per_s": float(
                np.linalg.norm(logs["v_WT_desired"][i0:i1], axis=1).max())}


def main(argv=None):
    p = argparse.ArgumentParser(description=(__doc__ or "").partition("\n")[0])
    p.add_argument("demo_dir")
    p.add_argument("--weightings", nargs="+", default=["independent", "gated", "gmm"])
    p.add_argument("--max-speed", type=float, default=None,
                   help="[m/s] (default: the scenario's 0.25; 0: unbounded)")
    p.add_argument("--until", type=float, default=7.0)
    p.add_argument("--json", default="", help="also write the results to this file")
    args = p.parse_args(argv)
    out = [pull_torque(args.demo_dir, w, args.max_speed, args.until) for w in args.weightings]
    for r in out:
        print(f"{r['weighting']}: RMS second difference of the joint torques "
              f"{np.round(r['rms_second_difference_N_m'], 3)} N m, worst J{r['worst_joint']} "
              f"{r['worst_N_m']:.3f} N m; commanded speed up to "
              f"{r['commanded_speed_max_m_per_s']:.2f} m/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
