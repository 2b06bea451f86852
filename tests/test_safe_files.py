"""Reading untrusted files: regular files only, size and inflation caps, confinement (issue 14)."""

from __future__ import annotations

import bz2
import gzip
import io
import json
import os
import struct
import time
import zipfile
import zlib

import numpy as np
import pytest

from glrender.geometry import MeshLoadError, load_mesh_file
from glrender.mesh_files import SubAssets, mesh_header, mesh_source, without_images
from glrender.png16 import read_png16, unfilter
from glrender.safe_files import FileRefused, confined, inflate, read_regular, unzip
from tests import hostile_files as hf
from tests.hostile import run_batch

MiB = 1 << 20


def test_read_regular_refuses_fifos_devices_and_folders_without_blocking(tmp_path):
    hf.fifo(tmp_path / "pipe")
    start = time.perf_counter()
    for path, kind in ((tmp_path / "pipe", "a FIFO"), ("/dev/zero", "a character device"), (tmp_path, "a folder")):
        with pytest.raises(FileRefused, match=f"not a regular file \\({kind}\\)"):
            read_regular(path)
    assert time.perf_counter() - start < 1.0


def test_read_regular_caps_the_size(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 1000)
    assert read_regular(path, 1000) == b"x" * 1000
    with pytest.raises(FileRefused, match="file too large"):
        read_regular(path, 999)


@pytest.mark.parametrize("method, compress", [("zlib", zlib.compress), ("gzip", gzip.compress), ("bz2", bz2.compress)])
def test_inflate_round_trips_and_stops_at_the_cap(method, compress):
    data = bytes(range(256)) * 512  # 128 KiB
    assert inflate(compress(data), method, len(data)) == data
    with pytest.raises(FileRefused, match="inflates beyond"):
        inflate(compress(data), method, len(data) - 1)
    # A bomb: 2 MiB of zeros in a stream of a few KB stops at a 64 KiB cap.
    bomb = compress(bytes(2 * MiB))
    assert len(bomb) < 20_000
    with pytest.raises(FileRefused, match="inflates beyond 64.0 KiB"):
        inflate(bomb, method, 64 << 10)


def test_inflate_reads_every_gzip_member_and_refuses_garbage():
    assert inflate(gzip.compress(b"ab") + gzip.compress(b"cd"), "gzip", 10) == b"abcd"
    with pytest.raises(FileRefused, match="not valid bz2 data"):
        inflate(b"not bz2 at all", "bz2", 10)


