"""Offscreen rendering that shares its process with other MuJoCo renderers.

An OpenGL context is per thread: whichever renderer made its context current last owns the
thread. ``mujoco.Renderer`` makes its own context current on every draw, but Gymnasium's
``MujocoRenderer`` (Meta-World, FrankaKitchen) only does so once, when it is created, so a
latent_gym env drawing in between left those envs reading from our context: all-zero frames, no
error. :class:`TaskRenderer` gives the thread back to whichever context was current before each
create/draw/close, so renderers of every library interleave in any order.

EGL state also does not survive ``fork``: a child forked after this process created an EGL
context hangs forever on its first draw (Mesa's render threads are not forked). Renderers made
in such a child raise :class:`InheritedGLContextError` instead of hanging.

A renderer still alive at interpreter exit would be freed during module teardown, when MuJoCo's
GL modules have already lost their globals (``AttributeError: 'NoneType' object has no attribute
'eglGetCurrentContext'``), or after MuJoCo's own atexit ``eglTerminate`` (``EGLError``). Owners
registered with :func:`release_at_exit` are closed by an atexit hook that runs before both.
"""

from __future__ import annotations

import atexit
import os
import sys
import weakref
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

FORK_SAFE_START_METHODS = ("spawn", "forkserver")
"""``multiprocessing`` start methods whose children begin without this process's GL state."""


class InheritedGLContextError(RuntimeError):
    """Rendering in a process forked after its parent had created an EGL context."""


def egl_initialized() -> bool:
    """Whether this process has opened MuJoCo's EGL display (a fork from now on cannot render)."""
    egl = sys.modules.get("mujoco.egl")
    return egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None


_forked_after_egl = False

_released_at_exit: weakref.WeakSet = weakref.WeakSet()
"""Live owners of GL contexts to close at exit; weak, so envs dropped without ``close()`` still go."""


def _note_fork_in_child() -> None:
    global _forked_after_egl
    _forked_after_egl = _forked_after_egl or egl_initialized()
    if _forked_after_egl:
        # The parent's EGL contexts are not usable here; closing them at exit could hang.
        _released_at_exit.clear()


os.register_at_fork(after_in_child=_note_fork_in_child)


_exit_hook_follows_egl_display: bool | None = None
"""None until the exit hook is registered; then whether EGL's display existed at registration."""


def release_at_exit(owner) -> None:
    """Call ``owner.close()`` at interpreter exit if it is still alive then.

    Call it once ``owner``'s GL context exists: MuJoCo registers its atexit ``eglTerminate`` when
    the process's first EGL context is made, and atexit runs the latest registration first, so the
    hook is registered again once after that (at most twice a process: atexit's unregister scans,
    and never shrinks, its list).
    """
    global _exit_hook_follows_egl_display
    _released_at_exit.add(owner)
    if _exit_hook_follows_egl_display is None or (not _exit_hook_follows_egl_display and egl_initialized()):
        atexit.unregister(_close_released_at_exit)
        atexit.register(_close_released_at_exit)
        _exit_hook_follows_egl_display = egl_initialized()


def forget_at_exit(owner) -> None:
    """Undo :func:`release_at_exit` (``owner`` was closed explicitly)."""
    _released_at_exit.discard(owner)


def _close_released_at_exit() -> None:
    first_error = None
    for owner in list(_released_at_exit):
        try:
            owner.close()
        except Exception as error:  # close the others too, then report the first failure
            first_error = first_error or error
    _released_at_exit.clear()
    if first_error is not None:
        raise first_error


def check_gl_usable() -> None:
    """Raise :class:`InheritedGLContextError` where drawing would hang (see the module doc)."""
    if _forked_after_egl:
        raise InheritedGLContextError(
            "this process was forked after its parent had created an EGL rendering context, and EGL "
            "hangs forever when used across fork; build the vector env with a fresh-process start "
            "method: gym.vector.AsyncVectorEnv(env_fns, context='spawn') (or 'forkserver'), "
            "gym.make_vec(..., vectorization_mode='async', vector_kwargs={'context': 'spawn'}), or "
            "latent_gym's make_latent_vec_env, which does so by default"
        )


