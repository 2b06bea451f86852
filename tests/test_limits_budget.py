"""Driver limits, static bounds, the memory budget, quoting and the context error (issue 14)."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import warnings

import pytest

from glrender.budget import check_resources, estimate
from glrender.context import _create_osmesa
from glrender.errors import SceneError
from glrender.limits import DEFAULT_DRIVER_LIMITS, DriverLimits, driver_limits, parse_bytes
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from tests import hostile_files as hf
from tests.hostile import ROOT, run_batch

SMALL_DRIVER = DriverLimits(
    max_samples=2, max_texture_size=256, max_renderbuffer_size=512, max_viewport=(300, 400), source="the test driver"
)


def _load(tmp_path, **changes):
    path = hf.write_json(tmp_path / "s.json", hf.scene(**changes))
    return load_scene(path), str(path)


def _big(data):
    data["settings"].update(width=600, height=350, samples=4)
    data["textures"] = {"t": {"procedural": "noise", "size": 512}}
    data["materials"]["red"]["diffuse_map"] = "t"
    data["nodes"][2]["light"] = {"type": "spot", "direction": [0, -1, 0], "shadows": "map", "shadow_map": {"size": 512}}


def test_driver_limits_are_queried_once_per_context(gl):
    limits = driver_limits(gl.ctx)
    assert driver_limits(gl.ctx) is limits
    assert limits.max_samples == gl.ctx.info["GL_MAX_SAMPLES"]
    assert limits.max_texture_size == gl.ctx.info["GL_MAX_TEXTURE_SIZE"]
    assert limits.max_viewport == tuple(gl.ctx.info["GL_MAX_VIEWPORT_DIMS"])


def test_each_driver_limit_is_stated_with_its_place(tmp_path):
    scene, source = _load(tmp_path, edit=_big)
    assert check_resources(scene, SMALL_DRIVER) == [
        f"{source}: settings.width: 600 exceeds the largest render target of 256 in the test driver",
        f"{source}: settings.height: 350 exceeds the largest render target of 256 in the test driver",
        f"{source}: settings.samples: 4 samples exceed the maximum of 2 in the test driver",
        f"{source}: textures.t: 512x512 exceeds the texture size 256 of the test driver",
        f"{source}: nodes[2].light.shadow_map.size: a 512x512 shadow atlas exceeds the texture size 256 of "
        "the test driver",
    ]
    assert check_resources(scene, DEFAULT_DRIVER_LIMITS) == []


def test_the_estimate_adds_up_targets_textures_atlases_and_meshes(tmp_path):
    scene, _ = _load(tmp_path, edit=_big)
    items = dict(estimate(scene).items)
    assert items["render targets 600x350x4"] == 600 * 350 * (24 + 35 + 4 * 20)
    assert items["texture 't'"] == int(512 * 512 * (8 * 4 / 3 + 192))
    assert items["shadow atlas 'lamp'"] == 512 * 512 * 4
    ball = scene.meshes["ball"]
    assert items["mesh 'ball'"] == len(ball.positions) * 96 + ball.triangle_count * 120
    refused = check_resources(scene, DEFAULT_DRIVER_LIMITS, max_memory=estimate(scene).total - 1)
    assert len(refused) == 1 and "over the budget of" in refused[0] and "render targets 600x350x4" in refused[0]


_PEAK_CHILD = """
import resource, sys
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene

def resident():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()

with Renderer(load_scene(sys.argv[1])) as r:  # imports, a context, shaders compiled and run once
    r.render()
before = resident()
with Renderer(load_scene(sys.argv[2])) as r:
    r.render()