def test_unzip_caps_the_total_of_the_members():
    blob = io.BytesIO()
    with zipfile.ZipFile(blob, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("a.obj", b"a" * 1000)
        archive.writestr("b.mtl", b"b" * 1000)
    assert unzip(blob.getvalue(), 2000) == {"a.obj": b"a" * 1000, "b.mtl": b"b" * 1000}
    with pytest.raises(FileRefused, match="inflates beyond"):
        unzip(blob.getvalue(), 1999)


def test_confined_resolves_links_and_refuses_what_leaves_the_folder(tmp_path):
    inside = tmp_path / "scene"
    inside.mkdir()
    (tmp_path / "secret.txt").write_text("secret")
    os.symlink(tmp_path / "secret.txt", inside / "link.mtl")
    assert confined(inside, "a/../b.obj") == (inside / "b.obj").resolve()
    for name in ("../secret.txt", "link.mtl", str(tmp_path / "secret.txt")):
        with pytest.raises(FileRefused, match="outside the scene's folder"):
            confined(inside, name)
    assert confined(inside, "link.mtl", allow_outside=True) == (tmp_path / "secret.txt").resolve()


def test_sub_assets_serve_only_confined_regular_non_image_files(tmp_path):
    scene = tmp_path / "scene"
    (scene / "meshes").mkdir(parents=True)
    (scene / "meshes" / "a.mtl").write_text("newmtl a\n")
    (scene / "shared.mtl").write_text("newmtl s\n")
    (scene / "tex.png").write_bytes(b"\x89PNG")
    (tmp_path / "outside.mtl").write_text("newmtl o\n")
    hf.fifo(scene / "meshes" / "pipe.mtl")
    assets = SubAssets(scene / "meshes", scene)
    assert assets["a.mtl"] == b"newmtl a\n"
    assert assets["../shared.mtl"] == b"newmtl s\n"  # elsewhere in the scene's folder
    for name, why in (
        ("../../outside.mtl", "outside the scene's folder"),
        ("pipe.mtl", "a FIFO"),
        ("../tex.png", "images of mesh files are not used"),
    ):
        with pytest.raises(KeyError, match=why):
            assets[name]
    assert assets.read == ["a.mtl", "../shared.mtl"]


def test_obj_mtllib_outside_the_folder_is_never_read(tmp_path):
    """glrender's resolver, not trimesh's, decides: the outside file is not opened at all."""
    scene = tmp_path / "scene"
    scene.mkdir()
    outside = tmp_path / "outside.mtl"
    outside.write_text("newmtl o\nKd 1 0 0\n")
    (scene / "m.obj").write_text("mtllib ../outside.mtl\n" + hf.CUBE_OBJ)
    data, file_type, assets = mesh_source(scene / "m.obj", scene)
    assert file_type == "obj" and data.startswith(b"mtllib")
    with pytest.raises(KeyError, match="outside"):
        assets["../outside.mtl"]
    assert assets.read == []
    # trimesh gets bytes and this resolver only: the mesh loads, its material library unread.
    assert load_mesh_file("m", scene / "m.obj", scene).triangle_count == 12


def test_gltf_buffer_outside_the_folder_is_refused_and_inside_is_read(tmp_path):
    scene = tmp_path / "scene"
    scene.mkdir()
    inside = hf.gltf_triangle(scene, "in.gltf", "in.bin", scene / "in.bin")
    outside = hf.gltf_triangle(scene, "out.gltf", "../out.bin", tmp_path / "out.bin")
    assert load_mesh_file("in", inside, scene).triangle_count == 1
    with pytest.raises(MeshLoadError, match="outside the scene's folder"):
        load_mesh_file("out", outside, scene)


def test_compressed_and_zipped_meshes_load_like_the_plain_file(tmp_path):
    plain = tmp_path / "cube.obj"
    plain.write_text(hf.CUBE_OBJ)
    (tmp_path / "cube.obj.gz").write_bytes(gzip.compress(hf.CUBE_OBJ.encode()))
    (tmp_path / "cube.obj.bz2").write_bytes(bz2.compress(hf.CUBE_OBJ.encode()))
    with zipfile.ZipFile(tmp_path / "cube.zip", "w") as archive:
        archive.writestr("cube.obj", hf.CUBE_OBJ)
    reference = load_mesh_file("c", plain)
    for name in ("cube.obj.gz", "cube.obj.bz2", "cube.zip"):
        mesh = load_mesh_file("c", tmp_path / name)
        assert np.array_equal(mesh.positions, reference.positions) and np.array_equal(mesh.indices, reference.indices)


def _filter_rows(raw: np.ndarray, kinds, bpp: int) -> bytes:
    """The PNG encoder's side: filter each row of `raw` (height, stride) with its kind."""
    out = []
    prev = np.zeros(raw.shape[1], np.int64)
    for row, kind in zip(raw.astype(np.int64), kinds):
        left = np.concatenate([np.zeros(bpp, np.int64), row[:-bpp]])
        corner = np.concatenate([np.zeros(bpp, np.int64), prev[:-bpp]])
        p = left + prev - corner
        pa, pb, pc = abs(p - left), abs(p - prev), abs(p - corner)
        paeth = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, prev, corner))
        predicted = [np.zeros_like(row), left, prev, (left + prev) >> 1, paeth][kind]
        out.append(bytes([kind]) + ((row - predicted) & 0xFF).astype(np.uint8).tobytes())
        prev = row
    return b"".join(out)


