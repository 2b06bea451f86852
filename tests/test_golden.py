"""Golden images of the example scenes.

Each scene in scenes/ is rendered at 160x120 and compared with
tests/golden/<scene>.png. Tolerance: at most 0.5% of pixels may differ by more
than 3/255 in any channel, and the mean absolute difference must stay under
0.5/255 (llvmpipe is deterministic; the slack absorbs LLVM code-generation
differences between Mesa builds). On failure the rendered image and an
amplified diff are written to tests/failures/. Regenerate after an intended
change with `pytest tests/test_golden.py --update-goldens`.
"""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glrender.renderer import Renderer
from glrender.scene_loader import load_scene

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
FAILURES = ROOT / "tests" / "failures"
SCENE_FILES = sorted((ROOT / "scenes").glob("*.json"))
SIZE = (160, 120)


def golden_check(name, image, update):
    path = GOLDEN / f"{name}.png"
    if update or not path.exists():
        if not update:
            pytest.fail(f"no golden image {path}: run pytest --update-goldens once and commit it")
        path.parent.mkdir(exist_ok=True)
        Image.fromarray(image).save(path)
        return
    expected = np.asarray(Image.open(path).convert("RGB")).astype(int)
    difference = np.abs(image.astype(int) - expected)
    large = (difference.max(axis=-1) > 3).mean()
    mean = difference.mean()
    if large > 0.005 or mean > 0.5:
        FAILURES.mkdir(exist_ok=True)
        Image.fromarray(image).save(FAILURES / f"{name}.rendered.png")
        Image.fromarray(np.clip(difference * 16, 0, 255).astype(np.uint8)).save(FAILURES / f"{name}.diff.png")
        pytest.fail(f"{name}: {large:.2%} of pixels differ by more than 3/255, mean {mean:.3f}/255 (see {FAILURES})")


@pytest.mark.parametrize("scene_file", SCENE_FILES, ids=lambda p: p.stem)
def test_example_scene_matches_golden(scene_file, gl_default, update_goldens):
    scene = load_scene(scene_file, overrides=[f"settings.width={SIZE[0]}", f"settings.height={SIZE[1]}"])
    with Renderer(scene, context=gl_default) as renderer:
        frame = renderer.render()
    assert np.isfinite(frame.hdr).all()
    golden_check(scene_file.stem, frame.srgb, update_goldens)


def test_there_are_at_least_three_example_scenes():
    assert len(SCENE_FILES) >= 3
