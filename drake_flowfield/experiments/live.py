"""The ``live`` command: the closed loop in real time in the browser, a person as the hand.

The scenario's skills are taught and learned as for ``run`` (or loaded from
its skill files); its scripted grasps and pushes are left out: a
:class:`~drake_flowfield.robot.systems.LiveHand` takes their place, driven
from Meshcat's controls by a :class:`~drake_flowfield.robot.live.MeshcatHandTeleop`
(:mod:`drake_flowfield.robot.live`). The closed loop is the scenario's own
(:func:`~drake_flowfield.experiments.runs.scenario_diagram`, so every
controller option of a scenario applies), with the speed bound on: a scenario
with ``max_speed: 0`` (unbounded) gets :data:`LIVE_MAX_SPEED`. Its source is a
:class:`~drake_flowfield.robot.systems.refiner.CorrectableFlowFieldCommand`:
the grasp after the Correct button is a correction, and at its release the
skill it guided is refined and the run goes on with it. The diagram::

    [arm diagram of the scenario] --human.p_WH--> MeshcatHandTeleop --command--> human.command
    MeshcatHandTeleop --refining--> source.refining (the SkillRefiner), CorrectionDisplay
    [arm diagram] --scene_graph.query--> MeshcatVisualizer
    [arm diagram] --tip, desired, weights, hand--> LiveDisplay
    [arm diagram] --tip_true.p_WT, source.corrections--> CorrectionDisplay

It runs paced to real time (Drake's ``Simulator`` with a target realtime
rate) from the moment a browser connects, in chunks of :data:`CHUNK`
simulated seconds, until Stop, Ctrl-C (SIGINT or SIGTERM) or ``duration``;
then the run's log is written as ``run`` writes it
(:func:`~drake_flowfield.experiments.runs.write_run`), with the hand's
position and grasp flag added (:data:`LIVE_EXTRA_KEYS`), and each skill a
correction refined as ``<skill>_refined.json``.
"""

from __future__ import annotations

import copy
import dataclasses
import signal
import time
from pathlib import Path

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._validate import InputError
from drake_flowfield.experiments._jobs import Progress
from drake_flowfield.experiments.config import ScenarioConfig, load_scenario
from drake_flowfield.experiments.teaching import LOG_PERIOD
from drake_flowfield.learning.safety import DEFAULT_MAX_SPEED

__all__ = ["CHUNK", "LIVE_EXTRA_KEYS", "LIVE_HAND", "LIVE_MAX_SPEED", "MAX_LAG", "LiveLoop",
           "build_live_loop", "default_live_scenario", "live_scenario", "main_live",
           "open_meshcat", "run_live", "slider_box"]

#: The speed bound [m/s] where the scenario sets 0, none (ISO 10218-1's reduced speed).
LIVE_MAX_SPEED = DEFAULT_MAX_SPEED
#: The live hand (:class:`~drake_flowfield.robot.systems.LiveHand`): the scripted
#: grasps' stiffness [N/m] and damping [N s/m], a bound on its force [N], a person's
#: top speed [m/s] and the update period of its motion [s].
LIVE_HAND = dict(K_h=500.0, D_h=30.0, f_max=80.0, max_speed=0.3, period=0.01)
#: The arrays a live run file holds beyond ``run``'s: ``p_hand`` (N, 3) [m], ``grasping`` (N, 1).
LIVE_EXTRA_KEYS = ("p_hand", "grasping")
#: Simulated time per call of ``Simulator.AdvanceTo`` [s]: how often Stop and Ctrl-C are seen.
CHUNK = 0.1
#: How often the achieved realtime rate is printed by default [simulated s].
REPORT_PERIOD = 5.0
#: At most this long [s] the live page stays up after the run ends, until a connected
#: browser has read how it ended (:meth:`~drake_flowfield.robot.live_page.LivePage.wait_read`).
PAGE_LINGER = 10.0
#: A lag behind real time [s] beyond which the pacing restarts from now (no catching up).
MAX_LAG = 0.2
#: The target sliders reach this far beyond the demonstrations [m].
SLIDER_MARGIN = 0.35
#: Meshcat's arm drawing period [s].
VISUALIZER_PERIOD = 1.0 / 30.0
#: The camera and the point it looks at, from the demonstrations' centre [m], world frame:
#: from the arm's right (-y), above and in front of the board, so that the letters read
#: left to right beside the arm.
CAMERA_FROM_CENTER = np.array([-0.62, -0.85, 0.35])
CAMERA_TARGET_FROM_CENTER = np.array([-0.02, 0.0, -0.05])


