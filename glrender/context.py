"""Headless GL contexts: EGL through moderngl/glcontext, or OSMesa through ctypes.

`create_context(backend)` returns a `GLContext` holding the moderngl context,
the backend's name and a `get_proc_address(name)` for the few raw GL entry
points of `rawgl.py`. Nothing here needs an environment variable set before
import.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass
from typing import Callable

import moderngl

from .errors import ContextError

BACKENDS = ("auto", "egl", "osmesa")
GL_REQUIRED = 410  # the shaders' "#version 410 core" (shader_library.GLSL_VERSION)
PACKAGES_HINT = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}
LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}
# Variables that make Mesa pick another driver than llvmpipe (softpipe has no GL 4.1).
DRIVER_VARIABLES = ("GALLIUM_DRIVER", "MESA_LOADER_DRIVER_OVERRIDE", "MESA_GL_VERSION_OVERRIDE")


@dataclass
class GLContext:
    ctx: moderngl.Context
    backend: str
    get_proc_address: Callable[[str], int]
    _owner: object = None

    @property
    def renderer(self) -> str:
        return self.ctx.info["GL_RENDERER"]

    @property
    def version(self) -> str:
        return self.ctx.info["GL_VERSION"]

    def make_current(self):
        """Make this context current (several may live in one process, e.g. in tests)."""
        self.ctx.__enter__()

    def release(self):
        if self.ctx is not None:
            self.ctx.release()
            self.ctx = None
        if self._owner is not None:
            self._owner.release()
            self._owner = None


def default_backend() -> str:
    return os.environ.get("GLRENDER_BACKEND", "auto")


def create_context(backend: str | None = None) -> GLContext:
    backend = backend or default_backend()
    if backend not in BACKENDS:
        raise ContextError(f"unknown GL backend {backend!r} (known: {', '.join(BACKENDS)})")
    order = ("egl", "osmesa") if backend == "auto" else (backend,)
    failures = []
    for name in order:
        try:
            return _CREATORS[name]()
        except Exception as exc:  # each backend fails in its own way
            failures.append(f"{name}: {exc}")
    raise ContextError("could not create a headless OpenGL context (" + "; ".join(failures) + "). " + _hint(order))


def _hint(order) -> str:
    """What to do: install only the libraries that are missing; else name what overrides Mesa's driver."""
    missing = [n for n in order if ctypes.util.find_library(LIBRARIES[n]) is None]
    if missing:
        return "Install the system packages: apt-get install " + " ".join(PACKAGES_HINT[n] for n in missing)
    overrides = [f"{v}={os.environ[v]}" for v in DRIVER_VARIABLES if os.environ.get(v)]
    version = f"{GL_REQUIRED // 100}.{GL_REQUIRED % 100 // 10}"
    if overrides:
        return (
            f"The GL libraries are installed, but {', '.join(overrides)} in the environment selects a driver "
            f"without OpenGL {version} core: unset it (Mesa's llvmpipe has it)"
        )
    return f"The GL libraries are installed, but no driver offers OpenGL {version} core"


def _egl_proc_loader() -> Callable[[str], int]:
    lib = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    proc = lib.eglGetProcAddress
    proc.restype = ctypes.c_void_p
    proc.argtypes = [ctypes.c_char_p]
    return lambda name: proc(name.encode()) or 0


def _create_egl() -> GLContext:
    # moderngl-stubs 5.13 type **settings as Dict[str, Any] per keyword (a stub bug): backend is a str.
    ctx = moderngl.create_standalone_context(backend="egl", require=GL_REQUIRED)  # type: ignore[arg-type]
    return GLContext(ctx, "egl", _egl_proc_loader())


_PROC_ADDRESSES: dict[str, int] = {}  # OSMesa's entry points are the same for every context


class _OSMesaLoader:
    """The loader object `moderngl.init_context` wants, owning an OSMesa context.

    OSMesa renders into a client buffer; glrender draws only into its own
    framebuffer objects, so a 1x1 buffer is enough.
    """

    OSMESA_RGBA = 0x1908
    OSMESA_FORMAT, OSMESA_DEPTH_BITS, OSMESA_STENCIL_BITS = 0x22, 0x30, 0x31
    OSMESA_PROFILE, OSMESA_CORE_PROFILE = 0x33, 0x34
    OSMESA_CONTEXT_MAJOR_VERSION, OSMESA_CONTEXT_MINOR_VERSION = 0x36, 0x37

    def __init__(self):
        path = ctypes.util.find_library("OSMesa") or "libOSMesa.so.8"
        lib = ctypes.CDLL(path)
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attribs = [
            self.OSMESA_FORMAT,
            self.OSMESA_RGBA,
            self.OSMESA_DEPTH_BITS,
            24,
            self.OSMESA_STENCIL_BITS,
            8,
            self.OSMESA_PROFILE,
            self.OSMESA_CORE_PROFILE,
            self.OSMESA_CONTEXT_MAJOR_VERSION,
            4,
            self.OSMESA_CONTEXT_MINOR_VERSION,
            5,
            0,
        ]
        handle = lib.OSMesaCreateContextAttribs((ctypes.c_int * len(attribs))(*attribs), None)
        if not handle:
            raise RuntimeError("OSMesaCreateContextAttribs failed (no GL 4.5 core profile)")
        self._buffer = (ctypes.c_ubyte * 4)()
        GL_UNSIGNED_BYTE = 0x1401
        if not lib.OSMesaMakeCurrent(handle, self._buffer, GL_UNSIGNED_BYTE, 1, 1):
            lib.OSMesaDestroyContext(handle)
            raise RuntimeError("OSMesaMakeCurrent failed")
        self._lib, self._handle = lib, handle

    def load_opengl_function(self, name: str) -> int:
        # moderngl keeps a reference to every address it is given (about 20 KiB per context):
        # handing it the same int objects each time keeps that from growing with every context.
        address = _PROC_ADDRESSES.get(name)
        if address is None:
            address = _PROC_ADDRESSES[name] = self._lib.OSMesaGetProcAddress(name.encode()) or 0
        return address

    def __enter__(self):
        self._lib.OSMesaMakeCurrent(self._handle, self._buffer, 0x1401, 1, 1)  # GL_UNSIGNED_BYTE
        return self

    def __exit__(self, *args):
        pass

    def release(self):
        if self._handle:
            self._lib.OSMesaDestroyContext(self._handle)
            self._handle = None


def _create_osmesa() -> GLContext:
    loader = _OSMesaLoader()
    try:
        moderngl.init_context(loader=loader)  # returns None; the context is the default one
        ctx = moderngl.get_context()
    except Exception:
        loader.release()
        raise
    return GLContext(ctx, "osmesa", loader.load_opengl_function, _owner=loader)


_CREATORS = {"egl": _create_egl, "osmesa": _create_osmesa}


def available_backends() -> list[str]:
    """Backends that can create a context on this machine (each tried once)."""
    found = []
    for name in ("egl", "osmesa"):
        try:
            context = _CREATORS[name]()
        except Exception:
            continue
        context.release()
        found.append(name)
    return found
