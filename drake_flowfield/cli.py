"""The ``drake-flowfield`` command.

Subcommands:

- ``demo --out DIR``: the paper's experiments end to end (teaching, learning,
  the stop-and-switch script under every weighting scheme, metrics, figures).
- ``run SCENARIO.yaml --out DIR``: one scenario described in YAML.
- ``live [SCENARIO.yaml]``: the closed loop in real time in the browser (Meshcat);
  you are the hand.
- ``learn DEMOS --out SKILL``: fit a skill from a demonstration file (by default
  the chained fit, K automatic, the velocities' smoothing chosen from the data;
  ``learn --help``).
- ``refine SKILL.json SCENARIO.yaml RUN.npz --out NEW.json``: the skill
  corrected by the refining grasps (``refine: true``) of a recorded run
  (docs/method.md, section 12).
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
from drake_flowfield._validate import InputError, OneLineArgumentParser, jobs_argument
from drake_flowfield.learning.defaults import POLYORDER, SKILL_DEFAULTS, WEIGHTING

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


#: Output folders this process created (:func:`_out_dir`); :func:`main` removes those
#: still empty when the command fails, so a failed command leaves no empty folder.
_CREATED: list = []


def _out_dir(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {out} exists and is not a folder")
    if not out.parent.exists():
        raise UserError(f"--out: the parent folder {out.parent} does not exist")
    if not out.exists():
        try:
            out.mkdir()
        except OSError as err:
            raise UserError(f"--out: cannot create {out} ({err.strerror})") from None
        _CREATED.append(out)
    probe = out / ".write-test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise UserError(f"--out: cannot write in {out} ({err.strerror})") from None
    return out


#: ``learn``'s defaults (shown in ``--help``).
# learn's defaults: those of drake_flowfield.learning.defaults (one source).
LEARN_DYNAMICS = SKILL_DEFAULTS["dynamics"]
LEARN_COMPONENTS = SKILL_DEFAULTS["n_components"]
LEARN_WEIGHTING = WEIGHTING
LEARN_POLYORDER = POLYORDER             # Savitzky-Golay polynomial order
LEARN_LOOKAHEAD_TIME = SKILL_DEFAULTS["lookahead_time"]     # [s]
LEARN_MIN_WIDTH = SKILL_DEFAULTS["min_width"]               # or a number [units of the data]
LEARN_ACROSS = SKILL_DEFAULTS["across_contraction"]        # [-], a multiple of the rate
#: The free (paper) fit has no "auto" K: ``--components auto`` chooses K by BIC there.
FREE_AUTO_COMPONENTS = "bic"


def _n_components(text: str):
    word = text.strip().lower()
    if word in ("bic", "auto"):
        return word
    try:
        k = int(word)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer >= 1, 'auto' or 'bic', got {text!r}") from None
    if k < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, 'auto' or 'bic', got {k}")
    return k


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number of seconds >= 0, got {text!r}")
    return value


def _smoothing_seconds(text: str):
    if text.strip().lower() == "auto":
        return "auto"
    return _seconds(text)


def _positive_seconds(text: str) -> float:
    value = _seconds(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a number of seconds > 0, got 0")
    return value


def _window(text: str) -> int:
    try:
        w = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of samples, got {text!r}") from None
    if w != 0 and (w < LEARN_POLYORDER + 2 or w % 2 == 0):
        raise argparse.ArgumentTypeError(
            f"expected 0 (no smoothing) or an odd number of samples >= {LEARN_POLYORDER + 2}, "
            f"got {w}")
    return w


def _across(text: str):
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _min_width(text: str):
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'auto' or a width >= 0 in the data's units, got {text!r}") from None
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(
            f"expected 'auto' or a finite width >= 0 in the data's units, got {text!r}")
    return value


def _smoothing_option(args):
    """What ``--smoothing`` and ``--smoothing-window`` ask for, as
    :func:`~drake_flowfield.learning.velocity.estimate_velocities` takes it."""
    if args.smoothing_window is not None:
        return ("samples", args.smoothing_window)
    return "auto" if args.smoothing is None else args.smoothing


def cmd_learn(args) -> int:
    import warnings

    from drake_flowfield.data.demos import load_demonstrations
    from drake_flowfield.learning.learn import DemonstrationWarning

    out = Path(args.out)
    if out.suffix != ".json":
        raise UserError(f"--out: skill files end in .json, got {out.name!r}")
    if not out.parent.is_dir():
        raise UserError(f"--out: the folder {out.parent} does not exist")
    if not os.access(out.parent, os.W_OK | os.X_OK) or (out.exists() and
                                                        not os.access(out, os.W_OK)):
        raise UserError(f"--out: cannot write {out} (permission denied)")
    demos, times = load_demonstrations(args.demos)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DemonstrationWarning)      # in the report instead
        try:
            learned = _learn(args, out, demos, times)
        except InputError as err:       # named after the option that asked for it
            option = "--smoothing-window" if args.smoothing_window is not None else "--smoothing"
            text = str(err)
            if text.startswith("smoothing: "):
                raise UserError(f"{option}: {text[len('smoothing: '):]}") from None
            raise
    learned.field.save(out)
    print("\n".join(learned.report()))
    if args.dim == 3:
        line, figure = _reach_report(learned.field, demos, out.with_name(out.stem + "_reach.png"))
        print(f"  {line}")
        print(f"  drew the skill beside where the WAM reaches: {figure}")
    print(f"wrote {out}")
    return 0


def _reach_report(field, demos, figure):
    """Where the WAM reaches pen-forward and whether the skill lies there (one line), and
    ``figure`` (a PNG) drawing the skill beside that box."""
    from drake_flowfield.experiments.figures import plot_reach
    from drake_flowfield.robot.arm import WAM_MODEL_URL, WAM_TIP_FRAME
    from drake_flowfield.robot.reach import reach_box, skill_points

    lo, hi, _ = reach_box(WAM_MODEL_URL, WAM_TIP_FRAME)
    points, _ = skill_points(field)
    path = plot_reach(demos, points, lo, hi, figure, title=f"{figure.stem}: the skill and "
                      "where the WAM reaches with the pen along +x")
    return _reach_line(field), path


def _reach_line(field) -> str:
    """Where the WAM reaches pen-forward, and whether the skill lies there (one line)."""
    from drake_flowfield.robot.arm import WAM_MODEL_URL, WAM_TIP_FRAME
    from drake_flowfield.robot.reach import check_reach, reach_box, skill_points

    lo, hi, _ = reach_box(WAM_MODEL_URL, WAM_TIP_FRAME)
    box = ", ".join(f"{c} {a:.2f}..{b:.2f}" for c, a, b in zip("xyz", lo, hi))
    points, labels = skill_points(field)
    try:
        check_reach(points, labels, WAM_MODEL_URL, WAM_TIP_FRAME, what="skill")
        verdict = f"its start, {len(points) - 2} component means and end are reached"
    except InputError as err:
        verdict = "NOT reached: " + str(err).split(": ", 1)[1].split(" with the pen")[0]
    return f"the WAM (pen along +x) reaches {box} m; {verdict}"


def _learn(args, out, demos, times):
    """``learn``'s one call: :func:`~drake_flowfield.learning.learn.learn_from_demonstrations`."""
    from drake_flowfield.learning.learn import learn_from_demonstrations

    return learn_from_demonstrations(
        demos, times, weighting=args.weighting, dynamics=args.dynamics,
        n_components=args.components, smoothing=_smoothing_option(args),
        lookahead_time=args.lookahead_time, min_width=args.min_width,
        across_contraction=args.across_contraction, dim=args.dim, random_state=args.seed,
        name=args.name or out.stem)


