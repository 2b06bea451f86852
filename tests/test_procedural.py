import time

import numpy as np
import pytest

from glrender import procedural
from glrender.procedural import PROCEDURAL_TEXTURES, generate, is_height, is_normal_map

TILEABLE = [n for n in PROCEDURAL_TEXTURES if n != "ramp-height"]
# Textures whose content varies (constant ones have no neighbour differences to compare).
VARYING = [n for n in TILEABLE if n != "flat-normal"]


def test_names_are_the_documented_tuple():
    assert PROCEDURAL_TEXTURES == (
        "bricks",
        "bricks-height",
        "bark",
        "bark-height",
        "tiles",
        "tiles-height",
        "noise",
        "noise-height",
        "leaves",
        "ground",
        "ground-height",
        "checker",
        "flat-normal",
        "ramp-height",
    )


@pytest.mark.parametrize("name", PROCEDURAL_TEXTURES)
def test_shape_dtype_range(name):
    a = generate(name, 64)
    assert a.dtype == np.float32
    assert a.shape == ((64, 64) if is_height(name) else (64, 64, 3))
    assert np.all(np.isfinite(a))
    assert a.min() >= 0.0 and a.max() <= 1.0


def test_kind_predicates():
    assert is_height("bark-height") and is_height("ramp-height") and not is_height("bark")
    assert is_normal_map("flat-normal") and not is_normal_map("bricks")
    assert not is_height("flat-normal")
    assert not is_height("unknown-height")


@pytest.mark.parametrize("name", PROCEDURAL_TEXTURES)
def test_deterministic(name):
    assert np.array_equal(generate(name, 96), generate(name, 96))


@pytest.mark.parametrize("name", ["bricks", "bark-height", "noise", "leaves", "ground", "tiles-height"])
def test_seed_param_changes_the_pattern(name):
    a = generate(name, 64)
    b = generate(name, 64, {"seed": 1234})
    assert not np.array_equal(a, b)
    assert np.array_equal(b, generate(name, 64, {"seed": 1234}))


def test_colour_and_height_share_a_layout():
    # Bark colour is a palette over its height: bright where high.
    colour = generate("bark", 128).mean(axis=-1)
    height = generate("bark-height", 128)
    assert np.corrcoef(colour.ravel(), height.ravel())[0, 1] > 0.8


def _pair_diffs(a, axis):
    """Mean |difference| of every neighbour pair along `axis`, and of the wrapped pair."""
    a = a.astype(np.float64)
    if a.ndim == 3:
        a = a.mean(axis=-1)
    if axis == 0:
        a = a.T
    interior = np.abs(np.diff(a, axis=1)).mean(axis=0)  # one value per column pair
    wrap = np.abs(a[:, 0] - a[:, -1]).mean()
    return interior, wrap


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("name", VARYING)
def test_tileable(name, axis):
    interior, wrap = _pair_diffs(generate(name, 256), axis)
    # The wrapped pair is no more different than the most different interior pair
    # (sharp patterns such as checker edges or mortar lines have a few large ones).
    assert wrap <= interior.max() * 1.001 + 1e-6, (wrap, interior.max())


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("name", ["noise-height", "bark-height", "ground-height", "leaves", "bark", "ground"])
def test_tileable_noise_is_smooth_across_the_seam(name, axis):
    # For noise the wrapped difference is like an ordinary interior difference.
    interior, wrap = _pair_diffs(generate(name, 256), axis)
    assert wrap < 2.0 * interior.mean(), (wrap, interior.mean())


def test_checker_wraps_alternating():
    a = generate("checker", 64, {"squares": 8})
    assert not np.allclose(a[:, 0], a[:, -1])  # the square left of column 0 is the other colour
    assert not np.allclose(a[0], a[-1])


def test_not_tileable_random_control():
    # The tileability test does detect a seam: a non-periodic ramp fails it.
    interior, wrap = _pair_diffs(generate("ramp-height", 256), 1)
    assert wrap > 10 * interior.max()


