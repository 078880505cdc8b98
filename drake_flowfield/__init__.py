"""drake_flowfield: flow fields with independent weights for safe pHRI.

The learning core (:class:`FlowField`, the demonstration helpers and the
bundled letters) is plain numpy/scipy/scikit-learn; importing this package
does not import Drake. The Drake systems live in :mod:`drake_flowfield.robot.systems`.
"""

from drake_flowfield.data.demos import demonstrations_to_xy, differentiate
from drake_flowfield.learning.flowfield import WEIGHTINGS, FlowField
from drake_flowfield.data.letters import load_letter

__version__ = "0.1.0"

__all__ = ["FlowField", "WEIGHTINGS", "demonstrations_to_xy", "differentiate", "load_letter"]