BENCH_HELP = """usage: drake-flowfield bench SUITE [options]

Benchmarks. Suites:
  lasa    the LASA handwriting benchmark (needs the lasa extra); options:
          drake-flowfield bench lasa --help
"""


def cmd_bench(args, rest) -> int:
    if args.suite is None or args.suite in ("-h", "--help"):
        if args.suite is None and not {"-h", "--help"} & set(rest):
            raise UserError("bench: name a suite: lasa (drake-flowfield bench --help)")
        print(BENCH_HELP, end="")
        return 0
    if args.suite.lower() != "lasa":
        raise UserError(f"bench: unknown suite {args.suite!r}; available: lasa")
    from drake_flowfield.bench import lasa

    _draw_to_files()
    try:
        return lasa.main(rest, command=["drake-flowfield", "bench", args.suite, *rest])
    except SystemExit as exit_:         # its --help (0) or a refused argument (2)
        return exit_.code if isinstance(exit_.code, int) else 2


def _results_dir(args):
    """``--results DIR``: a folder that exists (checked before any work), or None."""
    if not getattr(args, "results", None):
        return None
    path = Path(args.results)
    if not path.is_dir():
        raise UserError(f"--results: {str(path)!r} is not a folder")
    return path


def _write_results(kind, data, args):
    """Write ``<kind>.json`` and its page in ``--results DIR`` (drake_flowfield.results)."""
    from drake_flowfield.results import write_results

    _, page = write_results(kind, data, args.results, args.provenance)
    print(f"wrote {page}")


