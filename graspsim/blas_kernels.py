"""One source of cross-machine differences removed: OpenBLAS's choice of kernels by CPU model.

OpenBLAS (loaded by numpy and scipy) picks its kernels when the library loads, from the CPU model
(``Haswell`` on AMD Zen, ``SkylakeX`` on an AVX-512 Xeon, ...). The kernels sum in different
orders, so the placement's and the sensing's small least-squares solves differ in the last bits,
and the closed loop turns that into another trial within a few hundred ticks (docs/design.md,
Determinism). Every x86-64 machine with AVX2 and FMA runs the ``Haswell`` kernels, so pinning
them makes those machines agree. The pin is an environment setting, so it only acts if it is
made before numpy first loads (importing ``graspsim`` or running a command of ``experiments``
first does it; the spawned workers inherit it); a setting of the user's own is kept, and
:func:`graspsim.fingerprint.platform_fingerprint` records which kernels were in use.
"""

from __future__ import annotations

import os
import platform
import sys

#: The kernel set pinned on x86-64 machines that have what it needs.
PINNED_KERNELS = "Haswell"
_NEEDS = ("avx2", "fma")


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def pin_openblas_kernels() -> bool:
    """Set ``OPENBLAS_CORETYPE`` to :data:`PINNED_KERNELS` unless it is set already, numpy is
    already loaded (too late), or the CPU is not an x86-64 with AVX2 and FMA; True if pinned."""
    if "OPENBLAS_CORETYPE" in os.environ or "numpy" in sys.modules:
        return False
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    if not set(_NEEDS) <= _cpu_flags():
        return False
    os.environ["OPENBLAS_CORETYPE"] = PINNED_KERNELS
    return True