@pytest.mark.parametrize("bpp", [4, 6, 8])
def test_unfilter_undoes_every_filter_on_any_mix_of_rows(bpp):
    rng = np.random.default_rng(bpp)
    height, width = 23, 17
    raw = rng.integers(0, 256, (height, width * bpp), dtype=np.uint8)
    kinds = rng.integers(0, 5, height)
    assert np.array_equal(unfilter(_filter_rows(raw, kinds, bpp), height, width * bpp, bpp), raw)


def test_png16_decodes_exact_values_and_refuses_an_idat_bomb(tmp_path):
    rng = np.random.default_rng(3)
    values = rng.integers(0, 65536, (5, 7, 3)).astype(">u2")
    rows = values.view(np.uint8).reshape(5, -1)
    path = hf.png(tmp_path / "a.png", 7, 5, 16, 2, zlib.compress(_filter_rows(rows, [4, 3, 2, 1, 0], 6)))
    decoded = read_png16(path.read_bytes())
    assert np.array_equal(np.round(decoded * 65535).astype(np.int64), values.astype(np.int64))
    bomb = hf.png_idat_bomb(tmp_path / "bomb.png", 16).read_bytes()
    with pytest.raises(FileRefused, match="inflates beyond 100 B"):
        read_png16(bomb)


def test_validate_counts_triangles_from_headers_without_parsing(tmp_path):
    """A PLY header claiming ten million faces is refused from its header alone."""
    (tmp_path / "big.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        b"property float z\nelement face 10000000\nproperty list uchar int vertex_indices\nend_header\n"
        + bytes(36 + 13)
    )
    with pytest.raises(FileRefused, match="file holds 10000000 triangles"):
        mesh_header("big", tmp_path / "big.ply")
    plain = tmp_path / "cube.obj"
    plain.write_text("mtllib lib.mtl\n" + hf.CUBE_OBJ)
    header = mesh_header("c", plain)
    assert (header.triangle_count, header.vertex_count) == (12, 8)
    outside = hf.gltf_triangle(tmp_path, "out.gltf", "../../x.bin", tmp_path / "x.bin")
    with pytest.raises(KeyError, match="outside the scene's folder"):
        mesh_header("o", outside)
    inside = hf.gltf_triangle(tmp_path, "in.gltf", "in.bin", tmp_path / "in.bin")
    assert mesh_header("i", inside).triangle_count == 1


def test_images_embedded_in_a_glb_are_never_decoded(tmp_path):
    """trimesh decodes a GLB's images (an 8192^2 PNG of 200 KB took 858 MiB); glrender strips them
    before trimesh sees the file, keeping the UVs and the BIN chunk as they were."""
    image = hf.huge_png(tmp_path / "huge.png").read_bytes()
    glb = hf.glb_with_embedded_image(tmp_path / "img.glb", image)
    stripped = without_images(glb.read_bytes(), "glb")
    doc = json.loads(stripped[20 : 20 + struct.unpack("<I", stripped[12:16])[0]])
    assert "images" not in doc and "textures" not in doc and doc["materials"] == [{"pbrMetallicRoughness": {}}]
    assert stripped.endswith(glb.read_bytes()[-len(image) :])  # the BIN chunk untouched
    mesh = load_mesh_file("m", glb)
    assert mesh.triangle_count == 1 and np.allclose(mesh.uvs, [[0, 1], [1, 1], [0, 0]])
    scene = hf.write_json(tmp_path / "s.json", hf.scene(edit=lambda d: hf.with_mesh_file(d, "img.glb")))
    outcomes, peak = run_batch([["render", str(scene), "-o", str(tmp_path / "s.png")]])
    assert outcomes[0].rc == 0, outcomes[0].stderr
    assert peak < 600 << 20, f"peak RSS {peak / 2**20:.0f} MiB"