def _add_results_option(p):
    p.add_argument("--results", metavar="DIR", default=None,
                   help="also write the result record DIR/<kind>.json, with this command line, "
                        "the version, the machine, its load and the date, and its page "
                        "DIR/<kind>.md (e.g. docs/results)")


def cmd_demo(args) -> int:
    from drake_flowfield.experiments.demo import main_demo

    _results_dir(args)
    _draw_to_files()
    summary = {}
    status = main_demo(_out_dir(args.out), jobs=args.jobs, quick=args.quick, html=args.html,
                       tank=not args.no_tank, max_speed=args.max_speed, summary=summary)
    if args.results:
        _write_results("demo", summary, args)
    return status


def cmd_run(args) -> int:
    from drake_flowfield.experiments.config import load_scenario
    from drake_flowfield.experiments.runs import main_run

    scenario = load_scenario(args.scenario)
    return main_run(scenario, _out_dir(args.out), html=args.html)


def cmd_live(args) -> int:
    from drake_flowfield.experiments.config import load_scenario
    from drake_flowfield.experiments.live import default_live_scenario, main_live, open_meshcat

    if not (args.realtime_rate >= 0 and args.realtime_rate < float("inf")):
        raise UserError(f"--realtime-rate: expected a finite number >= 0, got "
                        f"{args.realtime_rate}")
    cfg = load_scenario(args.scenario) if args.scenario else default_live_scenario()
    meshcat = open_meshcat(args.port)           # a port in use is refused before any work
    _draw_to_files()
    return main_live(cfg, _out_dir(args.out), meshcat, duration=args.duration,
                     wait=not args.no_wait, realtime_rate=args.realtime_rate, html=args.html,
                     open_browser=args.open, weighting=args.weighting,
                     torque_period=args.torque_period, report_period=args.report_period)


def cmd_refine(args) -> int:
    from drake_flowfield.experiments.refining import main_refine

    out = Path(args.out)
    if out.suffix != ".json":
        raise UserError(f"--out: expected a .json skill file, got {args.out!r}")
    if out.resolve() == Path(args.skill).resolve():
        raise UserError("--out: would overwrite the original skill; give another file")
    if not out.parent.is_dir():
        raise UserError(f"--out: no folder {str(out.parent)!r}")
    return main_refine(Path(args.skill), Path(args.scenario), Path(args.run), out)


