"""The compiled kernels' switchboard (numba): whether they are used, compiling, failures.

The field at one point (:mod:`drake_flowfield.learning._field_kernel`) and the
impedance law's arithmetic (:mod:`drake_flowfield.robot._law_kernel`) are
written once, in plain Python loops that numba compiles. This module decides
whether the compiled versions run: numba imports and the environment does not
set ``DRAKE_FLOWFIELD_NUMBA=0``; :data:`ENABLED` says which (tests switch it).
The first call in a process compiles every registered kernel (slow the first time,
then cached on disk); a kernel module imported later has its warmup run at the
next call. A failure of numba itself (it does not import, a kernel does not
compile, or a compiled call raises one of numba's own errors,
``numba.core.errors.NumbaError``) only warns (one RuntimeWarning): from then on
:func:`call` runs each kernel's plain-Python version, the same function
uncompiled (``kernel.py_func``): the same formulas, much slower. Any other
exception of a compiled call (a bug, or a wrong argument that reached the
kernel) is the caller's and propagates; numba stays on. No Drake import.
"""

from __future__ import annotations

import os
import types
import warnings

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None
except Exception as err:  # pragma: no cover - a broken install must not break the package
    warnings.warn(f"numba failed to import ({err}); the kernels run uncompiled",
                  RuntimeWarning, stacklevel=2)
    numba = None

__all__ = ["AVAILABLE", "ENABLED", "NUMBA_ERRORS", "call", "disable", "elementwise", "jit",
           "module_caller",
           "pure_python_twins", "jitable",
           "python_version", "ready", "register_warmup"]

#: numba is importable.
AVAILABLE = numba is not None
#: The kernels are used (numba importable and not switched off).
ENABLED = AVAILABLE and os.environ.get("DRAKE_FLOWFIELD_NUMBA", "1") != "0"
#: The exceptions of a compiled call that are numba's failures (typing, lowering,
#: internal errors), not the caller's: empty without numba.
NUMBA_ERRORS = (numba.core.errors.NumbaError,) if AVAILABLE else ()
# None: warmups are pending (none run yet, or one registered since); True: all
# registered warmups have run; False: compiling failed (the kernels stay off).
_READY = None
_WARMUPS = []       # every registered warmup, in order
_WARMED = set()     # the warmups that have run


def jit(fn):
    """``numba.njit(cache=True)`` where numba is available, else ``fn`` itself."""
    if not AVAILABLE:
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except Exception:  # pragma: no cover - e.g. no writable cache folder: compile per process
        return numba.njit(nogil=True)(fn)


def jitable(fn):
    """``fn`` itself, made callable from the compiled kernels where numba is available.

    ``numba.extending.register_jitable``: a Python call runs ``fn`` as written
    (no dispatch, no compiling); a kernel that calls it compiles it inline for
    its argument types. For small scalar helpers that plain Python and the
    kernels share (:mod:`drake_flowfield._smoothstep`). A kernel's disk cache
    is keyed on its own source file only: after changing ``fn``, touch the
    kernels' modules (or delete their ``*.nbi``/``*.nbc`` cache files).
    """
    if not AVAILABLE:
        return fn
    from numba.extending import register_jitable

    return register_jitable(fn)


def register_warmup(fn):
    """Register ``fn()``, which calls a kernel with its callers' argument layouts.

    It runs at the next :func:`ready` (or :func:`call`), also when the kernels
    registered before it have been compiled already.
    """
    global _READY
    _WARMUPS.append(fn)
    if _READY:
        _READY = None
    return fn


def python_version(kernel):
    """The plain-Python function a kernel was compiled from (``kernel`` itself if not compiled)."""
    return getattr(kernel, "py_func", kernel)


def call(kernel, *args):
    """``kernel(*args)``, compiled while the kernels are enabled, else uncompiled.

    A failure of numba in the compiled call (one of :data:`NUMBA_ERRORS`, e.g.
    a typing error while compiling for new argument types) switches the kernels
    off (:func:`disable`, one RuntimeWarning) and the call is made again
    uncompiled, so a control loop never stops on numba. Any other exception
    propagates, and the kernels stay on.
    """
    if ENABLED and (_READY or ready()):
        try:
            return kernel(*args)
        except NUMBA_ERRORS as err:
            disable(err)
    return python_version(kernel)(*args)


def elementwise(kernel, x, *args, outputs: int = 1):
    """``kernel(flat, *args, *outs)`` over ``x`` flattened (float64) by :func:`call`, with
    ``outputs`` new arrays of ``x``'s shape that it fills element by element; returns the
    one array, or a tuple of them."""
    x = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(x).reshape(-1)
    outs = [np.empty(flat.size) for _ in range(outputs)]
    call(kernel, flat, *args, *outs)
    shaped = tuple(out.reshape(x.shape) for out in outs)
    return shaped[0] if outputs == 1 else shaped


def disable(err) -> None:
    """Switch the kernels off after a failure at run time, with a RuntimeWarning."""
    global ENABLED
    ENABLED = False
    warnings.warn(f"numba kernel failed ({type(err).__name__}: {err}); the kernels run "
                  "uncompiled from now on", RuntimeWarning, stacklevel=3)


def ready() -> bool:
    """True once the registered kernels have compiled (the first call compiles them).

    Runs each registered warmup that has not run yet (those of a kernel module
    imported after the first call too). If compiling fails (an unsupported
    numba: any exception of a warmup, whose arguments are the kernels' own),
    :data:`ENABLED` is switched off with a RuntimeWarning and the kernels run
    uncompiled, so a control loop never stops on it.
    """
    global _READY, ENABLED
    if _READY is None:
        try:
            for warmup in list(_WARMUPS):
                if warmup not in _WARMED:
                    warmup()
                    _WARMED.add(warmup)
            _READY = True
        except Exception as err:  # errors of compiling: any, depending on the installed numba
            _READY = False
            ENABLED = False
            warnings.warn(f"numba kernels failed to compile ({type(err).__name__}: {err}); "
                          "the kernels run uncompiled", RuntimeWarning, stacklevel=2)
    return _READY


def pure_python_twins(namespace: dict, names) -> dict:
    """name -> the plain-Python version of each compiled function ``names`` of a kernel
    module (its ``globals()``), calling one another's plain versions.

    A compiled function's ``py_func`` still calls the compiled helpers (they
    are the module's globals); these copies share a namespace in which every
    helper is its ``py_func`` too, so nothing in them needs numba.
    """
    twins = dict(namespace)
    for name, value in namespace.items():
        fn = getattr(value, "py_func", None)
        if fn is not None:
            twins[name] = types.FunctionType(fn.__code__, twins, fn.__name__,
                                             fn.__defaults__, fn.__closure__)
    return {name: twins[name] for name in names if callable(twins.get(name))}


def module_caller(namespace: dict, pure: dict):
    """A kernel module's ``call(name, *args)``: its function ``name`` compiled, or its
    plain-Python twin (``pure``) where numba is off or fails (as :func:`call`)."""
    def call_(name: str, *args):
        if ENABLED and (_READY or ready()):
            try:
                return namespace[name](*args)
            except NUMBA_ERRORS as err:
                disable(err)
        return pure[name](*args)
    return call_
