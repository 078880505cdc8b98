"""The ``drake-flowfield`` command.

Subcommands:

- ``demo --out DIR``: the paper's experiments end to end (teaching, learning,
  the stop-and-switch script under every weighting scheme, metrics, figures).
- ``run SCENARIO.yaml --out DIR``: one scenario described in YAML.
- ``learn DEMOS --out SKILL``: fit a skill from a demonstration file.
- ``bench lasa --out DIR``: the LASA handwriting benchmark.

Exit status: 0 on success; 2 for a user error, which prints one line
``drake-flowfield: error: ...`` without a traceback (an
:class:`~drake_flowfield._validate.InputError` from any layer: a bad argument,
file, shape or value; a file-system error on a path the user gave; a scenario
file's YAML error); 1 for anything else, a bug, which shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from drake_flowfield import __version__
from drake_flowfield._validate import InputError

__all__ = ["main", "UserError", "USER_ERRORS"]


class UserError(InputError):
    """An error in what the user asked for on the command line; reported in one line."""


#: What the command reports as a user error (one line, exit status 2); anything
#: else propagates with its traceback (exit status 1). InputError covers the
#: scenario files' YAML errors (:func:`~drake_flowfield.experiments.config.load_scenario`).
USER_ERRORS = (InputError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
               PermissionError)


def _draw_to_files():
    """The commands draw only to files: a non-interactive backend, unless MPLBACKEND is set."""
    if "MPLBACKEND" not in os.environ:
        import matplotlib

        matplotlib.use("Agg")


def _out_dir(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {out} exists and is not a folder")
    if not out.parent.exists():
        raise UserError(f"--out: the parent folder {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    probe = out / ".write-test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise UserError(f"--out: cannot write in {out} ({err.strerror})") from None
    return out


def _n_components(text: str):
    if text == "bic":
        return "bic"
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 or 'bic', got {text!r}") from None
    if k < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 or 'bic', got {k}")
    return k


def cmd_learn(args) -> int:
    import numpy as np

    from drake_flowfield.data.demos import demonstrations_to_xy, load_demonstrations
    from drake_flowfield.learning.flowfield import FlowField

    demos, times = load_demonstrations(args.demos)
    periods = np.concatenate([np.diff(t) for t in times])
    uniform = np.ptp(periods) <= 1e-6 * max(np.mean(periods), 1e-12)
    if uniform and args.smoothing_window:
        X, Xdot, groups = demonstrations_to_xy(demos, dt=float(np.mean(periods)),
                                               smoothing_window=args.smoothing_window,
                                               return_groups=True)
    else:
        X, Xdot, groups = demonstrations_to_xy(demos, times=times, return_groups=True)
    out = Path(args.out)
    if out.suffix != ".json":
        raise UserError(f"--out: skill files end in .json, got {out.name!r}")
    if not out.parent.is_dir():
        raise UserError(f"--out: the folder {out.parent} does not exist")
    field = FlowField(n_components=args.components, weighting=args.weighting,
                      random_state=args.seed).fit(X, Xdot, groups)
    field.skill_names_ = [args.name or out.stem]
    field.save(out)
    speed = np.linalg.norm(field.velocity(X) - Xdot, axis=1)
    print(f"learned {len(demos)} demonstrations ({len(X)} samples, d={X.shape[1]}): "
          f"{field.describe()}")
    print(f"velocity RMSE at the demonstrations: {np.sqrt(np.mean(speed ** 2)):.4g} "
          f"(mean demonstration speed {np.linalg.norm(Xdot, axis=1).mean():.4g})")
    print(f"wrote {out}")
    return 0


def cmd_bench(args, rest) -> int:
    if args.suite != "lasa":
        raise UserError(f"bench: unknown suite {args.suite!r}; available: lasa")
    from drake_flowfield.bench import lasa

    _draw_to_files()
    return lasa.main(rest)


def cmd_demo(args) -> int:
    from drake_flowfield.experiments.demo import main_demo

    if args.jobs < 1:
        raise UserError(f"--jobs: expected an integer >= 1, got {args.jobs}")
    _draw_to_files()
    return main_demo(_out_dir(args.out), jobs=args.jobs, quick=args.quick, html=args.html)


def cmd_run(args) -> int:
    from drake_flowfield.experiments.config import load_scenario
    from drake_flowfield.experiments.runs import main_run

    scenario = load_scenario(args.scenario)
    return main_run(scenario, _out_dir(args.out), html=args.html)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drake-flowfield",
        description="Flow fields with independent weights for safe physical human-robot "
                    "interaction (Pistillo, Calinon, Caldwell, IROS 2011), in Drake.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="teach, learn, stop and switch under every weighting scheme")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    p.add_argument("--quick", action="store_true", help="fewer demonstrations, shorter runs")
    p.add_argument("--html", action="store_true",
                   help="also write replay_<scenario>_<weighting>.html (Meshcat, opens offline)")

    p = sub.add_parser("run", help="run one scenario described in YAML")
    p.add_argument("scenario", help="scenario YAML file (see examples/)")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--html", action="store_true",
                   help="also write replay_<scenario>_<weighting>.html (Meshcat, opens offline)")

    p = sub.add_parser("learn", help="fit a skill from a demonstration file (.npz or .csv)")
    p.add_argument("demos", help="demonstration file (format in the README)")
    p.add_argument("--out", required=True, help="skill file to write (.json)")
    p.add_argument("--components", type=_n_components, default=8,
                   help="number of Gaussians K, or 'bic' (default 8)")
    p.add_argument("--weighting", default="gated", choices=["independent", "gmm", "gated"])
    p.add_argument("--smoothing-window", type=int, default=0,
                   help="Savitzky-Golay window [samples] for constant-period data (0: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", default="", help="skill name stored in the file (default: file stem)")

    p = sub.add_parser("bench", help="benchmarks (lasa)", add_help=False)
    p.add_argument("suite", help="benchmark suite: lasa")
    return parser


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and args.command != "bench":
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    commands = {"learn": cmd_learn, "demo": cmd_demo, "run": cmd_run,
                "bench": lambda a: cmd_bench(a, rest)}
    try:
        return commands[args.command](args)
    except USER_ERRORS as err:
        print(f"drake-flowfield: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("drake-flowfield: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