def cmd_robustness(args) -> int:
    from drake_flowfield.experiments.campaign import main_robustness
    from drake_flowfield.experiments.robustness import KINDS

    kinds = tuple(k.strip().lower() for k in args.kinds.split(",") if k.strip())
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown or not kinds:
        raise UserError(f"--kinds: unknown {', '.join(unknown) or 'empty list'}; "
                        f"choose from {', '.join(KINDS)}")
    _results_dir(args)
    _draw_to_files()
    record = {}
    status = main_robustness(args.skills, args.n, args.out, jobs=args.jobs,
                             scheduler=args.scheduler, seed=args.seed, kinds=kinds,
                             prepare_out=_out_dir, record=record,
                             **({} if args.max_speed is None else {"max_speed": args.max_speed}))
    if args.results:
        _write_results("robustness", record, args)
    return status


def _add_live_parser(sub):
    """The ``live`` subcommand's arguments."""
    from drake_flowfield.experiments.live import REPORT_PERIOD

    p = sub.add_parser(
        "live", help="the arm in the browser (Meshcat) in real time; you grasp and guide it",
        description="Run the closed loop of a scenario's skills paced to real time, drawn in "
                    "Meshcat (headless: open the printed address in a browser). Sliders and "
                    "keys move a hand's target, Grasp closes it on the pen tip (the scripted "
                    "grasps' spring-damper), Release lets go, Correct makes the next grasp a "
                    "correction (at its release the skill it guided is refined and the run "
                    "goes on with it; one that leaves the skill's region is a pull), Stop ends "
                    "and writes the run file; with no browser connected the hand lets go; "
                    "Ctrl-C ends as Stop.")
    p.add_argument("scenario", nargs="?", default="",
                   help="scenario YAML file (its skills, weighting, gains, periods; its grasps "
                        "and pushes are left out). Default: the demo's letters A and B, "
                        "taught in simulation first, gated weights")
    p.add_argument("--out", default="live",
                   help="output folder (created): the run file live_<scenario>_<weighting>.npz, "
                        "the taught skills, each corrected skill <skill>_refined.json "
                        "(default: ./live)")
    p.add_argument("--port", type=int, default=None,
                   help="Meshcat's port (default: the first free one from 7000; 0: any)")
    p.add_argument("--weighting", default=None, choices=["independent", "gmm", "gated"],
                   help="weighting scheme (default: the scenario's)")
    p.add_argument("--torque-period", type=_positive_seconds, default=None, metavar="SECONDS",
                   help="the impedance controller's period [s] (default: the scenario's, "
                        "0.001)")
    p.add_argument("--duration", type=_positive_seconds, default=None, metavar="SECONDS",
                   help="stop after this much simulated time (default: run until Stop or "
                        "Ctrl-C)")
    p.add_argument("--no-wait", action="store_true",
                   help="start at once instead of when the first browser connects")
    p.add_argument("--realtime-rate", type=float, default=1.0, metavar="RATE",
                   help="the Simulator's target realtime rate (default 1; 0: as fast as it "
                        "goes)")
    p.add_argument("--report-period", type=_positive_seconds, default=REPORT_PERIOD,
                   metavar="SECONDS",
                   help=f"print the simulated time and the achieved realtime rate this often "
                        f"[simulated s] (default {REPORT_PERIOD:g})")
    p.add_argument("--html", action="store_true",
                   help="also write replay_live_<scenario>_<weighting>.html (opens offline)")
    p.add_argument("--open", action="store_true",
                   help="open the page in this machine's web browser (default: only print "
                        "its address)")


