"""drake_flowfield: flow fields with independent weights for safe pHRI.

The learning core (:class:`FlowField`, the demonstration helpers and the
bundled letters) is plain numpy/scipy/scikit-learn; importing this package
does not import Drake. The Drake systems live in :mod:`drake_flowfield.systems`.
"""

__version__ = "0.1.0"
