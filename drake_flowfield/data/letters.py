"""The handwritten letters A and B bundled with the package.

Human demonstrations from the ``2Dletters`` data set of pbdlib (Idiap Research
Institute and Italian Institute of Technology, MIT licence); see
``drake_flowfield/data/2Dletters/SOURCE.md``. Each letter is a list of
demonstrations of 200 samples in 2-D, written at a sample period of 0.01 s
(the files' velocities are the positions' differences divided by 0.01).
Units are not stated by the source; the letters span about 15 units, most
likely centimetres.

As written, both letters cross themselves, which a first-order field cannot
represent in 2-D (docs/method.md, section 8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.io

from drake_flowfield._validate import InputError
from drake_flowfield.resources import data_dir

__all__ = ["Letter", "load_letter", "LETTERS", "LETTER_DT"]

#: Letters bundled with the package.
LETTERS = ("A", "B")
#: Sample period of the bundled letters [s].
LETTER_DT = 0.01


@dataclass(frozen=True)
class Letter:
    """Demonstrations of one letter.

    Attributes
    ----------
    name : str
    demos : list of ndarray, each shape (T, 2)
        Positions [source units, about cm].
    dt : float
        Sample period [s].
    """

    name: str
    demos: list
    dt: float = LETTER_DT


def load_letter(name: str) -> Letter:
    """Load letter ``"A"`` or ``"B"`` as a list of (200, 2) position arrays."""
    key = str(name).upper()
    if key not in LETTERS:
        raise InputError(f"name: unknown letter {name!r}; the package bundles {', '.join(LETTERS)}")
    path = data_dir() / "2Dletters" / f"{key}.mat"
    mat = scipy.io.loadmat(path, simplify_cells=True)
    demos = [np.ascontiguousarray(np.asarray(d["pos"], dtype=float).T) for d in mat["demos"]]
    return Letter(name=key, demos=demos)