def default_live_scenario() -> ScenarioConfig:
    """The demo's letters A and B (``examples/stop_and_switch.yaml``), gated weights."""
    from drake_flowfield.resources import examples_dir

    cfg = load_scenario(examples_dir() / "stop_and_switch.yaml")
    cfg.name = "letters"
    cfg.weighting = "gated"
    return cfg


def live_scenario(cfg: ScenarioConfig, *, weighting=None, torque_period=None) -> ScenarioConfig:
    """A copy of ``cfg`` for a live run: named ``live_<name>``, no scripted grasps or
    pushes, the speed bound on (:data:`LIVE_MAX_SPEED` where ``max_speed`` is 0), and
    ``weighting`` and ``torque_period`` [s] if given."""
    cfg = copy.deepcopy(cfg)
    cfg.name = f"live_{cfg.name}"
    cfg.grasps, cfg.pushes = [], []
    if cfg.max_speed <= 0:
        cfg.max_speed = LIVE_MAX_SPEED
    if weighting is not None:
        cfg.weighting = weighting
    if torque_period is not None:
        cfg.torque_period = torque_period
    return cfg.validate(cfg.name)


def open_meshcat(port=None):
    """Drake's Meshcat on ``port`` (None: the first free port from 7000); InputError if the
    port cannot be had."""
    from pydrake.geometry import Meshcat

    if port is not None and not (port == 0 or 1024 <= port <= 65535):
        raise InputError(f"--port: expected 0 (any free port) or a port in 1024..65535, "
                         f"got {port}")
    try:
        return Meshcat(port)
    except RuntimeError as err:
        where = f"port {port} is in use" if port is not None else "no free port in 7000-7999"
        raise InputError(f"--port: Meshcat cannot listen: {where} ({err})") from None


def slider_box(demos_by_skill: dict, p_start, board=None, margin: float = SLIDER_MARGIN):
    """The target sliders' ranges, lower and upper (3,) [m]: the demonstrations and the
    start ``margin`` wide, and on the writer's side of a board's drawing plane."""
    points = np.vstack([np.vstack(d) for d in demos_by_skill.values()] + [np.reshape(p_start,
                                                                                     (1, 3))])
    lower, upper = points.min(axis=0) - margin, points.max(axis=0) + margin
    if board is not None:
        upper[0] = min(upper[0], board.drawing_x + 0.01)
    return lower, upper


@dataclasses.dataclass
class LiveLoop:
    """What :func:`build_live_loop` built.

    Attributes
    ----------
    diagram : Diagram
        The arm's diagram with the teleop, the display and the visualizer.
    built : ArmDiagram
        The arm's diagram (its loggers read from ``context``).
    context : Context
        The root context, the arm at ``q0``.
    teleop : MeshcatHandTeleop
    display : LiveDisplay
    corrections : CorrectionDisplay
    refiner : SkillRefiner
        The source's, which refines the field at each correcting grasp's release.
    field : FlowField
        The pooled field (unbounded), as it was before any correction.
    meshcat : Meshcat
    p_start : ndarray, shape (3,)
        The tip's initial position [m].
    """

    diagram: object
    built: object
    context: object
    teleop: object
    display: object
    corrections: object
    refiner: object
    field: object
    meshcat: object
    p_start: np.ndarray


