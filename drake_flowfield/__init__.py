"""drake_flowfield: flow fields with independent weights for safe pHRI.

The learning core (:class:`FlowField`, the demonstration helpers and the
bundled letters) is plain numpy/scipy/scikit-learn; importing this package
does not import Drake. The Drake systems live in :mod:`drake_flowfield.systems`.
"""

from .demos import demonstrations_to_xy, differentiate
from .flowfield import WEIGHTINGS, FlowField
from .letters import load_letter

__version__ = "0.1.0"

__all__ = ["FlowField", "WEIGHTINGS", "demonstrations_to_xy", "differentiate", "load_letter"]
