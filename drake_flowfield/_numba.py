"""The compiled kernels' switchboard (numba): whether they are used, compiling, failures.

The field at one point (:mod:`drake_flowfield.learning._field_kernel`) and the
impedance law's arithmetic (:mod:`drake_flowfield.robot._law_kernel`) are
written once, in plain Python loops that numba compiles. This module decides
whether the compiled versions run: numba imports and the environment does not
set ``DRAKE_FLOWFIELD_NUMBA=0``; :data:`ENABLED` says which (tests switch it).
The first call in a process compiles every registered kernel (slow the first time,
then cached on disk). Any failure of numba (import, compile, call) only warns
(one RuntimeWarning): from then on :func:`call` runs each kernel's plain-Python
version, the same function uncompiled (``kernel.py_func``): the same formulas,
much slower. No Drake import.
"""

from __future__ import annotations

import os
import warnings

try:
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None
except Exception as err:  # pragma: no cover - a broken install must not break the package
    warnings.warn(f"numba failed to import ({err}); the kernels run uncompiled",
                  RuntimeWarning, stacklevel=2)
    numba = None

__all__ = ["AVAILABLE", "ENABLED", "call", "disable", "jit", "python_version", "ready",
           "register_warmup"]

#: numba is importable.
AVAILABLE = numba is not None
#: The kernels are used (numba importable and not switched off).
ENABLED = AVAILABLE and os.environ.get("DRAKE_FLOWFIELD_NUMBA", "1") != "0"
_READY = None   # None: not tried yet; then True, or False if compiling failed
_WARMUPS = []


def jit(fn):
    """``numba.njit(cache=True)`` where numba is available, else ``fn`` itself."""
    if not AVAILABLE:
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except Exception:  # pragma: no cover - e.g. no writable cache folder: compile per process
        return numba.njit(nogil=True)(fn)


def register_warmup(fn):
    """Register ``fn()``, which calls a kernel with its callers' argument layouts."""
    _WARMUPS.append(fn)
    return fn


def python_version(kernel):
    """The plain-Python function a kernel was compiled from (``kernel`` itself if not compiled)."""
    return getattr(kernel, "py_func", kernel)


def call(kernel, *args):
    """``kernel(*args)``, compiled while the kernels are enabled, else uncompiled.

    A failure of the compiled call switches the kernels off (:func:`disable`,
    one RuntimeWarning) and the call is made again uncompiled, so a control
    loop never stops on numba.
    """
    if ENABLED and (_READY or ready()):
        try:
            return kernel(*args)
        except Exception as err:
            disable(err)
    return python_version(kernel)(*args)


def disable(err) -> None:
    """Switch the kernels off after a failure at run time, with a RuntimeWarning."""
    global ENABLED
    ENABLED = False
    warnings.warn(f"numba kernel failed ({type(err).__name__}: {err}); the kernels run "
                  "uncompiled from now on", RuntimeWarning, stacklevel=3)


def ready() -> bool:
    """True once the kernels have compiled (the first call compiles them).

    If compiling fails (an unsupported numba), :data:`ENABLED` is switched
    off with a RuntimeWarning and the kernels run uncompiled, so a control
    loop never stops on it.
    """
    global _READY, ENABLED
    if _READY is None:
        try:
            for warmup in _WARMUPS:
                warmup()
            _READY = True
        except Exception as err:  # pragma: no cover - depends on the installed numba
            _READY = False
            ENABLED = False
            warnings.warn(f"numba kernels failed to compile ({type(err).__name__}: {err}); "
                          "the kernels run uncompiled", RuntimeWarning, stacklevel=2)
    return _READY
