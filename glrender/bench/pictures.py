"""Pictures of what a run compares: one contact sheet per accuracy study, the headline frame, peers' frames.

A study hands `Pictures` its frames; any study gets a contact sheet this way:

    bench.pictures.reference(study, reference_rgb8, view="light 0")
    bench.pictures.add(study, label, frame_rgb8, error_rgb8, weight, caption="1.9% wrong", view="light 0")
    ...
    bench.pictures.finish(study, legend="red: ...", captions={label: "3.1 ms"})

`weight` (H x W, >= 0) says where the setting differs from the reference (wrong
pixels, a FLIP map). `finish` keeps the view (e.g. the light) with the most
difference over all settings, crops every tile to the window with the most
difference (the same window for all, so that the settings can be compared)
and composes the sheet: the reference (whole, with the window drawn, and
cropped), then per setting its frame over its error image. Only Pillow is
needed; the sheets are written with the run's other outputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

CROP_FRACTION = 0.4  # of each side of the frame
MIN_TILE_WIDTH = 200  # small crops are enlarged by whole factors (nearest: pixels stay visible)
HEADER = 30
BACKGROUND = (24, 24, 24)
WINDOW = (255, 220, 0)
FALSE_SHADOW = (235, 45, 45)
FALSE_LIGHT = (40, 200, 255)
SHADOW_LEGEND = (
    "Error images: red where the frame is in shadow and the reference lit, cyan where it is lit and the "
    "reference in shadow, the frame dimmed elsewhere."
)
FLIP_FULL_SCALE = 0.1
DIFF_FULL_SCALE = 32.0
FLIP_LEGEND = (
    f"Error images: the FLIP map against the CPU shade, black 0 to pale yellow {FLIP_FULL_SCALE} or more "
    "(silhouettes differ by sampling alone and are not counted in the pixel metrics or the crop)."
)
DIFF_LEGEND = (
    f"Error images: largest channel difference from the CPU shade, black 0 to pale yellow {DIFF_FULL_SCALE:.0f} "
    "levels or more."
)


@dataclass
class Tile:
    label: str
    frame: np.ndarray  # (H, W, 3) uint8
    error: np.ndarray  # (H, W, 3) uint8
    weight: np.ndarray  # (H, W) float32, where the frame differs from the reference
    caption: str = ""


class Pictures:
    """The run's pictures: contact sheets (composed per study as it ends) and single images."""

    def __init__(self) -> None:
        self._tiles: dict[str, dict[str, list[Tile]]] = {}
        self._refs: dict[str, dict[str, np.ndarray]] = {}
        self.sheets: dict[str, Image.Image] = {}
        self.notes: dict[str, str] = {}
        self.images: dict[str, Image.Image] = {}

    def reference(self, study: str, image, view: str = ""):
        self._refs.setdefault(study, {})[view] = np.asarray(image, dtype=np.uint8)

    def add(self, study: str, label: str, frame, error, weight, caption: str = "", view: str = ""):
        tile = Tile(label, np.asarray(frame, np.uint8), np.asarray(error, np.uint8), np.asarray(weight, np.float32))
        tile.caption = caption
        self._tiles.setdefault(study, {}).setdefault(view, []).append(tile)

    def image(self, name: str, rgb8):
        self.images[name] = Image.fromarray(np.asarray(rgb8, dtype=np.uint8))

    def load(self, name: str, path: Path):
        """A picture from a file (another run's, e.g. the peers' study)."""
        with Image.open(path) as img:
            self.images[name] = img.convert("RGB")

    def finish(self, study: str, legend: str = "", captions: dict | None = None):
        """Compose `study`'s contact sheet from the frames handed so far, and let them go."""
        views = self._tiles.pop(study, {})
        refs = self._refs.pop(study, {})
        views = {v: tiles for v, tiles in views.items() if tiles and v in refs}
        if not views:
            return
        view = max(views, key=lambda v: sum(float(t.weight.sum()) for t in views[v]))
        tiles = views[view]
        # each setting counts alike in where to crop (one far off the reference must not decide alone)
        window = crop_window(sum(t.weight / max(float(t.weight.sum()), 1e-12) for t in tiles))
        for t in tiles:
            extra = (captions or {}).get(t.label)
            t.caption = ", ".join(c for c in (extra, t.caption) if c)
        self.sheets[study] = contact_sheet(refs[view], tiles, window)
        x, y, w, h = window
        where = f"the view {view} (the one with the most differences), " if len(views) > 1 else ""
        self.notes[study] = (
            f"Contact sheet: the reference, then each setting's frame over its error image; {where}cropped to the "
            f"{w}x{h} window at ({x}, {y}) with the most differences (yellow box on the whole reference). " + legend
        ).strip()

    def write(self, out_dir: Path) -> dict:
        """Every picture as a PNG in `out_dir`: {"sheets": {study: file}, "images": {name: file}, "notes": ...}."""
        out = {"sheets": {}, "images": {}, "notes": dict(self.notes)}
        for kind, items, prefix in (("sheets", self.sheets, "sheet_"), ("images", self.images, "")):
            for name, img in items.items():
                path = Path(out_dir) / f"{prefix}{name}.png"
                save_small(img, path)
                out[kind][name] = path.name
        return out


