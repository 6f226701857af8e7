"""The one switch between compiled and plain-numpy physics.

Physics kernels (plants, discrete controllers, the closed-loop simulation loops) are written
once, in the subset of numpy that numba compiles: 2-D batched float64 arrays ``(batch, n)``,
element-wise arithmetic, slicing, ``np.empty``/``np.zeros``, ufuncs, explicit loops, packed
parameter vectors instead of objects. :func:`kernel` compiles such a function with
``numba.njit(cache=True)`` so a whole population is simulated in compiled code.

Set the environment variable ``PIDGYM_PURE_NUMPY=1`` *before importing pidgym* to run the
very same source as ordinary Python/numpy instead. That interpreted run is the readable
reference the test suite compares the compiled path against (to 1e-10 relative).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

PURE_NUMPY: bool = os.environ.get("PIDGYM_PURE_NUMPY", "0").strip().lower() in {"1", "true", "yes"}

try:  # numba is a runtime dependency, but keep the reference path usable without it
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only on broken installs
    _numba = None


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (``cache=True``) unless the pure-numpy reference is selected."""
    if PURE_NUMPY or _numba is None:
        return fn
    return _numba.njit(cache=True)(fn)  # type: ignore[return-value]


def parallel_kernel(fn: F) -> F:
    """Like :func:`kernel` but with ``parallel=True`` (``numba.prange`` loops use all cores)."""
    if PURE_NUMPY or _numba is None:
        return fn
    return _numba.njit(cache=True, parallel=True)(fn)  # type: ignore[return-value]


if PURE_NUMPY or _numba is None:
    prange = range
    """Plain ``range`` in the reference; ``numba.prange`` when compiled (import it from here:
    numba only recognises its own ``prange`` object inside a kernel)."""
else:
    prange = _numba.prange  # type: ignore[assignment,misc]


def is_compiled() -> bool:
    """Whether kernels are numba-compiled in this process."""
    return not PURE_NUMPY and _numba is not None