def build_live_loop(cfg: ScenarioConfig, skills: dict, demos_by_skill: dict, meshcat, *,
                    on_message=None) -> LiveLoop:
    """The scenario's closed loop with a live hand, driven and drawn in ``meshcat``.

    Parameters
    ----------
    cfg : ScenarioConfig
        As :func:`live_scenario` made it.
    skills : dict of str -> FlowField
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
    meshcat : Meshcat
    on_message : callable, optional
        Told of grasps, releases, Correct, what a correction's release did, a lost
        connection, Stop (one line each).
    """
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
    from pydrake.systems.framework import DiagramBuilder

    from drake_flowfield.experiments.runs import scenario_diagram
    from drake_flowfield.robot.arm import WAM_BOARD
    from drake_flowfield.robot.live import LiveDisplay, MeshcatHandTeleop, draw_skills
    from drake_flowfield.robot.live_correction import CorrectionDisplay

    built, field, q0 = scenario_diagram(cfg, skills, demos_by_skill, live_hand=dict(LIVE_HAND))
    plant = built.plant
    default = plant.CreateDefaultContext()
    plant.SetPositions(default, built.instance, q0)
    p_start = built.tip_frame.CalcPoseInWorld(default).translation().copy()
    lower, upper = slider_box(demos_by_skill, p_start, WAM_BOARD)

    builder = DiagramBuilder()
    arm = builder.AddSystem(built.diagram)
    teleop = builder.AddSystem(MeshcatHandTeleop(meshcat, p_start, lower, upper,
                                                 on_message=on_message))
    teleop.set_name("meshcat_hand_teleop")
    builder.Connect(arm.GetOutputPort("human.p_WH"), teleop.GetInputPort("p_WH"))
    builder.Connect(teleop.GetOutputPort("command"), arm.GetInputPort("human.command"))
    display = builder.AddSystem(LiveDisplay(meshcat, field.n_components_))
    display.set_name("live_display")
    for name, export in (("p_WT", "tip_true.p_WT"), ("desired_WT", "source.desired_WT"),
                         ("weights", "source.weights"), ("p_hand", "human.p_hand"),
                         ("grasping", "human.grasping")):
        builder.Connect(arm.GetOutputPort(export), display.GetInputPort(name))
    builder.Connect(teleop.GetOutputPort("command"), display.GetInputPort("command"))
    builder.Connect(teleop.GetOutputPort("refining"), arm.GetInputPort("source.refining"))
    corrections = builder.AddSystem(CorrectionDisplay(meshcat, on_message=on_message))
    corrections.set_name("correction_display")
    builder.Connect(arm.GetOutputPort("tip_true.p_WT"), corrections.GetInputPort("p_WT"))
    builder.Connect(teleop.GetOutputPort("refining"), corrections.GetInputPort("refining"))
    builder.Connect(arm.GetOutputPort("source.corrections"),
                    corrections.GetInputPort("corrections"))
    MeshcatVisualizer.AddToBuilder(builder, arm.GetOutputPort("scene_graph.query"), meshcat,
                                   MeshcatVisualizerParams(publish_period=VISUALIZER_PERIOD))
    diagram = builder.Build()
    diagram.set_name("live")
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, built.instance, q0)
    plant.SetVelocities(plant_context, built.instance, np.zeros(plant.num_velocities(
        built.instance)))
    draw_skills(meshcat, field, demos_by_skill)
    _numba.ready()          # compile the kernels now (a fresh install: ~30 s), not in real time
    center = np.mean(np.vstack([np.vstack(d) for d in demos_by_skill.values()]), axis=0)
    meshcat.SetCameraPose(center + CAMERA_FROM_CENTER, center + CAMERA_TARGET_FROM_CENTER)
    return LiveLoop(diagram=diagram, built=built, context=context, teleop=teleop,
                    display=display, corrections=corrections,
                    refiner=built.systems["source"].refiner, field=field, meshcat=meshcat,
                    p_start=p_start)


def live_logs(loop: LiveLoop, context) -> dict:
    """The logs of a live run in ``context`` (the root context), as
    :func:`~drake_flowfield.experiments.runs.run_scenario` returns a run's: the loggers'
    arrays, ``corrections`` (what each correcting grasp's release did) and
    ``refined_field`` (the pooled field as the run left it)."""
    from drake_flowfield.robot.diagram import read_logs
    from drake_flowfield.robot.systems.refiner import flow_field_of

    logs = read_logs(loop.built, context)
    logs["corrections"] = loop.refiner.corrections(context)
    logs["refined_field"] = flow_field_of(loop.refiner.held_field(context))
    return logs


@dataclasses.dataclass
class LiveResult:
    """How a live run ended: ``logs`` (as :func:`live_logs`),
    ``reason`` (``"stop"``, ``"interrupt"``, ``"duration"``), the simulated time [s] and
    the achieved realtime rate over the run."""

    logs: dict
    reason: str
    sim_time: float
    realtime_rate: float