def fork_safe_vector_kwargs(vector_kwargs: dict | None = None) -> dict:
    """``AsyncVectorEnv`` keyword arguments with a fork-safe start method unless one is given."""
    kwargs = dict(vector_kwargs or {})
    kwargs.setdefault("context", "spawn")
    return kwargs


def _backend() -> str:
    return os.environ.get("MUJOCO_GL", "").lower()


@contextmanager
def restored_gl_context(closing: mujoco.Renderer | None = None) -> Iterator[None]:
    """Make whichever GL context is current on entry current again on exit (EGL and GLFW).

    ``closing``: a renderer the block frees; if its context was the current one, there is
    nothing to give back.
    """
    backend = _backend()
    if backend == "egl":
        from mujoco.egl import egl_ext as EGL

        context = EGL.eglGetCurrentContext()
        closing_context = getattr(getattr(closing, "_gl_context", None), "_context", None)
        if not context or (closing_context and closing_context.address == context.address):
            yield
            return
        display = EGL.eglGetCurrentDisplay()
        draw, read = EGL.eglGetCurrentSurface(EGL.EGL_DRAW), EGL.eglGetCurrentSurface(EGL.EGL_READ)
        try:
            yield
        finally:
            EGL.eglMakeCurrent(display, draw, read, context)
    elif backend == "glfw":
        import glfw

        window = glfw.get_current_context()
        try:
            yield
        finally:
            if window:
                glfw.make_context_current(window)
    else:  # osmesa and others: one context per process in practice
        yield


class TaskRenderer:
    """A ``mujoco.Renderer`` that leaves the thread's current GL context as it found it.

    Args:
        model: the model to draw.
        size: square image side in pixels.
    """

    def __init__(self, model: mujoco.MjModel, size: int):
        check_gl_usable()
        self.size = size
        with restored_gl_context():
            self._renderer = mujoco.Renderer(model, height=size, width=size)
        release_at_exit(self)

    def render(self, data: mujoco.MjData, camera: str | int, scene_option: mujoco.MjvOption | None = None) -> np.ndarray:
        """``camera``'s view of ``data`` as an HxWx3 uint8 image (top row first); ``scene_option``
        picks the geom groups drawn (MuJoCo's default: groups 0-2)."""
        self._renderer.update_scene(data, camera=camera, scene_option=scene_option)
        with restored_gl_context():
            return self._renderer.render()

    def upload_textures(self, model: mujoco.MjModel, textures: list[int]) -> None:
        """Send changed textures of ``model`` to this renderer's GL copy of them."""
        with restored_gl_context():
            self._renderer._gl_context.make_current()
            for texture in textures:
                mujoco.mjr_uploadTexture(model, self._renderer._mjr_context, texture)

    def close(self) -> None:
        forget_at_exit(self)
        with restored_gl_context(closing=self._renderer):
            self._renderer.close()


def gymnasium_mujoco_renderer(env):
    """The Gymnasium ``MujocoRenderer`` that draws ``env`` (Meta-World, FrankaKitchen), or None."""
    base = env.unwrapped
    # FrankaKitchen keeps its MujocoRenderer on the robot env it wraps.
    return getattr(base, "mujoco_renderer", None) or getattr(getattr(base, "robot_env", None), "mujoco_renderer", None)


def gymnasium_render(env) -> np.ndarray:
    """``env.render()`` of an env drawn by Gymnasium's ``MujocoRenderer``, in its own GL context.

    That renderer makes its context current only when it is created (see the module doc); this
    makes it current again first, whatever drew in between.
    """
    check_gl_usable()
    viewer = getattr(gymnasium_mujoco_renderer(env), "viewer", None)
    if viewer is not None and hasattr(viewer, "make_context_current"):
        viewer.make_context_current()
    return env.render()
