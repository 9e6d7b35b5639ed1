"""numba's ``njit`` when numba is installed (the ``fast`` extra), the plain function otherwise.

The compiled kernels (allocation step, envelope SOCP, trajectory sampling) are written as scalar
Python on numpy arrays, so the same source runs uncompiled: same results, about 100x slower.
The simulator requires numba for its real-time loop; the ground station does not install it.
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import Any, TypeVar, cast

numba: ModuleType | None
try:
    import numba
except ImportError:  # the ground station's install: no compiler, plain Python kernels
    numba = None

F = TypeVar("F", bound=Callable[..., Any])

HAVE_NUMBA = numba is not None


def njit(fn: F) -> F:
    """Compile ``fn`` with numba (cached, GIL released) when available, else return it as is."""
    if numba is None:
        return fn
    return cast(F, numba.njit(cache=True, nogil=True)(fn))
