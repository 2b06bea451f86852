"""What the peer scripts share (stdlib + numpy only; no glrender): the command line,
the export reader, frame timing summaries and a small PNG writer.

Each peer script is run by path with its own venv's python, e.g.

    bench/peers/.venv-vtk/bin/python bench/peers/vtk_peer.py EXPORT_DIR --configs dir,dir_map --frames 20

and prints one JSON object on its last stdout line.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
import zlib
from pathlib import Path

import numpy as np


def parse_args(peer: str, argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=f"{peer}_peer.py", description=f"{peer} side of the glrender peer study")
    ap.add_argument(
        "export_dir", type=Path, help="folder with scene.npz and scene.json (bench/peers/scene.py writes it)"
    )
    ap.add_argument("--configs", default="all", help="comma-separated configuration ids, or 'all'")
    ap.add_argument("--frames", type=int, default=20, help="timed frames per configuration")
    ap.add_argument("--warmup", type=int, default=5, help="untimed frames first (shader compilation, first uploads)")
    ap.add_argument("--png-dir", type=Path, default=None, help="write <peer>_<config>.png of the last frame here")
    return ap.parse_args(argv)


def load_export(export_dir: Path) -> tuple[dict, dict]:
    meta = json.loads((Path(export_dir) / "scene.json").read_text())
    with np.load(Path(export_dir) / "scene.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return meta, arrays


def select_configs(meta: dict, spec: str) -> list[dict]:
    known = {c["id"]: c for c in meta["configs"]}
    if spec == "all":
        return list(meta["configs"])
    out = []
    for name in spec.split(","):
        if name not in known:
            raise SystemExit(f"unknown configuration {name!r} (known: {', '.join(known)})")
        out.append(known[name])
    return out


def summarize(samples_ms: list[float]) -> dict:
    a = np.asarray(samples_ms, dtype=np.float64)
    return {
        "frames": len(a),
        "ms_median": float(np.median(a)),
        "ms_p10": float(np.percentile(a, 10)),
        "ms_p90": float(np.percentile(a, 90)),
        "ms_mean": float(a.mean()),
        "fps_median": float(1e3 / np.median(a)),
        "samples_ms": [round(float(x), 4) for x in a],
    }


def time_frames(frame, warmup: int, frames: int) -> tuple[list[float], object]:
    """Call frame() warmup times untimed, then `frames` times timed; the samples (ms) and the last result."""
    last = None
    for _ in range(warmup):
        last = frame()
    samples = []
    for _ in range(frames):
        t0 = time.perf_counter()
        last = frame()
        samples.append((time.perf_counter() - t0) * 1e3)
    return samples, last


def write_png(path: Path, rgb: np.ndarray) -> None:
    """An 8-bit RGB PNG of an (H, W, 3) uint8 array, top row first."""
    rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    h, w = rgb.shape[:2]
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_bytes(png)


def emit(result: dict) -> None:
    sys.stdout.flush()
    print(json.dumps(result), flush=True)
