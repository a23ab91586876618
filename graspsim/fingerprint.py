"""The platform a record was made on: what "same seed, same record" depends on besides the seed.

A trial is bit-reproducible on one machine with one package set (docs/design.md, Determinism).
Across machines the closed loop amplifies last-bit differences of floating-point kernels chosen
for the CPU: OpenBLAS picks its kernels by CPU model at load time (``architecture`` below) and
numpy dispatches its SIMD loops by CPU feature level (``simd``). The fingerprint names those and
the versions of every numerical package on the per-tick path, so a record (``run.json``) or a
regression reference says where it was made, and the regression compares per-seed records only
where the fingerprints agree.
"""

from __future__ import annotations

import hashlib
import json
import platform
from functools import lru_cache
from importlib import metadata

#: Distributions whose arithmetic a trial's numbers depend on.
PACKAGES = ("numpy", "scipy", "mujoco", "pin", "daqp")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _simd() -> list[str]:
    """numpy's dispatched CPU feature levels found on this machine (e.g. X86_V3), else the
    features found; [] when numpy does not say."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # pragma: no cover - numpy < 2
        return []
    found = [name for name, on in umath.__cpu_features__.items() if on]
    levels = [name for name in found if name.startswith(("X86_V", "ASIMD", "SVE", "VSX"))]
    return levels or found


def _blas() -> list[str]:
    """The BLAS libraries loaded by numpy and scipy with the kernels they chose, e.g.
    ``openblas 0.3.30 Haswell``."""
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's)
    from threadpoolctl import threadpool_info

    return sorted(
        {
            f"{info.get('internal_api')} {info.get('version')} {info.get('architecture', '?')}"
            for info in threadpool_info()
            if info.get("user_api") == "blas"
        }
    )


@lru_cache(maxsize=1)
def platform_fingerprint() -> dict:
    """This process's platform: machine, CPU feature levels, BLAS kernels and package versions,
    with a short ``id`` (a hash of the rest) to compare by."""
    fields = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "simd": _simd(),
        "blas": _blas(),
        "packages": {name: _version(name) for name in PACKAGES},
    }
    digest = hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:12]
    return {"id": digest, **fields}
