"""drake_flowfield: flow fields with independent weights for safe pHRI.

The package is in layers, each importing only those below it:
:mod:`drake_flowfield.data` (demonstration files, the bundled letters, the
LASA loader) and :mod:`drake_flowfield.learning` (:class:`FlowField`, GMR, the
speed bound, covariance gains) import no Drake; :mod:`drake_flowfield.robot`
(the arm models, the Drake systems, the diagram builders) uses them;
:mod:`drake_flowfield.experiments` (scenarios, teaching, runs, metrics,
figures) uses all three; :mod:`drake_flowfield.bench` and the command line
(:mod:`drake_flowfield.cli`) sit on top. Importing this package does not
import Drake. :class:`InputError` (a ValueError) is what a caller's bad input
raises in every layer.
"""

#: The package's version (pyproject.toml reads it from here).
__version__ = "0.2.0"

from drake_flowfield._validate import InputError  # noqa: E402
from drake_flowfield.data.demos import (demonstrations_to_xy, differentiate,  # noqa: E402
                                        load_demonstrations, save_demonstrations)
from drake_flowfield.data.letters import load_letter  # noqa: E402
from drake_flowfield.learning.flowfield import WEIGHTINGS, FlowField  # noqa: E402
from drake_flowfield.learning.learn import learn_from_demonstrations  # noqa: E402

__all__ = ["FlowField", "InputError", "WEIGHTINGS", "demonstrations_to_xy", "differentiate",
           "learn_from_demonstrations", "load_demonstrations", "load_letter",
           "save_demonstrations", "__version__"]
