"""The one switch between compiled and plain-numpy physics.

Physics kernels (plants, discrete controllers, the closed-loop simulation loops) are written
once, in the subset of numpy that numba compiles: 2-D batched float64 arrays ``(batch, n)``,
element-wise arithmetic, slicing, ``np.empty``/``np.zeros``, ufuncs, explicit loops, packed
parameter vectors instead of objects. :func:`kernel` compiles such a function with
``numba.njit(cache=True)`` so a whole population is simulated in compiled code.

Set the environment variable ``PIDGYM_PURE_NUMPY=1`` *before importing pidgym* to run the
very same source as ordinary Python/numpy instead. That interpreted run is the readable
reference the test suite compares the compiled path against (to 1e-10 relative).

:func:`kernel` is :func:`kernel` with ``error_model="numpy"``, for helpers inlined
into loops that the compiler vectorises. :func:`parallel_kernel` (``parallel=True``) and
:data:`prange` (``numba.prange`` compiled, ``range`` in the reference) spread independent rows
over the numba threads.

On-disk cache: numba checks a cached kernel only against its own source file, so a kernel
that inlines kernels of other modules could be loaded stale after those changed. The cache
validation of pidgym's kernels therefore also includes :func:`kernel_source_stamp`, a hash of
every kernel module (see :data:`DEPENDENCY_AWARE_CACHE`).
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

PURE_NUMPY: bool = os.environ.get("PIDGYM_PURE_NUMPY", "0").strip().lower() in {"1", "true", "yes"}

try:  # numba is a runtime dependency, but keep the reference path usable without it
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only on broken installs
    _numba = None

_PACKAGE_ROOT = os.path.dirname(os.path.abspath(__file__))
_KERNEL_MARKERS = (b"pidgym.jit", b"from pidgym import jit")


def kernel_modules() -> list[str]:
    """Every module of the package that defines compiled kernels (it imports this module),
    plus this module: the sources every cached kernel may inline (relative paths, sorted)."""
    out = ["jit.py"]
    for dirpath, _, files in os.walk(_PACKAGE_ROOT):
        for f in files:
            if not f.endswith(".py"):
                continue
            path = os.path.join(dirpath, f)
            with open(path, "rb") as fh:
                text = fh.read()
            if any(m in text for m in _KERNEL_MARKERS):
                out.append(os.path.relpath(path, _PACKAGE_ROOT))
    return sorted(set(out))


@functools.lru_cache(maxsize=1)
def kernel_source_stamp() -> bytes:
    """SHA-256 over the contents of every kernel module (:func:`kernel_modules`).

    numba's on-disk cache (``cache=True``) is validated only against the source file of the
    function itself, so a kernel that calls (and inlines) a kernel of *another* module would
    be loaded stale after that other module changed. pidgym adds this stamp to the cache
    validation of its own kernels, so editing any kernel module recompiles every pidgym kernel
    once, and a clean clone (CI) compiles once and then loads from the cache. Modules that
    define no kernel (the CLI, the reports, code export) do not invalidate the cache.
    """
    h = hashlib.sha256()
    paths = [os.path.join(_PACKAGE_ROOT, rel) for rel in kernel_modules()]
    for path in paths:
        h.update(os.path.relpath(path, _PACKAGE_ROOT).encode())
        with open(path, "rb") as fh:
            h.update(hashlib.sha256(fh.read()).digest())
    return h.digest()


def _install_dependency_aware_cache() -> bool:
    """Make numba's cache locators include :func:`kernel_source_stamp` for pidgym sources.

    Uses numba's (private) locator classes; if they are not where numba 0.57-0.68 keeps them,
    nothing is changed and the default per-file validation applies.
    """
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):  # pragma: no cover - numba layout changed
        return False
    if any(getattr(c, "_pidgym_stamp", False) for c in classes):
        return True

    def wrap(base: type) -> type:
        def get_source_stamp(self):  # noqa: ANN001, ANN202
            stamp = base.get_source_stamp(self)
            py_file = os.path.abspath(getattr(self, "_py_file", "") or "")
            if py_file.startswith(_PACKAGE_ROOT + os.sep):
                return (stamp, kernel_source_stamp())
            return stamp

        return type(f"Pidgym{base.__name__}", (base,), {"get_source_stamp": get_source_stamp,
                                                       "_pidgym_stamp": True})  # fmt: skip

    try:
        classes[:] = [wrap(c) if hasattr(c, "get_source_stamp") else c for c in classes]
    except Exception:  # pragma: no cover - be conservative with a private API
        return False
    return True


DEPENDENCY_AWARE_CACHE: bool = (
    False if (PURE_NUMPY or _numba is None) else _install_dependency_aware_cache()
)
"""Whether the dependency-aware cache validation of :func:`kernel_source_stamp` is active."""


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (``cache=True``) unless the pure-numpy reference is selected.

    ``error_model="numpy"``: a float division by zero gives inf/NaN as in numpy (and as in the
    reference, which divides numpy scalars) instead of a ``ZeroDivisionError`` check; that check
    is a branch in every division, and a branch stops LLVM from vectorising a loop over rows.
    """
    if PURE_NUMPY or _numba is None:
        return fn
    return _numba.njit(cache=True, error_model="numpy")(fn)  # type: ignore[return-value]


def inline_kernel(fn: F) -> F:
    """A small row helper for hot loops: :func:`kernel` inlined into its callers
    at numba-IR level (``inline="always"``), so the loops over rows that call it are
    straight-line code the compiler can vectorise (an out-of-line call, with its reference
    counting, keeps a loop scalar).

    ``fn`` may be an already compiled kernel (its Python source is re-used, e.g. a controller
    helper that other kernels call out of line).
    """
    fn = getattr(fn, "py_func", fn)
    if PURE_NUMPY or _numba is None:
        return fn
    return _numba.njit(cache=True, inline="always", error_model="numpy")(fn)  # type: ignore[return-value]


def parallel_kernel(fn: F) -> F:
    """Like :func:`kernel` but with ``parallel=True`` (``numba.prange`` loops use all cores)."""
    if PURE_NUMPY or _numba is None:
        return fn
    return _numba.njit(cache=True, parallel=True, error_model="numpy")(fn)  # type: ignore[return-value]


if PURE_NUMPY or _numba is None:
    prange = range
    """Plain ``range`` in the reference; ``numba.prange`` when compiled (import it from here:
    numba only recognises its own ``prange`` object inside a kernel)."""
else:
    prange = _numba.prange  # type: ignore[assignment,misc]


def is_compiled() -> bool:
    """Whether kernels are numba-compiled in this process."""
    return not PURE_NUMPY and _numba is not None
