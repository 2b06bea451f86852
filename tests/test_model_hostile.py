"""Model files (.glb, .gltf, .obj as scenes) under the same file rules as scene files: regular
files only, size and texel caps, sub-assets confined to the model's folder (issue 14's rules on
issue 12's readers)."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import numpy as np
import pytest
from model_assets import edit_glb, image, write_quad_glb
from PIL import Image
from trimesh.visual.material import PBRMaterial

from glrender.errors import SceneError
from glrender.limits import MAX_IMAGE_FILE_TEXELS
from glrender.scene_loader import load_scene


def _png_bytes(width: int, height: int) -> bytes:
    """A tiny 1-bit PNG of the given size (a few KB however large: an image bomb)."""
    buffer = io.BytesIO()
    Image.new("1", (width, height)).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def test_a_fifo_as_the_model_file_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "model.glb"
    os.mkfifo(fifo)
    code = f"from glrender.scene_loader import load_scene\nload_scene({str(fifo)!r})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "not a regular file (FIFO)" in done.stderr or "not a regular file" in done.stderr


def test_an_oversized_embedded_image_is_refused_from_its_header(tmp_path):
    side = int(MAX_IMAGE_FILE_TEXELS**0.5) + 16
    bomb = _png_bytes(side, side)
    assert len(bomb) < 200_000  # small on disk, 8200^2 texels decoded
    png = tmp_path / "big.png"
    png.write_bytes(bomb)
    path = write_quad_glb(tmp_path / "q.glb", PBRMaterial(baseColorTexture=image(np.zeros((2, 2, 3)))))
    edit_glb(path, lambda doc: doc["images"][0].update(uri="big.png") or doc["images"][0].pop("bufferView"))
    with pytest.raises(SceneError, match=rf"images\[0\].*{side}x{side} image is too large"):
        load_scene(path)


def test_a_gltf_buffer_outside_the_models_folder_is_refused(tmp_path):
    (tmp_path / "secret.bin").write_bytes(b"\0" * 256)
    inner = tmp_path / "model"
    inner.mkdir()
    path = write_quad_glb(inner / "q.glb")
    edit_glb(path, lambda doc: doc["buffers"][0].update(uri="../secret.bin"))
    with pytest.raises(SceneError, match=r"buffers?\[0\]\.uri: '\.\./secret\.bin' is outside the model's folder"):
        load_scene(path)


def test_an_obj_mtllib_outside_its_folder_is_refused(tmp_path):
    (tmp_path / "stolen.mtl").write_text("newmtl m\nKd 1 0 0\n")
    inner = tmp_path / "model"
    inner.mkdir()
    obj = inner / "tri.obj"
    obj.write_text("mtllib ../stolen.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n")
    with pytest.raises(SceneError, match=r"outside"):
        load_scene(obj)


def test_an_obj_mtllib_that_is_a_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "lib.mtl")
    obj = tmp_path / "tri.obj"
    obj.write_text("mtllib lib.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    code = f"from glrender.scene_loader import load_scene\nload_scene({str(obj)!r})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode != 0 and "not a regular file" in done.stderr