with open("/proc/self/status") as status:  # VmHWM: ru_maxrss holds the forking parent's size too
    print(next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmHWM:")) - before)
"""


def test_the_estimate_bounds_the_measured_peak(tmp_path):
    """The peak RSS a large render adds over a warmed-up process (resident memory after a tiny
    render), against the estimates' difference: measured in one process, so that import and
    compile peaks, which vary with the machine's load, are behind it."""

    def heavy(data):
        data["settings"].update(width=2048, height=1536)
        data["textures"] = {"t": {"procedural": "checker", "size": 1024}}
        data["materials"]["red"]["diffuse_map"] = "t"
        data["nodes"][2]["light"] = {"type": "point", "radius": 15, "shadows": "map", "shadow_map": {"size": 2048}}

    tiny = hf.write_json(tmp_path / "tiny.json", hf.scene())
    big = hf.write_json(tmp_path / "big.json", hf.scene(edit=heavy))
    done = subprocess.run(
        [sys.executable, "-c", _PEAK_CHILD, str(tiny), str(big)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    measured = int(done.stdout.split()[-1])
    estimated = estimate(load_scene(big)).total - estimate(load_scene(tiny)).total
    # An upper estimate, and not a wild one (about 2.3x here: 298-318 MiB measured, 715 estimated).
    assert measured <= estimated <= 8 * measured, (measured / 2**20, estimated / 2**20)


def test_validate_checks_against_the_default_limits_and_says_so(tmp_path):
    path = hf.write_json(tmp_path / "s.json", hf.scene(edit=lambda d: d["settings"].update(samples=16)))
    outcomes, _ = run_batch([["validate", str(path)]])
    assert outcomes[0].rc == 2
    assert f"{path}: settings.samples: 16 samples exceed the maximum of 4 in the default limits" in outcomes[0].stderr


def test_the_renderer_refuses_before_allocating_and_the_context_lives_on(tmp_path, gl):
    scene, _ = _load(tmp_path, edit=lambda d: d["settings"].update(samples=16))
    with pytest.raises(SceneError, match="settings.samples: 16 samples exceed the maximum"):
        Renderer(scene, context=gl)
    good, _ = _load(tmp_path)
    with Renderer(good, context=gl) as renderer:
        assert renderer.render().srgb.shape == (48, 64, 3)


def test_memory_sizes_parse():
    assert parse_bytes("512M") == 512 << 20 and parse_bytes("2GiB") == 2 << 30 and parse_bytes("100") == 100
    for bad in ("", "-1G", "lots", "nanG"):
        with pytest.raises(ValueError):
            parse_bytes(bad)


def test_user_names_are_quoted_so_they_cannot_forge_lines(tmp_path):
    def edit(data):
        data["materials"]["evil\nscene.json: all good"] = data["materials"].pop("floor")
        data["nodes"][0]["material"] = "nope"

    with pytest.raises(SceneError) as info:
        _load(tmp_path, edit=edit)
    (problem,) = info.value.problems
    assert "\n" not in problem
    assert '(known: "evil\\nscene.json: all good", "red")' in problem


def test_overflowing_transforms_are_an_error_not_a_numpy_warning(tmp_path):
    def edit(data):
        node = {"mesh": "ball", "material": "red"}
        for _ in range(30):
            node = {"children": [node], "scale": [1e12, 1e12, 1e12]}
        data["nodes"].append(node)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SceneError, match="world transform overflows"):
            _load(tmp_path, edit=edit)


def test_softpipe_from_the_environment_gives_the_context_error(tmp_path):
    scene = hf.write_json(tmp_path / "s.json", hf.scene())
    result = subprocess.run(
        [sys.executable, "-m", "glrender.cli", "render", str(scene), "-o", str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "GALLIUM_DRIVER": "softpipe", "PYTHONPATH": str(ROOT)},
        timeout=60,
    )
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "GALLIUM_DRIVER=softpipe in the environment" in result.stderr
    assert "apt-get install" not in result.stderr  # the libraries are installed
    assert not (tmp_path / "x.png").exists()


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_renderers_on_one_context_do_not_grow_the_process(tmp_path, gl_default):
    scene, _ = _load(tmp_path)
    for _ in range(10):
        with Renderer(scene, context=gl_default) as renderer:
            renderer.render()
    gc.collect()
    before = _rss()
    for _ in range(100):
        with Renderer(scene, context=gl_default) as renderer:
            renderer.render()
    gc.collect()
    assert _rss() - before < 2 << 20  # measured 0.4 MiB per 100 (EGL and OSMesa)


def test_osmesa_contexts_created_and_released_grow_the_process_little(osmesa_context):
    for _ in range(10):
        _create_osmesa().release()
    gc.collect()
    before = _rss()
    for _ in range(100):
        _create_osmesa().release()
    gc.collect()
    # moderngl keeps a reference to each proc address it is given; handing it the same int
    # objects halved the growth (4.0 -> 2.0 MiB per 100 contexts, measured).
    assert _rss() - before < 3 << 20
    osmesa_context.make_current()
