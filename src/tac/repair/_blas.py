"""Cap the threads of the BLAS that numpy loaded (OpenBLAS), without threadpoolctl.

The supervisor's linear algebra is small (a few hundred channels); OpenBLAS worker threads
spin on it and cost more CPU than they save, so the supervisor runs BLAS on one thread.
"""

from __future__ import annotations

import ctypes
import functools

__all__ = ["limit_blas_threads"]

_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
    "MKL_Set_Num_Threads",
)


@functools.cache
def _libs() -> tuple[str, ...]:
    try:
        with open("/proc/self/maps") as fh:
            paths = {ln.split()[-1] for ln in fh if "blas" in ln.lower() or "mkl" in ln.lower()}
    except OSError:
        return ()
    return tuple(sorted(p for p in paths if p.endswith(".so") or ".so." in p))


def limit_blas_threads(n: int) -> bool:
    """Set the thread count of every loaded OpenBLAS/MKL; True if one was found."""
    import numpy  # noqa: F401  - make sure numpy's BLAS is loaded

    done = False
    for path in _libs():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(n))
                done = True
                break
    return done
