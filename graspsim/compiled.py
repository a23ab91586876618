"""The per-tick path's compiled kernels: numba's ``njit``, its cache outside the package.

A control tick makes a few hundred numpy calls on 3-vectors and small matrices, each costing
microseconds of dispatch for nanoseconds of arithmetic (docs/results.md, "Where a trial's time
goes"). The kernels of sensing, grouping, the contact memory, the task rows, the QP's bounds,
the collision limit's broad and narrow phase (the narrow phase calls MuJoCo's own C function,
:func:`geom_distance`, from the compiled loop) and the stop check are therefore loops over
floats compiled with numba (:func:`kernel`); each has a readable numpy reference in the tests
(tests/test_compiled_kernels.py, tests/test_compiled_collision.py), checked against both the
compiled function and its Python source (``kernel.py_func``) on random inputs. They compute
what numpy computed in the same order (:func:`fma` where numpy's small matrix products fuse),
so the records keep their bits.

The compiled code is cached on disk so that only the first run on a machine compiles (about
:data:`FIRST_COMPILE_S` seconds of CPU for all the kernels; a later process loads them in a
fraction of a second). The cache lives in ``$NUMBA_CACHE_DIR`` if the user set it, else in
graspsim's own cache (``$GRASPSIM_CACHE``, else ``$XDG_CACHE_HOME/graspsim``, else
``~/.cache/graspsim``) under ``numba/``: never beside the sources, so an installed wheel writes
nothing into site-packages. Where that directory cannot be written the kernels compile in memory
each run. numba keys a cached kernel on its module file's time stamp and its own bytecode, so a
kernel reads only constants of its own module (a constant imported from elsewhere would be
frozen at its first compilation), and a change of :func:`kernel`'s options needs the cache
cleared.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import TypeVar

import mujoco
from llvmlite import binding, ir
from numba import njit, types
from numba.core import cgutils, config
from numba.extending import intrinsic, overload

from graspsim.user_objects import cache_dir

#: CPU seconds the first run on a machine spends compiling every kernel (measured 2026-12-22 on
#: the shared 2-core machine of docs/results.md: a 50-tick trial from a cold cache against a
#: warm one, 4.0-4.4 s of CPU, 10-11 s of wall time under a load of 14; with the collision
#: limit's and the stop check's kernels 5.3-5.4 s against 3.8-4.1 s without them, a load of 5-6).
#: A process with a warm cache pays about 0.5 s of CPU more than before the kernels: numba's
#: import (0.45 s) and the cached kernels' load.
FIRST_COMPILE_S = 5.4

F = TypeVar("F", bound=Callable)


def kernel_cache_dir() -> Path:
    """Where the compiled kernels are cached: ``$NUMBA_CACHE_DIR`` (numba's own setting) if
    set, else :func:`graspsim.user_objects.cache_dir` / ``numba``."""
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR)
    return cache_dir() / "numba"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return path.is_dir() and _probe(path)


def _probe(path: Path) -> bool:
    import tempfile

    try:
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def kernel(function: F) -> F:
    """``numba.njit`` of ``function`` (no fastmath: IEEE arithmetic in the order written; numpy's
    error model: a division by zero gives inf or nan as in numpy, not Python's exception),
    cached in :func:`kernel_cache_dir`. numba's cache directory setting is changed only while
    this function's cache is located, so other numba code of the process keeps its own."""
    directory = kernel_cache_dir()
    if not _writable(directory):
        return njit(error_model="numpy")(function)
    saved = config.CACHE_DIR
    config.CACHE_DIR = str(directory)
    try:
        return njit(cache=True, error_model="numpy")(function)
    finally:
        config.CACHE_DIR = saved


def fma(a: float, b: float, c: float) -> float:
    """``a b + c`` rounded once (a fused multiply-add), as OpenBLAS's kernels accumulate a small
    matrix product: a kernel that sums ``x0 y0``, then ``fma(x1, y1, ·)``, ``fma(x2, y2, ·)``
    gives numpy's ``matmul`` of the same small matrices bit for bit (on the pinned Haswell
    kernels, :mod:`graspsim.blas_kernels`). Compiled, the processor's instruction; in Python
    (a kernel's ``py_func``), exact rational arithmetic rounded once."""
    if not all(map(math.isfinite, (a, b, c))):
        return a * b + c
    return float(Fraction(a) * Fraction(b) + Fraction(c))


@intrinsic
def _fma_instruction(typingctx, a, b, c):
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return signature, codegen


@overload(fma)
def _fma_compiled(a, b, c):
    if all(isinstance(x, types.Float) for x in (a, b, c)):
        return lambda a, b, c: _fma_instruction(a, b, c)
    return None


def _mujoco_library() -> Path:
    """The MuJoCo shared library the ``mujoco`` package's bindings load."""
    package = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
        found = sorted(package.glob(pattern))
        if found:
            return found[0]
    raise ImportError(f"no MuJoCo shared library in {package}")


#: MuJoCo's library, loaded (it is already, by the bindings: the same handle) so that compiled
#: kernels link ``mj_geomDistance`` by name, in this process and from numba's cache alike.
_MUJOCO = _mujoco_library()
binding.load_library_permanently(str(_MUJOCO))
_GEOM_DISTANCE = ctypes.CDLL(str(_MUJOCO)).mj_geomDistance
_GEOM_DISTANCE.restype = ctypes.c_double
_GEOM_DISTANCE.argtypes = (
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_int,
    ctypes.c_int,
    ctypes.c_double,
    ctypes.c_void_p,
)


def geom_distance(
    model: int, data: int, geom1: int, geom2: int, distmax: float, fromto: int
) -> float:
    """MuJoCo's ``mj_geomDistance(m, d, geom1, geom2, distmax, fromto)``, the same C function as
    ``mujoco.mj_geomDistance``, called with raw addresses: ``model`` and ``data`` are the
    bindings' ``MjModel._address`` and ``MjData._address``, ``fromto`` the address of 6 float64
    (``array.ctypes.data``, in a kernel as in Python) that receive the witness segment. Compiled,
    a direct call of the library's symbol (no Python in between); in Python (a kernel's
    ``py_func``), through ctypes. The caller keeps the model, data and buffer alive."""
    return _GEOM_DISTANCE(model, data, geom1, geom2, distmax, fromto)


@intrinsic
def _geom_distance_call(typingctx, model, data, geom1, geom2, distmax, fromto):
    # Fixed argument types: numba casts the caller's (addresses as intp, geoms as C int).
    signature = types.float64(
        types.intp, types.intp, types.intc, types.intc, types.float64, types.intp
    )

    def codegen(context, builder, signature, args):
        pointer, double = ir.IntType(8).as_pointer(), ir.DoubleType()
        integer = context.get_value_type(types.intc)
        function = cgutils.get_or_insert_function(
            builder.module,
            ir.FunctionType(
                double, [pointer, pointer, integer, integer, double, double.as_pointer()]
            ),
            "mj_geomDistance",
        )
        m, d, g1, g2, limit, segment = args
        arguments = [builder.inttoptr(m, pointer), builder.inttoptr(d, pointer), g1, g2, limit]
        return builder.call(function, [*arguments, builder.inttoptr(segment, double.as_pointer())])

    return signature, codegen


@overload(geom_distance)
def _geom_distance_compiled(model, data, geom1, geom2, distmax, fromto):
    integers = (model, data, geom1, geom2, fromto)
    if all(isinstance(x, types.Integer) for x in integers) and isinstance(distmax, types.Float):
        return lambda model, data, geom1, geom2, distmax, fromto: _geom_distance_call(
            model, data, geom1, geom2, distmax, fromto
        )
    return None