def save_small(img: Image.Image, path: Path):
    """A PNG of at most 256 colours (a rendered frame loses little; the file is a quarter of the size)."""
    img.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        path, optimize=True
    )


# --------------------------------------------------------------------------- layout


def crop_window(weight, fraction: float = CROP_FRACTION, min_size=(32, 24)) -> tuple:
    """(x, y, w, h): the window of `fraction` of each side holding the most `weight`
    (the centre when there is none)."""
    weight = np.asarray(weight, dtype=np.float64)
    H, W = weight.shape
    w = min(W, max(min_size[0], round(W * fraction)))
    h = min(H, max(min_size[1], round(H * fraction)))
    S = np.zeros((H + 1, W + 1))
    S[1:, 1:] = weight.cumsum(0).cumsum(1)
    sums = S[h:, w:] - S[:-h, w:] - S[h:, :-w] + S[:-h, :-w]
    if sums.max() <= 0:
        return (W - w) // 2, (H - h) // 2, w, h
    y, x = np.unravel_index(int(np.argmax(sums)), sums.shape)
    return int(x), int(y), w, h


def _font(size: int = 11):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        return ImageFont.load_default()


def contact_sheet(reference, tiles: list, window: tuple) -> Image.Image:
    x, y, w, h = window
    scale = max(1, math.ceil(MIN_TILE_WIDTH / w))
    tw, th = w * scale, h * scale
    crop = lambda a: Image.fromarray(a[y : y + h, x : x + w]).resize((tw, th), Image.Resampling.NEAREST)
    sheet = Image.new("RGB", ((1 + len(tiles)) * tw, HEADER + 2 * th), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    overview = Image.fromarray(reference)
    H, W = reference.shape[:2]
    fit = min(tw / W, th / H)
    overview = overview.resize((max(1, round(W * fit)), max(1, round(H * fit))), Image.Resampling.BILINEAR)
    sheet.paste(overview, ((tw - overview.width) // 2, HEADER + (th - overview.height) // 2))
    ox, oy = (tw - overview.width) // 2, HEADER + (th - overview.height) // 2
    box = [ox + x * fit, oy + y * fit, ox + (x + w) * fit, oy + (y + h) * fit]
    draw.rectangle([box[0] - 1, box[1] - 1, box[2] + 1, box[3] + 1], outline=(0, 0, 0), width=4)  # seen on white too
    draw.rectangle(box, outline=WINDOW, width=2)
    sheet.paste(crop(reference), (0, HEADER + th))
    font = _font()
    draw.text((4, 3), "reference", fill=(255, 255, 255), font=font)
    draw.text((4, 16), "whole / cropped", fill=(190, 190, 190), font=font)
    for k, t in enumerate(tiles, start=1):
        sheet.paste(crop(t.frame), (k * tw, HEADER))
        sheet.paste(crop(t.error), (k * tw, HEADER + th))
        draw.text((k * tw + 4, 3), _fit_text(draw, t.label, tw - 8, font), fill=(255, 255, 255), font=font)
        draw.text((k * tw + 4, 16), _fit_text(draw, t.caption, tw - 8, font), fill=(190, 190, 190), font=font)
    for k in range(1, 1 + len(tiles)):
        draw.line([(k * tw, 0), (k * tw, sheet.height)], fill=BACKGROUND, width=2)
    return sheet


def _fit_text(draw, text: str, width: int, font) -> str:
    while text and draw.textlength(text, font=font) > width:
        text = text[:-2] + "\u2026" if len(text) > 2 else ""
    return text


def side_by_side(images: list, labels: list) -> Image.Image:
    """Frames next to each other with a label above each (all scaled to the first one's height)."""
    pics = [Image.fromarray(np.asarray(a, dtype=np.uint8)) for a in images]
    h = pics[0].height
    pics = [p if p.height == h else p.resize((round(p.width * h / p.height), h)) for p in pics]
    sheet = Image.new("RGB", (sum(p.width for p in pics), HEADER + h), BACKGROUND)
    draw, font, x = ImageDraw.Draw(sheet), _font(12), 0
    for p, label in zip(pics, labels):
        sheet.paste(p, (x, HEADER))
        draw.text((x + 4, 8), _fit_text(draw, label, p.width - 8, font), fill=(255, 255, 255), font=font)
        x += p.width
    return sheet


# --------------------------------------------------------------------------- error images


def grey(values, scale: float) -> np.ndarray:
    """Linear values as an sRGB-ish grey image (value `scale` -> white)."""
    v = np.clip(np.asarray(values, dtype=np.float64) / max(scale, 1e-12), 0.0, 1.0) ** (1 / 2.2)
    return np.repeat((v * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=-1)


def shadow_images(on, off, ref_lit, gl_lit, valid) -> tuple:
    """(frame, reference, error image, weight) of one light's shadow test.

    on / off: the light's GL image with / without shadows (channel sums); the
    reference is `off` where the ray cast sees the light, black elsewhere."""
    lit_values = off[off > 0]
    scale = float(np.percentile(lit_values, 99)) if lit_values.size else 1.0
    frame = grey(on, scale)
    reference = grey(off * ref_lit, scale)
    false_shadow = valid & ~gl_lit & ref_lit
    false_light = valid & gl_lit & ~ref_lit
    error = (frame * 0.45).astype(np.uint8)
    error[false_shadow] = FALSE_SHADOW
    error[false_light] = FALSE_LIGHT
    return frame, reference, error, (false_shadow | false_light).astype(np.float32)


_HEAT = np.array([[0, 0, 0], [80, 18, 123], [183, 55, 121], [251, 136, 97], [252, 253, 191]], dtype=np.float64)


def heat(values) -> np.ndarray:
    """Values in [0, 1] as a magma-like colour map (black, purple, orange, pale yellow)."""
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0) * (len(_HEAT) - 1)
    k = np.minimum(v.astype(int), len(_HEAT) - 2)
    f = (v - k)[..., None]
    return ((1 - f) * _HEAT[k] + f * _HEAT[k + 1] + 0.5).astype(np.uint8)


def colour_error_image(test_srgb8, ref_srgb8, flip_map=None, scored=None) -> tuple:
    """(error image, weight) of a shaded frame: the FLIP map where there is one (FLIP_LEGEND),
    else the largest channel difference (DIFF_LEGEND). The weight (where to crop) counts
    only the `scored` pixels (those the metrics count: silhouettes differ by sampling alone)."""
    if flip_map is not None:
        m = np.asarray(flip_map, dtype=np.float64).reshape(np.shape(test_srgb8)[:2])
        shown = m / FLIP_FULL_SCALE
    else:
        m = np.abs(np.asarray(test_srgb8, np.float64) - np.asarray(ref_srgb8, np.float64)).max(-1)
        shown = m / DIFF_FULL_SCALE
    weight = m if scored is None else np.where(scored, m, 0.0)
    return heat(shown), weight.astype(np.float32)