def build_parser() -> argparse.ArgumentParser:
    from drake_flowfield.learning.chain import AUTO_SPACING_FRACTION, AUTO_WIDTH_FRACTION

    parser = OneLineArgumentParser(
        prog="drake-flowfield",
        description="Flow fields with independent weights for safe physical human-robot "
                    "interaction (Pistillo, Calinon, Caldwell, IROS 2011), in Drake.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="teach, learn, stop and switch under every weighting scheme")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--jobs", type=jobs_argument, default=2, help="parallel processes (default 2)")
    p.add_argument("--quick", action="store_true", help="fewer demonstrations, shorter runs")
    p.add_argument("--html", action="store_true",
                   help="also write replay_<scenario>_<weighting>.html (Meshcat, opens offline)")
    p.add_argument("--no-tank", action="store_true",
                   help="open the energy tank's gate (its books are still kept), to compare")
    p.add_argument("--max-speed", type=float, default=None,
                   help="bound on the commanded tip speed [m/s] (default: the scenario's "
                        "0.25; 0: unbounded, as the paper ran it)")
    _add_results_option(p)

    p = sub.add_parser("run", help="run one scenario described in YAML")
    p.add_argument("scenario", help="scenario YAML file (see examples/)")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--html", action="store_true",
                   help="also write replay_<scenario>_<weighting>.html (Meshcat, opens offline)")

    _add_live_parser(sub)

    p = sub.add_parser(
        "learn", help="fit a skill from a demonstration file (.npz or .csv)",
        description="Fit a skill (a flow field) from kinesthetic demonstrations. The defaults "
                    "are made for real, slightly noisy demonstrations: a skill that, released "
                    "anywhere in its region, completes and comes to rest at its end.")
    p.add_argument("demos", help="demonstration file, positions in metres (format in the README)")
    p.add_argument("--out", required=True, help="skill file to write (.json)")
    p.add_argument("--dynamics", default=LEARN_DYNAMICS, type=str.lower,
                   choices=["free", "chained"],
                   help="local systems: 'chained' contract towards attractors ahead along the "
                        "demonstrations and finish at their end; 'free' is the paper's "
                        f"unconstrained fit (default: {LEARN_DYNAMICS})")
    p.add_argument("--components", type=_n_components, default=LEARN_COMPONENTS,
                   metavar="{K,auto,bic}",
                   help="number of Gaussians: an integer K; 'bic' (K by the Bayesian "
                        "information criterion); 'auto' (chained: one per "
                        f"{AUTO_SPACING_FRACTION:g} lookahead "
                        "distances of the demonstrations' arc; free: 'bic'); case-insensitive "
                        f"(default: {LEARN_COMPONENTS})")
    p.add_argument("--weighting", default=LEARN_WEIGHTING, type=str.lower,
                   choices=["independent", "gmm", "gated"],
                   help=f"weighting scheme (default: {LEARN_WEIGHTING})")
    p.add_argument("--smoothing", type=_smoothing_seconds, default=None, metavar="{auto,SECONDS}",
                   help="Savitzky-Golay smoothing window for the velocities: 'auto' chooses it "
                        "from the data (the window of least estimated velocity error, from the "
                        "positions' noise; the report says which and why); SECONDS: the odd "
                        f"number of samples nearest SECONDS / dt, at least {LEARN_POLYORDER + 2} "
                        f"(polynomial order {LEARN_POLYORDER}); 0 turns it off; needs a "
                        "constant sample period in each demonstration (with non-uniform sample "
                        "times 'auto' falls back to no smoothing) (default: auto)")
    p.add_argument("--smoothing-window", type=_window, default=None, metavar="N",
                   help="the smoothing window in samples instead (odd; 0: no smoothing); "
                        "overrides --smoothing (default: from --smoothing)")
    p.add_argument("--lookahead-time", type=_positive_seconds, default=LEARN_LOOKAHEAD_TIME,
                   metavar="SECONDS",
                   help="chained: the attractors lie this long ahead at the demonstrations' "
                        f"mean speed [s] (default: {LEARN_LOOKAHEAD_TIME} s)")
    p.add_argument("--min-width", type=_min_width, default=LEARN_MIN_WIDTH,
                   metavar="{auto,WIDTH}",
                   help="chained: the region's smallest standard deviation across the motion, "
                        "in the data's units [m]; 'auto': "
                        f"{AUTO_WIDTH_FRACTION * 100:g}%% of the data's extent "
                        f"(default: {LEARN_MIN_WIDTH})")
    p.add_argument("--across-contraction", type=_across, default=LEARN_ACROSS, metavar="X",
                   help="chained: across the motion every local system contracts at least at X "
                        "times the rate at which the demonstrations approach its attractor "
                        "(docs/method.md, section 10: it helps pushes, and can make a corner "
                        f"be cut) (default: {LEARN_ACROSS:g})")
    p.add_argument("--dim", type=int, default=3, choices=[2, 3],
                   help="coordinates of the skill: 3 (x, y, z [m] of the arm's tip in the world "
                        "frame) or 2 for a planar skill, e.g. a benchmark's (default: 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the EM initialisation (default: 0)")
    p.add_argument("--name", default="", help="skill name stored in the file (default: file stem)")

    p = sub.add_parser(
        "robustness", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        help="check learned skills on the arm: random releases, pause and resume, switches, "
             "pushes")
    p.add_argument("skills", nargs="+", help="skill files (.json) from drake-flowfield learn")
    p.add_argument("--n", type=int, default=50,
                   help="release points per skill and scheme (the other cases: n / 5 each)")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--jobs", type=jobs_argument, default=2, help="local worker processes")
    p.add_argument("--scheduler", default="",
                   help="address of a running Dask scheduler (e.g. tcp://host:8786) to run "
                        "the cases on instead of local processes")
    p.add_argument("--seed", type=int, default=0, help="seed of every random case")
    p.add_argument("--kinds", default="start,release,resume,switch,push,stop",
                   help="the kinds of case to run")
    p.add_argument("--max-speed", type=float, default=None,
                   help="bound on the commanded tip speed [m/s] (default: 0.25, as scenarios "
                        "run it; 0: the field unbounded, as the paper ran it)")
    _add_results_option(p)

    p = sub.add_parser(
        "refine", help="correct a skill by the refining grasps (refine: true) of a recorded run")
    p.add_argument("skill", help="skill file (.json) to correct (not changed)")
    p.add_argument("scenario", help="the run's scenario (its grasps with refine: true; if "
                                    "none, every grasp the run file records)")
    p.add_argument("run", help="run file (.npz) of drake-flowfield run")
    p.add_argument("--out", required=True, help="the corrected skill (.json)")

    p = sub.add_parser("bench", help="benchmarks (lasa); bench --help", add_help=False)
    p.add_argument("suite", nargs="?", help="benchmark suite: lasa")
    return parser


