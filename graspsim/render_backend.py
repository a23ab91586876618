"""The OpenGL backend of offscreen pictures and the process's ``mujoco.Renderer`` cache
(:func:`renderer_for`), for :mod:`graspsim.render`.

**Backend.** MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is imported. If the
variable is not set, the first render here sets it to ``egl`` (headless, no display) and uses
MuJoCo's EGL context, falling back to OSMesa (software) if EGL cannot make a context; if neither
works, :class:`RenderError` says so in one line. A ``MUJOCO_GL`` set by the user is respected
as it is (``glfw`` needs a display). EGL does not survive a fork: a child forked after this
process made a context refuses to render.

**Cost** (Mesa llvmpipe through EGL on the 2-core machine, CPU time, which holds under load):
the first renderer of a process about 0.3 s CPU (0.6-0.9 s wall: context, model upload), then
about 80 ms per 640×480 frame with shadows (35 ms without) and 70 ms per 480×360 frame.
"""

from __future__ import annotations

import os
import sys

import mujoco

#: Default frame size (pixels); the models' offscreen buffer is MuJoCo's default 640 × 480.
WIDTH, HEIGHT = 640, 480
#: Shadow map size (pixels) of the renderers: MuJoCo's default 4096 nearly doubles a frame's
#: cost in software GL (llvmpipe: 135 against 74 ms at 640 x 480) for shadows that look the
#: same at these sizes.
SHADOW_SIZE = 2048
#: Backends tried, in order, when ``MUJOCO_GL`` is not set.
BACKENDS = ("egl", "osmesa")


class RenderError(RuntimeError):
    """Offscreen rendering is unavailable (no working OpenGL backend) or was misused."""


_backend: str | None = None
_renderers: dict[tuple[int, int, int], tuple[mujoco.MjModel, mujoco.Renderer]] = {}
_MAX_RENDERERS = 4
#: Set in a child forked after this process made a GL context: EGL does not survive a fork (a
#: render there blocks forever, old context or new), so such a child refuses to render.
_forked_after_gl = False


def _after_fork_in_child() -> None:
    global _forked_after_gl
    if _backend is not None:
        _forked_after_gl = True  # the parent's contexts stay untouched (freeing one would block)


os.register_at_fork(after_in_child=_after_fork_in_child)


def _context_class(name: str) -> type:
    """MuJoCo's GL context class of backend ``name``."""
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


def _use_backend(name: str) -> None:
    """Make ``mujoco.Renderer`` create ``name`` contexts: what importing MuJoCo with
    ``MUJOCO_GL=name`` does (it reads the variable once, at import, and graspsim has imported
    it long before the first picture)."""
    from mujoco.rendering.classic import gl_context

    gl_context.GLContext = _context_class(name)


def _forget_pyopengl(platform_was_set: bool) -> None:
    """Undo a failed backend's PyOpenGL import so that the next one can choose its platform."""
    if not platform_was_set:
        os.environ.pop("PYOPENGL_PLATFORM", None)
    for name in [n for n in sys.modules if n == "OpenGL" or n.startswith("OpenGL.")]:
        del sys.modules[name]


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """``mujoco.Renderer(model, height, width)`` with a :data:`SHADOW_SIZE` shadow map (a
    visual setting read once, when the context is made; the model's own is put back)."""
    quality = model.vis.quality
    shadowsize = quality.shadowsize
    quality.shadowsize = min(shadowsize, SHADOW_SIZE)
    try:
        return mujoco.Renderer(model, height, width)
    finally:
        quality.shadowsize = shadowsize


def _new_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` on the process's backend, choosing the backend on first use."""
    global _backend
    if _backend is not None:
        return _make_renderer(model, width, height)
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        try:
            if requested in ("egl", "osmesa", "glfw"):
                _use_backend(requested)
            renderer = _make_renderer(model, width, height)
        except Exception as error:
            raise RenderError(
                f"offscreen rendering failed with MUJOCO_GL={requested}: "
                f"{type(error).__name__}: {_first_line(error)}"
            ) from error
        _backend = requested
        return renderer
    failures = []
    for name in BACKENDS:
        platform_was_set = "PYOPENGL_PLATFORM" in os.environ
        try:
            _use_backend(name)
            renderer = _make_renderer(model, width, height)
        except Exception as error:
            failures.append(f"{name}: {type(error).__name__}: {_first_line(error)}")
            _forget_pyopengl(platform_was_set)
            continue
        os.environ["MUJOCO_GL"] = name  # child processes start on the working backend
        _backend = name
        return renderer
    raise RenderError(
        "offscreen rendering unavailable (no display needed, but neither EGL nor OSMesa "
        f"could make an OpenGL context: {'; '.join(failures)}); install libegl1 or "
        "libosmesa6, or set MUJOCO_GL"
    )


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else "(no message)"


def backend() -> str | None:
    """The OpenGL backend the renderers of this process use (None before the first)."""
    return _backend


def renderer_for(
    model: mujoco.MjModel, width: int = WIDTH, height: int = HEIGHT
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``model`` at ``width`` × ``height``, kept for the process (a
    context costs far more than a frame). :class:`RenderError` if offscreen GL is unavailable
    or the size exceeds the model's offscreen buffer."""
    offwidth, offheight = model.vis.global_.offwidth, model.vis.global_.offheight
    if not (0 < width <= offwidth and 0 < height <= offheight):
        raise RenderError(
            f"frame size {width}x{height} outside the model's offscreen buffer "
            f"{offwidth}x{offheight}"
        )
    if _forked_after_gl:
        raise RenderError(
            "cannot render in a process forked after its parent rendered (GL does not survive "
            "a fork): render in a spawned process (the batch runner spawns its workers for "
            "--snapshots)"
        )
    key = (id(model), width, height)
    cached = _renderers.get(key)
    if cached is not None and cached[0] is model:
        return cached[1]
    renderer = _new_renderer(model, width, height)
    if len(_renderers) >= _MAX_RENDERERS:
        _, oldest = _renderers.pop(next(iter(_renderers)))
        oldest.close()
    _renderers[key] = (model, renderer)  # the model is kept so that its id stays its own
    return renderer