def run_live(loop: LiveLoop, *, realtime_rate=1.0, duration=None, wait=True,
             interrupted=lambda: False, report=print,
             report_period=REPORT_PERIOD, status=None) -> LiveResult:
    """Run the live loop paced to real time until Stop, ``interrupted()`` or ``duration``.

    Parameters
    ----------
    loop : LiveLoop
    realtime_rate : float, default=1.0
        The Simulator's target realtime rate (0: as fast as it goes).
    duration : float, optional
        Stop after this much simulated time [s].
    wait : bool, default=True
        Start when a browser connects (the arm is drawn and still until then).
    interrupted : callable
        Polled between chunks (and while waiting); True ends the run.
    report : callable
        Gets one line of text: the start, and the simulated time and the realtime rate
        every ``report_period``.
    report_period : float, default=REPORT_PERIOD
        [simulated s] (at the end of the first :data:`CHUNK` past it).
    status : callable, optional
        ``status(sim_time, realtime_rate)`` [s, -] after every chunk (the rate over the
        last report window, 0 before the first), e.g. :meth:`LivePage.update
        <drake_flowfield.robot.live_page.LivePage.update>`'s; Meshcat's own realtime
        rate panel is given the same rate.
    """
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(loop.diagram, loop.context)
    simulator.set_target_realtime_rate(realtime_rate)
    simulator.Initialize()
    if wait:
        report("waiting for a browser to connect (the simulation starts then)")
        while loop.meshcat.GetNumActiveConnections() == 0 and not interrupted():
            time.sleep(0.05)
    context = simulator.get_context()
    stop = loop.teleop.GetOutputPort("stop")
    teleop_context = loop.teleop.GetMyContextFromRoot(context)
    reason = "interrupt" if interrupted() else None
    if reason is None:
        report(f"running, paced to {realtime_rate:g}x real time" if realtime_rate > 0 else
               "running as fast as it goes")
    simulator.ResetStatistics()
    # (simulated, wall-clock) times [s] of the run's start, of the report window's start
    # and of the Simulator's pacing reference (its statistics' reset).
    start = window = pace = (context.get_time(), time.perf_counter())
    lags, shown_rate = 0, 0.0
    t_end = np.inf if duration is None else context.get_time() + duration
    while reason is None:
        t = context.get_time()
        now = time.perf_counter()
        # Drake's Simulator paces from its statistics' reset: after a stall of the machine
        # it would catch up, faster than real time, which a person guiding the arm must not
        # see. A lag beyond MAX_LAG is forgotten instead.
        if realtime_rate > 0 and (now - pace[1]) * realtime_rate - (t - pace[0]) > MAX_LAG:
            simulator.ResetStatistics()
            pace, lags = (t, now), lags + 1
        simulator.AdvanceTo(min(t + CHUNK, t_end))
        t = context.get_time()
        if stop.Eval(teleop_context)[0] > 0.5:
            reason = "stop"
        elif interrupted():
            reason = "interrupt"
        elif t >= t_end - 1e-9:
            reason = "duration"
        if t - window[0] >= report_period - 1e-9:
            now = time.perf_counter()
            shown_rate = (t - window[0]) / max(now - window[1], 1e-9)
            report(f"t = {t:7.1f} s, realtime rate {shown_rate:.2f} "
                   f"(last {t - window[0]:.1f} s)" + (f", {lags} lags of more than "
                                                      f"{MAX_LAG:g} s forgotten" if lags else ""))
            window, lags = (t, now), 0
            loop.meshcat.SetRealtimeRate(shown_rate)
        if status is not None:
            status(t, shown_rate)
    rate = (context.get_time() - start[0]) / max(time.perf_counter() - start[1], 1e-9)
    return LiveResult(logs=live_logs(loop, context), reason=reason,
                      sim_time=context.get_time(), realtime_rate=rate)


class _Interrupts:
    """SIGINT and SIGTERM set a flag while inside (a second one raises KeyboardInterrupt)."""

    def __init__(self):
        self.flag = False
        self._previous = {}

    def _handler(self, signum, frame):
        if self.flag:
            raise KeyboardInterrupt
        self.flag = True

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def _summary(logs) -> str:
    """One line on a live run's log: the grasps, the hand force, the commanded speed, the
    corrections."""
    grasping = logs["grasping"][:, 0] > 0.5
    grasps = int(np.sum(np.diff(grasping.astype(int)) > 0) + grasping[0])
    held = float(np.sum(grasping)) * LOG_PERIOD
    force = float(np.max(np.linalg.norm(logs["f_human"], axis=1)))
    speed = float(np.max(np.linalg.norm(logs["v_WT_desired"], axis=1)))
    kinds = [c["kind"] for c in logs.get("corrections", ())]
    corrected = sorted({c["skill"] for c in logs.get("corrections", ())
                        if c["kind"] == "correction"})
    fixes = (f"; correcting grasps: {kinds.count('correction')} corrected "
             f"({', '.join(corrected) or 'no skill'}), {kinds.count('pull')} pulls, "
             f"{kinds.count('refused')} refused") if kinds else ""
    return (f"{grasps} grasps, {held:.1f} s held, peak hand force {force:.1f} N, peak commanded "
            f"speed {speed:.3f} m/s" + fixes)