def _remove_created_if_empty():
    """Remove the output folders this command created and left empty."""
    while _CREATED:
        folder = _CREATED.pop()
        try:
            folder.rmdir()              # only if empty
        except OSError:
            pass


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args, rest = parser.parse_known_args(argv)
        if rest and args.command != "bench":
            parser.error(f"unrecognized arguments: {' '.join(rest)}")
    except SystemExit as exit_:         # --help, --version (0) or a refused argument (2)
        return exit_.code if isinstance(exit_.code, int) else 2
    if getattr(args, "results", None):      # before any work: the load it starts under
        from drake_flowfield.results import Provenance

        args.provenance = Provenance(["drake-flowfield", *argv])
    commands = {"learn": cmd_learn, "demo": cmd_demo, "run": cmd_run, "live": cmd_live,
                "robustness": cmd_robustness, "refine": cmd_refine,
                "bench": lambda a: cmd_bench(a, rest)}
    status = 1
    try:
        status = commands[args.command](args)
        return status
    except USER_ERRORS as err:
        print(f"drake-flowfield: error: {err}", file=sys.stderr)
        status = 2
        return 2
    except KeyboardInterrupt:
        print("drake-flowfield: interrupted", file=sys.stderr)
        status = 130
        return 130
    finally:
        if status != 0:
            _remove_created_if_empty()
        _CREATED.clear()


if __name__ == "__main__":
    raise SystemExit(main())
