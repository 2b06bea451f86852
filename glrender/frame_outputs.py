"""What a frame gives dataset makers: metric depth and the camera record, as files.

Output kinds (`--outputs rgb,depth,hdr,camera`; files named after the frame):

- ``rgb``: the sRGB image, ``NAME.png``;
- ``depth``: metric depth, ``NAME.depth.npy`` (float32, H x W, top row first):
  the eye-space distance along the view axis in scene units, 0 for background;
- ``hdr``: the linear HDR image, ``NAME.hdr.npy`` (float32, H x W x 3);
- ``camera``: the camera record (below) as ``NAME.camera.json``;
- ``normal``: unit eye-space normals, ``NAME.normal.npy`` (float32, H x W x 3,
  OpenGL camera axes: x right, y up, z towards the viewer; 0 for background);
- ``segmentation``: the index of the instance seen (in `scene.instances`, the
  nodes' order), ``NAME.segmentation.npy`` (int32, H x W, -1 for background).

``normal`` and ``segmentation`` cost one extra pass (ids_normals.py), run only
when one of them is asked for.

The camera record: pinhole intrinsics fx, fy, cx, cy in pixels (OpenCV pixel
coordinates: the centre of the top-left pixel is (0, 0), u right, v down) and
the 4x4 world-from-camera matrix in the OpenCV convention (x right, y down,
z forward) and the OpenGL one (x right, y up, looking down -z).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

OUTPUT_KINDS = ("rgb", "depth", "hdr", "camera", "normal", "segmentation")
_SUFFIXES = {
    "rgb": ".png",
    "depth": ".depth.npy",
    "hdr": ".hdr.npy",
    "camera": ".camera.json",
    "normal": ".normal.npy",
    "segmentation": ".segmentation.npy",
}
# frame.* each kind reads from the renderer
FRAME_READS = {"rgb": "srgb", "depth": "depth", "hdr": "hdr", "camera": None, "normal": None, "segmentation": None}
EXTRA_PASS_KINDS = ("normal", "segmentation")
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def parse_outputs(text: str) -> tuple:
    """`rgb,depth` -> ('rgb', 'depth'); ValueError naming the unknown kinds."""
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    check_outputs(kinds)
    return kinds


def check_outputs(kinds) -> None:
    unknown = [k for k in kinds if k not in OUTPUT_KINDS]
    if unknown or not kinds:
        named = ", ".join(map(repr, unknown)) or "(none given)"
        raise ValueError(f"unknown output {named} (known: {', '.join(OUTPUT_KINDS)})")


def output_names(name: str, kinds) -> dict:
    """kind -> file name of the frame `name`."""
    return {kind: name + _SUFFIXES[kind] for kind in kinds}


def frame_reads(kinds) -> tuple:
    return tuple(FRAME_READS[k] for k in kinds if FRAME_READS[k])


def metric_depth(window_depth: np.ndarray, clip_from_eye: np.ndarray) -> np.ndarray:
    """Window depth in [0, 1] -> distance along the view axis, 0 where nothing was drawn.

    A perspective projection maps eye z to z_ndc = (P22 z + P23) / -z, so the
    distance -z is P23 / (z_ndc + P22); with an infinite far plane (P22 = -1)
    the same formula holds.
    """
    d = np.asarray(window_depth, dtype=np.float64)
    ndc = 2.0 * d - 1.0
    p22, p23 = clip_from_eye[2, 2], clip_from_eye[2, 3]
    background = d >= 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.where(background, 0.0, p23 / (ndc + p22))
    return distance.astype(np.float32)


def camera_record(view) -> dict:
    """Intrinsics and world-from-camera matrices of a `View` (see the module docstring)."""
    width, height = view.size
    projection = view.clip_from_eye
    world_from_gl = np.linalg.inv(view.eye_from_world)
    world_from_gl[3] = (0.0, 0.0, 0.0, 1.0)
    return {
        "width": int(width),
        "height": int(height),
        "fx": float(projection[0, 0] * width / 2.0),
        "fy": float(projection[1, 1] * height / 2.0),
        "cx": (width - 1) / 2.0,
        "cy": (height - 1) / 2.0,
        "near": float(view.camera.near),
        "far": None if np.isinf(view.camera.far) else float(view.camera.far),
        "world_from_camera_opencv": (world_from_gl @ _GL_FROM_CV).tolist(),
        "world_from_camera_opengl": world_from_gl.tolist(),
    }


def intrinsics_matrix(record: dict) -> np.ndarray:
    return np.array([[record["fx"], 0.0, record["cx"]], [0.0, record["fy"], record["cy"]], [0.0, 0.0, 1.0]])


def png_bytes(pixels: np.ndarray) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


def npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def encode_outputs(frame, view, kinds, ids_normals=None) -> dict:
    """kind -> the file's bytes for one rendered frame; `ids_normals()` runs the extra pass
    (ids_normals.IdsNormalsPass.run) when `normal` or `segmentation` is asked for."""
    extra: tuple = ids_normals() if any(k in EXTRA_PASS_KINDS for k in kinds) else ()
    encoders = {
        "rgb": lambda: png_bytes(frame.srgb),
        "depth": lambda: npy_bytes(metric_depth(frame.depth, view.clip_from_eye)),
        "hdr": lambda: npy_bytes(frame.hdr),
        "camera": lambda: (json.dumps(camera_record(view), indent=2) + "\n").encode(),
        "normal": lambda: npy_bytes(extra[0]),
        "segmentation": lambda: npy_bytes(extra[1]),
    }
    return {kind: encoders[kind]() for kind in kinds}


def file_decodes(path, kind: str) -> bool:
    """Whether an output file is complete: the PNG decodes, the array loads, the JSON parses."""
    try:
        if kind == "rgb":
            from PIL import Image

            with Image.open(path) as image:
                image.load()
        elif kind == "camera":
            json.loads(Path(path).read_text(encoding="utf-8"))
        else:
            np.load(path)
    except Exception:  # any failure to decode means: render it again
        return False
    return True
