"""The built-in letters A and B on the WAM's writing board.

Where each letter is drawn (its centre on the drawing plane of
:data:`drake_flowfield.robot.arm.WAM_BOARD`), its human demonstrations as 3-D
pen paths with pen lifts (:mod:`drake_flowfield.data.strokes`), and the pooled
A + B field learned from those paths directly, without the simulated teaching
(:func:`letters_field`: the field of the performance benchmarks and of the
robot tests; the demo teaches in simulation instead, see
:mod:`drake_flowfield.experiments.teaching`).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._validate import InputError
from drake_flowfield.data.demos import demonstrations_to_xy
from drake_flowfield.data.letters import load_letter
from drake_flowfield.data.strokes import BoardFrame, letter_to_board
from drake_flowfield.learning.flowfield import FlowField

__all__ = ["LETTER_Y", "LETTER_Z", "PEN_LIFT", "letter_center", "letter_paths", "letters_field"]

#: Board positions of the letters' centres in the world frame [m] (x: drawing plane).
LETTER_Y = {"A": 0.13, "B": -0.13}
LETTER_Z = 0.43
#: Height of one layer of pen lift [m]: a stroke that crosses an earlier one passes this
#: far above it, so that the two strokes' regions (about 4 cm wide) do not blend.
PEN_LIFT = 0.05


def letter_center(name: str) -> np.ndarray:
    """World position (3,) [m] of a built-in letter's centre on the drawing plane."""
    from drake_flowfield.robot.arm import WAM_BOARD

    return np.array([WAM_BOARD.drawing_x, LETTER_Y[name], LETTER_Z])


def letter_paths(name: str, n: int, height: float, *, lift_height: float = PEN_LIFT,
                 min_down: float = 0.04):
    """The first ``n`` human demonstrations of a letter as 3-D pen paths on the board.

    Returns
    -------
    paths : list of ndarray, each shape (T, 3)
        Pen-tip positions p_WT [m] in the world frame, ``height`` [m] tall, the pen
        lifted by ``lift_height`` [m] per layer at the same fractions of the arc in
        every demonstration, at most ``MAX_LIFT_SPEED`` in the handwriting's time,
        kept up across touch-downs shorter than ``min_down`` [m]
        (:func:`~drake_flowfield.data.strokes.letter_to_board`).
    dt : float
        Sample period of the handwriting [s].
    """
    letter = load_letter(name)
    if n > len(letter.demos):
        raise InputError(f"teaching.demonstrations: letter {name} has only "
                         f"{len(letter.demos)} demonstrations, asked for {n}")
    board = BoardFrame(origin_W=letter_center(name))
    return letter_to_board(letter.demos[:n], board, height=height, lift_height=lift_height,
                           min_down=min_down, dt=letter.dt), letter.dt


def letters_field(n_per_letter: int = 9, weighting: str = "independent", n_demos: int = 5):
    """The pooled A + B field on the WAM's board (K = 2 n_per_letter, d = 3).

    Returns
    -------
    field : FlowField
        The paper's fit (free local systems) on the human handwriting of the
        package (first ``n_demos`` demonstrations per letter), mapped to 3-D pen
        paths [m] on the board with 3 cm pen lifts, never bridged (the field the
        performance benchmarks time), slowed down 4 times.
    p_start_W : ndarray, shape (3,)
        Mean start point of A's paths, world frame [m].
    """
    fields, start = [], None
    for name in ("A", "B"):
        paths, dt = letter_paths(name, n_demos, height=0.16, lift_height=0.03, min_down=0.0)
        X, Xdot, groups = demonstrations_to_xy(paths, dt=dt * 4.0, smoothing_window=9,
                                               return_groups=True)
        fields.append(FlowField(n_per_letter, weighting, min_std=0.006).fit(X, Xdot, groups))
        if start is None:
            start = np.mean([p[0] for p in paths], axis=0)
    return FlowField.union(fields, names=["A", "B"]), start
