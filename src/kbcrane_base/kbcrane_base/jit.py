"""numba when it is installed, plain Python otherwise (same results, far slower).

Why numba: the plant is a few hundred scalar operations per crane and step with branches
(deadband, counterbalance, stiction, end stops). Vectorized NumPy pays a fixed overhead per
array operation whatever the size, so one crane or a batch of 64 is overhead-bound (figures:
docs/measurements.md, 'numba and the sim kernel'). Compiled functions are cached on disk
(``cache=True``), so only the first process after a change pays the compile time.
Set ``KBCRANE_SIM_NO_JIT=1`` to run the plain-Python path (debugging, coverage).
"""

from __future__ import annotations

import os
from typing import Any, Callable, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    if os.environ.get("KBCRANE_SIM_NO_JIT") == "1":
        raise ImportError("disabled by KBCRANE_SIM_NO_JIT=1")
    from numba import njit as _njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    _njit = None
    HAVE_NUMBA = False


def jit(fn: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``fn`` with numba (nopython, cached, no GIL) when available.

    ``@jit(inline=True)``: inline the function at numba-IR level into its compiled callers.
    The kernel's helpers (valve, hydraulics, mechanics, the substep) take array views; called
    as functions, each call passes the array structs and pays atomic reference-count updates
    on them (figures: docs/measurements.md, 'numba and the sim kernel'). Called from
    Python an inlined function still compiles and runs on its own.
    """
    if fn is None:
        return lambda f: jit(f, inline=inline)
    if _njit is None:
        return fn
    # No fastmath: strict IEEE rounding keeps results reproducible across machines. The
    # error model "numpy" drops the per-division zero checks (every divisor is validated
    # non-zero by SimParams.validate); results are bit-identical and faster (figures:
    # docs/measurements.md, 'numba and the sim kernel').
    return _njit(cache=True, nogil=True, error_model="numpy", inline="always" if inline else "never")(fn)
