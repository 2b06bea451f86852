"""Shared fixtures: one GL context per backend, and scenes built from dicts."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from glrender.context import available_backends, create_context
from glrender.scene_loader import load_scene

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
_AVAILABLE = available_backends()


def pytest_addoption(parser):
    parser.addoption(
        "--update-goldens", action="store_true", help="rewrite tests/golden/*.png from the current renderer"
    )


@pytest.fixture(scope="session")
def update_goldens(request):
    return request.config.getoption("--update-goldens") or os.environ.get("GLRENDER_UPDATE_GOLDENS") == "1"


def _context(backend):
    if backend not in _AVAILABLE:
        pytest.skip(
            f"GL backend {backend} is not installed on this machine (available: {', '.join(_AVAILABLE) or 'none'})"
        )
    return create_context(backend)


@pytest.fixture(scope="session")
def egl_context():
    context = _context("egl")
    yield context
    context.release()


@pytest.fixture(scope="session")
def osmesa_context():
    context = _context("osmesa")
    yield context
    context.release()


@pytest.fixture(params=["egl", "osmesa"], scope="session")
def gl(request):
    """Each backend in turn (a test using it runs on EGL and on OSMesa)."""
    return request.getfixturevalue(f"{request.param}_context")


@pytest.fixture(scope="session")
def gl_default(request):
    """One backend for the tests that are not about the backend (EGL if present)."""
    return request.getfixturevalue("egl_context" if "egl" in _AVAILABLE else "osmesa_context")


def scene_from_dict(data: dict, folder: Path, name="scene.json", **options):
    path = Path(folder) / name
    path.write_text(json.dumps(data))
    return load_scene(path, **options)


@pytest.fixture
def make_scene(tmp_path):
    return lambda data, **options: scene_from_dict(data, tmp_path, **options)
