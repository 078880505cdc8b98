"""Self-contained HTML replays of logged runs (Meshcat's StaticHtml).

The arm is replayed from its logged joint angles, not re-simulated: a plant of
the same model (and the board) is posed at each frame and published into a
Meshcat animation, which ``Meshcat.StaticHtml()`` writes as one HTML file with
its scripts inlined, so that it opens offline in a browser. Lines (the
demonstrations, the tip path) are drawn as static geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, Rgba
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_flowfield._files import atomic_write_text
from drake_flowfield._validate import InputError, positive_finite
from drake_flowfield.robot.arm import WAM_BOARD, WAM_MODEL_URL, AddArm, AddWritingBoard

__all__ = ["write_html_replay"]

_MESHCAT = None


def _meshcat() -> Meshcat:
    """One Meshcat server per process (each opens a local port), cleared per replay."""
    global _MESHCAT
    if _MESHCAT is None:
        _MESHCAT = Meshcat()
    _MESHCAT.Delete()              # the scene under /drake
    _MESHCAT.Delete("/lines")      # the lines of an earlier replay
    _MESHCAT.DeleteRecording()
    return _MESHCAT


def write_html_replay(path, t, q, *, model=WAM_MODEL_URL, with_board=True, board=WAM_BOARD,
                      lines=None, fps: float = 30.0) -> Path:
    """Write an offline HTML replay of a logged run.

    Parameters
    ----------
    path : path-like
        The ``.html`` file to write (its folder must exist). Written to a
        temporary file first and renamed into place.
    t : array, shape (N,)
        Log times [s], increasing.
    q : array, shape (N, nq)
        Logged joint angles [rad] of the arm.
    model : str
        The arm's model file or URL (default the WAM).
    with_board, board
        Show the writing board.
    lines : dict of str -> (array (M, 3), (r, g, b, a)), optional
        Polylines to draw, world frame [m]: e.g. the demonstrations and the
        tip path.
    fps : float, default 30
        Frames per second of the animation (the log is sampled at these
        times, nearest earlier sample).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        On shapes that do not match the model, non-finite or non-increasing
        times, a missing folder.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"path: the folder {str(path.parent)!r} does not exist")
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    if len(t) < 1 or q.ndim != 2 or q.shape[0] != len(t):
        raise InputError(f"q: expected shape (N, nq) with N = len(t) = {len(t)}, got {q.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError("t: must be finite and increasing")
    fps = positive_finite(fps, "fps")
    if not np.any(np.all(np.isfinite(q), axis=1)):
        raise InputError("q: no row of the log is finite; nothing to replay")

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    instance = AddArm(plant, model)
    if with_board:
        AddWritingBoard(plant, board)
    plant.Finalize()
    nq = plant.num_positions(instance)
    if q.shape[1] != nq:
        raise InputError(f"q: the model has {nq} joints, the log {q.shape[1]}")
    meshcat = _meshcat()
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)

    visualizer.StartRecording(set_transforms_while_recording=False)
    frames = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    rows = np.clip(np.searchsorted(t, frames, side="right") - 1, 0, len(t) - 1)
    for time, i in zip(frames, rows):
        if not np.all(np.isfinite(q[i])):
            continue
        context.SetTime(float(time))
        plant.SetPositions(plant_context, instance, q[i])
        diagram.ForcedPublish(context)
    visualizer.StopRecording()
    visualizer.PublishRecording()
    for name, (points, rgba) in (lines or {}).items():
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(f"lines[{name!r}]: expected an (M, 3) array, got {points.shape}")
        points = points[np.all(np.isfinite(points), axis=1)]
        if len(points) < 2:
            raise InputError(f"lines[{name!r}]: needs at least 2 finite points")
        meshcat.SetLine(f"/lines/{name}", np.ascontiguousarray(points.T), 2.0,
                        Rgba(*map(float, rgba)))
    html = meshcat.StaticHtml()
    return atomic_write_text(path, html)
