"""Hostile and oversized input (issue 14): every case ends in exit 0 with a correct image or
exit 2 with a located message, within 30 s and 2 GiB peak RSS (measured in a child process).

The cases run through `glrender.cli.main` in one child per backend (tests/hostile.py); the
rendering cases run on EGL and on OSMesa.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from glrender.limits import MAX_PRIMITIVE_TRIANGLES, driver_limits
from tests import hostile_files as hf
from tests.hostile import PEAK_RSS_LIMIT, assert_located_refusal, run_batch

HUGE = 10**400


def _set(path, value):
    def edit(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


def _texture(kind, **params):
    def edit(data):
        data["textures"] = {"t": {"procedural": kind, "size": 64, **params}}
        data["materials"]["red"]["diffuse_map"] = "t"

    return edit


def _shadowed_lights(count, size):
    def edit(data):
        data["nodes"] = data["nodes"][:2] + [
            {
                "name": f"lamp{i}",
                "translation": [i - count / 2, 4, 2],
                "light": {
                    "type": "point",
                    "intensity": 1,
                    "radius": 15,
                    "shadows": "map",
                    "shadow_map": {"size": size},
                },
            }
            for i in range(count)
        ]

    return edit


def _six_big_textures(data):
    data["textures"] = {f"t{i}": {"procedural": "noise", "size": 4096} for i in range(6)}
    for i in range(6):
        data["materials"][f"m{i}"] = {"model": "lambert", "diffuse_map": f"t{i}"}
        data["nodes"].append({"name": f"n{i}", "mesh": "ball", "material": f"m{i}", "translation": [i, 0, 0]})


# name -> (scene edits, extra CLI arguments, the fragments the message must hold); None: exit 0
SCENE_CASES = {
    "width-100000": (_set(["settings", "width"], 100000), [], ["settings.width", "16384"]),
    "size-20000": (_set(["settings", "height"], 20000), [], ["settings.height", "16384"]),
    "width-401-digits": (_set(["settings", "width"], HUGE), [], ["settings.width", "401 digits"]),
    "radius-401-digits": (_set(["meshes", "ball", "radius"], HUGE), [], ["meshes.ball.radius", "401 digits"]),
    "fov-401-digits": (_set(["camera", "fov_y"], -HUGE), [], ["camera.fov_y", "401 digits"]),
    "up-1e308": (_set(["camera", "up"], [1e308, 1, 0]), [], ["camera.up[0]", "1e+308"]),
    "mortar-wide": (_texture("bricks", mortar="wide"), [], ["textures.t.mortar", "expected a number"]),
    "count-array": (_texture("tiles", count=[1, 2]), [], ["textures.t.count", "expected an integer"]),
    "squares-1e308": (_texture("checker", squares=1e308), [], ["textures.t.squares", "4096"]),
    "octaves-14": (_texture("noise", octaves=14), [], ["textures.t.octaves", "12"]),
    "unknown-parameter": (_texture("noise", grout=0.1), [], ["textures.t.grout", "unknown parameter"]),
    "subdivisions-6000": (_set(["meshes", "floor", "subdivisions"], 6000), [], ["meshes.floor.subdivisions"]),
    "torus-too-many-triangles": (
        _set(["meshes", "ball"], {"primitive": "torus", "segments": 4096, "sides": 4096}),
        [],
        ["meshes.ball", f"the limit is {MAX_PRIMITIVE_TRIANGLES}"],
    ),
    "six-4096-textures": (_six_big_textures, [], ["textures", "procedural texels"]),
    "16-lights-8192-maps": (_shadowed_lights(16, 8192), [], ["estimated", "shadow atlas", "--max-memory"]),
    "pixels-times-lights": (
        lambda d: (d["settings"].update(width=8192, height=4096), _shadowed_lights(40, 16)(d)),
        [],
        ["nodes", "8192x4096 pixels times 40 lights"],
    ),
    "budget-flag": (_set(["settings", "width"], 4096), ["--max-memory", "16M"], ["estimated", "16.0 MiB"]),
    "set-401-digits": (lambda d: None, ["--set", "settings.width=" + "9" * 401], ["settings.width", "401 digits"]),
    "set-nested": (
        lambda d: None,
        ["--set", "settings.width=" + "[" * 5000 + "]" * 5000],
        ["override", "nested too deeply"],
    ),
}
RENDER_CASES = {
    "samples-8": (_set(["settings", "samples"], 8), [], ["settings.samples", "maximum of"]),
    "samples-16": (_set(["settings", "samples"], 16), [], ["settings.samples", "maximum of"]),
    "radius-1e-7": (_set(["meshes", "ball", "radius"], 1e-7), [], None),
    "no-ball": (lambda d: d["nodes"].pop(1), [], None),
    "mtllib-fifo": (lambda d: hf.with_mesh_file(d, "fifo_mtl.obj"), [], None),
    "no-mtllib": (lambda d: hf.with_mesh_file(d, "cube.obj"), [], None),
    "gltf-inside": (lambda d: hf.with_mesh_file(d, "inside.gltf"), [], None),
    "gltf-outside": (lambda d: hf.with_mesh_file(d, "outside.gltf"), [], ["meshes.ball.file", "cannot read mesh"]),
    "obj-gz-bomb": (lambda d: hf.with_mesh_file(d, "bomb.obj.gz"), [], ["meshes.ball.file", "inflates beyond"]),
    "obj-bz2-bomb": (lambda d: hf.with_mesh_file(d, "bomb.obj.bz2"), [], ["meshes.ball.file", "inflates beyond"]),
    "zip-bomb": (lambda d: hf.with_mesh_file(d, "bomb.zip"), [], ["meshes.ball.file", "inflates beyond"]),
    "png16-idat-bomb": (_set(["textures"], {"t": {"file": "bomb16.png"}}), [], ["texture 't'", "inflates beyond"]),
    "png8-idat-bomb": (_set(["textures"], {"t": {"file": "bomb8.png"}}), [], None),
    "png-8192": (_set(["textures"], {"t": {"file": "huge.png"}}), [], ["estimated", "texture 't'"]),
    "black-checker": (_texture("checker", size=4, color_a=[0, 0, 0], color_b=[0, 0, 0]), [], None),
}
for _name in ("png16-idat-bomb", "png8-idat-bomb", "png-8192"):
    _edit = RENDER_CASES[_name][0]
    RENDER_CASES[_name] = (
        lambda d, _edit=_edit: (_edit(d), d["materials"]["red"].update(diffuse_map="t")),
        *RENDER_CASES[_name][1:],
    )


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    scenes = root / "scenes"
    scenes.mkdir()
    (scenes / "cube.obj").write_text(hf.CUBE_OBJ)
    hf.fifo(scenes / "lib.mtl")
    (scenes / "fifo_mtl.obj").write_text("mtllib lib.mtl\n" + hf.CUBE_OBJ)
    hf.gltf_triangle(scenes, "inside.gltf", "inside.bin", scenes / "inside.bin")
    hf.gltf_triangle(scenes, "outside.gltf", "../outside.bin", root / "outside.bin")
    hf.gzip_bomb(scenes / "bomb.obj.gz")
    hf.bz2_bomb(scenes / "bomb.obj.bz2")
    hf.zip_bomb(scenes / "bomb.zip")
    hf.png_idat_bomb(scenes / "bomb16.png", 16)
    hf.png_idat_bomb(scenes / "bomb8.png", 8)
    hf.huge_png(scenes / "huge.png")
    hf.fifo(scenes / "fifo.json")
    (scenes / "folder.json").mkdir()
    return scenes


def _scene_file(folder, name, edit):
    return hf.write_json(folder / f"{name}.json", hf.scene(edit=edit))


def _argv(command, path, extra, backend=None, out=None):
    argv = [command, str(path), *extra]
    if command == "render":
        argv += ["-o", str(out), "--backend", backend, "--quiet"]  # stderr then holds problems only
    return argv


def _budget_case(name):
    """Cases refused by the resource check (render, validate), which `plan` does not make."""
    return any(f in ("estimated", "procedural texels") or "pixels times" in f for f in SCENE_CASES[name][2])


@pytest.fixture(scope="module")
def loader_outcomes(folder):
    """Every scene case through render (EGL), validate and plan; the odd scene paths too."""
    argvs, keys = [], []
    for name, (edit, extra, _) in SCENE_CASES.items():
        path = _scene_file(folder, name, edit)
        for command in ("render", "validate", "plan"):
            if (command == "plan" and "--max-memory" in extra) or (command == "validate" and "--set" in extra):
                continue  # options those commands do not have
            argvs.append(_argv(command, path, extra, "egl", folder / f"{name}.png"))
            keys.append((name, command))
    for name in ("fifo.json", "folder.json"):
        for command in ("render", "validate"):
            argvs.append(_argv(command, folder / name, [], "egl", folder / "x.png"))
            keys.append((name, command))
    argvs.append(_argv("validate", "/dev/zero", []))
    keys.append(("/dev/zero", "validate"))
    outcomes, peak = run_batch(argvs)
    return dict(zip(keys, outcomes)), peak


@pytest.fixture(scope="module", params=["egl", "osmesa"])
def render_outcomes(request, folder):
    backend = request.param
    argvs = []
    for name, (edit, extra, _) in RENDER_CASES.items():
        path = _scene_file(folder, name, edit)
        argvs.append(_argv("render", path, extra, backend, folder / f"{name}-{backend}.png"))
    validated = ("png-8192", "gltf-outside", "obj-gz-bomb", "zip-bomb", "mtllib-fifo")
    argvs += [_argv("validate", folder / f"{name}.json", []) for name in validated]
    outcomes, peak = run_batch(argvs)
    return backend, dict(zip([*RENDER_CASES, *(f"validate {n}" for n in validated)], outcomes)), peak


@pytest.mark.parametrize("name", SCENE_CASES)
def test_scene_case_is_a_located_refusal(loader_outcomes, folder, name):
    outcomes, peak = loader_outcomes
    for command in ("render", "validate", "plan"):
        outcome = outcomes.get((name, command))
        if outcome is None:
            continue
        if command == "plan" and _budget_case(name):  # plan allocates nothing: no budget to check
            assert outcome.rc == 0, outcome.stderr
            continue
        assert_located_refusal(outcome, str(folder / f"{name}.json"), *SCENE_CASES[name][2])
    assert peak < PEAK_RSS_LIMIT, f"peak RSS {peak / 2**30:.2f} GiB"
    assert not (folder / f"{name}.png").exists()


@pytest.mark.parametrize(
    "name, fragment",
    [("fifo.json", "not a regular file (a FIFO)"), ("folder.json", "not a regular file (a folder)")],
)
def test_scene_path_that_is_not_a_regular_file(loader_outcomes, folder, name, fragment):
    outcomes, _ = loader_outcomes
    for command in ("render", "validate"):
        assert_located_refusal(outcomes[(name, command)], str(folder / name), fragment)


def test_dev_zero_as_the_scene_is_refused_at_once(loader_outcomes):
    outcomes, peak = loader_outcomes
    assert_located_refusal(outcomes[("/dev/zero", "validate")], "/dev/zero", "a character device")
    assert outcomes[("/dev/zero", "validate")].seconds < 2 and peak < PEAK_RSS_LIMIT


def _image(folder, name, backend):
    return np.asarray(Image.open(folder / f"{name}-{backend}.png"))


def test_render_cases(render_outcomes, folder, request):
    backend, outcomes, peak = render_outcomes
    context = request.getfixturevalue(f"{backend}_context")
    assert peak < PEAK_RSS_LIMIT, f"peak RSS {peak / 2**30:.2f} GiB"
    for name, (_edit, _extra, fragments) in RENDER_CASES.items():
        outcome = outcomes[name]
        if fragments is None:
            assert outcome.rc == 0 and "Traceback" not in outcome.stderr and not outcome.stderr, (name, outcome)
            assert outcome.seconds < 30
        else:
            assert_located_refusal(outcome, str(folder / f"{name}.json"), *fragments)
            assert not (folder / f"{name}-{backend}.png").exists()
    # The driver's own limit is stated (GL_MAX_SAMPLES of this context).
    assert f"maximum of {driver_limits(context.ctx).max_samples} in the driver" in outcomes["samples-8"].stderr
    # A sub-pixel sphere renders as nothing at all: the image of the scene without it.
    assert np.array_equal(_image(folder, "radius-1e-7", backend), _image(folder, "no-ball", backend))
    # A mtllib that is a FIFO is skipped (glrender does not use materials of mesh files).
    assert np.array_equal(_image(folder, "mtllib-fifo", backend), _image(folder, "no-mtllib", backend))
    # The glTF buffer inside the folder is read (the triangle covers pixels the floor does not).
    assert not np.array_equal(_image(folder, "gltf-inside", backend), _image(folder, "no-ball", backend))
    # An 8-bit PNG with an oversized IDAT: Pillow stops at the image's size; it is a black 4x4
    # texture, the same as a black 4x4 checker.
    assert np.array_equal(_image(folder, "png8-idat-bomb", backend), _image(folder, "black-checker", backend))
    # validate refuses the same, from headers: nothing decoded, the glTF buffer only checked.
    for name in ("png-8192", "gltf-outside", "obj-gz-bomb", "zip-bomb"):
        assert_located_refusal(outcomes[f"validate {name}"], str(folder / f"{name}.json"), *RENDER_CASES[name][2])
    assert outcomes["validate mtllib-fifo"].rc == 0