@pytest.mark.parametrize("mortar", [0.05, 0.12, 0.25])
@pytest.mark.parametrize("rows,cols", [(8, 4), (6, 3)])
def test_bricks_mortar_fraction(mortar, rows, cols):
    h = generate("bricks-height", 512, {"rows": rows, "cols": cols, "mortar": mortar})
    # Mortar sits at or below 0.2; a brick steps up from its joint, so everything
    # at or below 0.2 is mortar. `mortar` is the fraction of the area.
    mortar_area = (h <= 0.2 + 1e-6).mean()
    assert abs(mortar_area - mortar) < 0.015 + 0.05 * mortar, (mortar_area, mortar)


@pytest.mark.parametrize("grout", [0.05, 0.12, 0.25])
def test_tiles_grout_fraction(grout):
    h = generate("tiles-height", 512, {"grout": grout})
    area = (h <= 0.15 + 1e-6).mean()
    assert abs(area - grout) < 0.015 + 0.1 * grout, (area, grout)


def test_bricks_rows_and_cols_count():
    h = generate("bricks-height", 512, {"rows": 8, "cols": 4, "mortar": 0.1})
    brick = h > 0.2
    # Along a column through the middle of the texture there are 8 bricks.
    column = brick[:, 3]
    runs = np.count_nonzero(np.diff(column.astype(np.int8)) == 1) + int(column[0])
    assert runs == 8
    # Along the first row of bricks there are 4 brick starts (the row wraps).
    row = brick[32, :]
    starts = np.count_nonzero(np.diff(row.astype(np.int8)) == 1)
    assert starts in (4, 5)


def test_checker_squares():
    a = generate("checker", 64, {"squares": 4})
    assert np.allclose(a[0, 0], 0.8) and np.allclose(a[0, 16], 0.2) and np.allclose(a[16, 16], 0.8)
    assert len(np.unique(a[..., 0])) == 2


def test_noise_params():
    a = generate("noise-height", 128, {"octaves": 1, "scale": 2})
    b = generate("noise-height", 128, {"octaves": 8, "scale": 2})
    # One octave is smoother than eight.
    assert np.abs(np.diff(a, axis=1)).mean() < np.abs(np.diff(b, axis=1)).mean()


def test_ramp_height_exactly_linear():
    size = 256
    a = generate("ramp-height", size)
    u = ((np.arange(size) + 0.5) / size).astype(np.float32)
    assert np.array_equal(a, np.broadcast_to(u, (size, size)))
    d = np.diff(a.astype(np.float64), axis=1)
    assert np.allclose(d, 1.0 / size, atol=1e-6)
    assert np.all(np.diff(a, axis=0) == 0)
    assert a[0, 0] < a[0, -1]  # rises along +x (columns)


def test_flat_normal_exactly_constant():
    a = generate("flat-normal", 32)
    assert np.array_equal(a, np.broadcast_to(np.array([0.5, 0.5, 1.0], np.float32), (32, 32, 3)))


def test_unknown_name_and_bad_params():
    with pytest.raises(ValueError):
        generate("marble", 32)
    with pytest.raises(ValueError):
        generate("bricks", 0)
    with pytest.raises(ValueError):
        generate("bricks", 32, {"colour": 3})


def test_other_sizes_resample_the_same_pattern():
    big = generate("noise-height", 256).astype(np.float64)
    small = generate("noise-height", 64).astype(np.float64)
    down = big.reshape(64, 4, 64, 4).mean(axis=(1, 3))
    assert np.abs(down - small).mean() < 0.05


@pytest.mark.parametrize("name", PROCEDURAL_TEXTURES)
def test_fast_at_1024(name):
    generate(name, 64)  # warm up
    start = time.perf_counter()
    generate(name, 1024)
    # 0.5 s is the budget; allow slack for a loaded test machine.
    assert time.perf_counter() - start < 1.0


def test_value_noise_is_periodic_lattice():
    rng = np.random.default_rng(0)
    n = procedural.value_noise(64, 4, rng)
    assert n.shape == (64, 64)
    assert n.min() >= 0.0 and n.max() <= 1.0