def main_live(cfg: ScenarioConfig, out: Path, meshcat=None, *, duration=None, wait=True,
              realtime_rate=1.0, html=False, open_browser=False, weighting=None,
              torque_period=None, report_period=REPORT_PERIOD) -> int:
    """``drake-flowfield live [SCENARIO.yaml]``: see the module's docstring and the README.

    The page to open is a :class:`~drake_flowfield.robot.live_page.LivePage` beside
    ``meshcat`` (its address printed): Meshcat's page with the controls open, the keys
    and the gamepad mapping, the achieved realtime rate and, at the end, how the run
    ended and what was written.

    ``meshcat`` defaults to :func:`open_meshcat`'s; ``cfg`` is made live by
    :func:`live_scenario` (with ``weighting`` and ``torque_period``); the other
    keywords are :func:`run_live`'s (``report_period`` too), ``html`` (write a replay) and
    ``open_browser``.
    """
    from drake_flowfield.experiments.teaching import teach_and_learn
    from drake_flowfield.robot.live_page import LivePage

    progress = Progress()
    cfg = live_scenario(cfg, weighting=weighting, torque_period=torque_period)
    meshcat = open_meshcat() if meshcat is None else meshcat
    page = LivePage(meshcat)
    url = page.url
    progress(f"Live page: open {url} in a browser (Meshcat's own page: {meshcat.web_url()})")
    if open_browser:
        import webbrowser

        webbrowser.open(url)
    demos_by_skill, per_scheme = teach_and_learn(cfg, out, progress, jobs=2)
    skills = per_scheme[cfg.weighting]
    for s in cfg.skills:
        if not s.file:
            skills[s.name].save(out / f"skill_{s.name}_{cfg.weighting}.json")

    def tell(text):                         # the terminal, and the page's last event
        progress(text)
        page.note(text)
    loop = build_live_loop(cfg, skills, demos_by_skill, meshcat, on_message=tell)
    progress(f"skills {', '.join(s.name for s in cfg.skills)}, {cfg.weighting} weights, "
             f"{loop.field.n_components_} regions; speed bound {cfg.max_speed:g} m/s; torque "
             f"loop {cfg.torque_period * 1e3:g} ms, field {cfg.field_period * 1e3:g} ms, "
             f"plant step {cfg.time_step * 1e3:g} ms")
    progress(f"ready at {url}: sliders and keys move the hand's target (S/W: x, arrows: y "
             "and z), G grasps, R releases, C makes the next grasp a correction, Stop ends; "
             "Ctrl-C here ends too")
    try:
        return _run_and_write(cfg, out, meshcat, page, loop, skills, demos_by_skill, progress,
                              html, realtime_rate=realtime_rate, duration=duration, wait=wait,
                              report_period=report_period)
    finally:
        page.close()


def _run_and_write(cfg, out, meshcat, page, loop, skills, demos_by_skill, progress, html,
                   **run):
    """Run, tell the page how the run ended and what was written, write the run file and
    each skill a correction refined (``<skill>_refined.json``)."""
    from drake_flowfield.experiments.runs import refined_skills, write_replay, write_run

    page.update("waiting", "waiting for a browser to connect (the simulation starts then)")
    with _Interrupts() as interrupts:
        result = run_live(loop, interrupted=lambda: interrupts.flag, report=progress,
                          status=lambda t, rate: page.update(
                              "running", sim_time=t, realtime_rate=rate), **run)
    how = {"stop": "Stop pressed", "interrupt": "interrupted", "duration": "duration reached"}
    ended = (f"{how[result.reason]} at t = {result.sim_time:.2f} s; achieved realtime rate "
             f"{result.realtime_rate:.2f} over the run")
    progress(ended)
    logs = result.logs
    if len(logs["t"]) == 0:
        progress("nothing was simulated; no run file written")
        page.update("ended", f"The run is over: {ended}. Nothing was simulated; no run file "
                             "was written.", result.sim_time, result.realtime_rate)
        _let_the_page_read(meshcat, page)
        return 0
    path = write_run(out, cfg, logs, extra=LIVE_EXTRA_KEYS)
    written = [path] + [skill.save(out / f"{name}_refined.json")
                        for name, skill in refined_skills(cfg, skills, logs).items()]
    page.update("ended", f"The run is over: {ended}. Its file: {path}" + "".join(
        f"; {p.name}" for p in written[1:]) + ". You can close this page.", result.sim_time,
        result.realtime_rate)
    for p in written:
        progress(f"wrote {p}")
    progress(_summary(logs))
    if html:
        replay = write_replay(out, f"{cfg.name}_{cfg.weighting}", logs, demos_by_skill,
                              cfg.weighting)
        progress(f"wrote {replay}")
    meshcat.DeleteAddedControls()
    _let_the_page_read(meshcat, page)
    return 0


def _let_the_page_read(meshcat, page):
    """Keep the page up until a connected browser has read how the run ended."""
    if meshcat.GetNumActiveConnections() > 0:
        page.wait_read(PAGE_LINGER)
