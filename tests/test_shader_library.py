"""ShaderLibrary: `#line` directives, so a compile error names the real file and line."""

import re
from pathlib import Path

import numpy as np
import pytest

from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from glrender.shader_library import ShaderLibrary, ShaderSourceError
from glrender.variants import BRDF_FILES, SHADOW_LOOKUP

ROOT = Path(__file__).resolve().parent.parent
VERTEX = "in vec3 p;\nvoid main() { gl_Position = vec4(p, 1.0); }\n"
HELPER = "vec3 shade(vec3 c) {\n    return c;\n}\n"  # 3 lines


def compile_error(gl, root: Path, files: dict, defines=None, includes=()) -> str:
    for name, text in {"main.vert": VERTEX, **files}.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    library = ShaderLibrary(gl.ctx, root=root)
    with pytest.raises(ShaderSourceError) as error:
        library.program("main.vert", "main.frag", defines, includes)
    message = str(error.value)
    assert not re.search(r"^\d+:\d+\(\d+\)", message, re.MULTILINE), message  # nothing left unmapped
    return message


MAIN = 'out vec4 color;\n#include "inc/helper.glsl"\nvoid main() {\n    color = vec4(shade(vec3(1.0)), 1.0);\n}\n'


@pytest.mark.parametrize(
    "error",
    [
        "float broken() {\n    return undefined_thing;\n}\n",  # semantic: Mesa loses the source number
        "float broken() {\n    return 1.0 +;\n}\n",  # syntax
        "\n#error deliberate\n\n",  # preprocessor
    ],
    ids=["semantic", "syntax", "preprocessor"],
)
def test_an_error_in_an_include_names_the_include_and_its_line(gl_default, tmp_path, error):
    message = compile_error(gl_default, tmp_path, {"main.frag": MAIN, "inc/helper.glsl": HELPER + error})
    assert re.search(r"^inc/helper\.glsl:5:\d+: (preprocessor )?error", message, re.MULTILINE), message


def test_an_error_in_the_main_file_after_an_include_names_the_main_file(gl_default, tmp_path):
    main = MAIN.replace("    color = vec4", "    color = nope;\n    color = vec4")
    message = compile_error(gl_default, tmp_path, {"main.frag": main, "inc/helper.glsl": HELPER})
    assert re.search(r"^main\.frag:4:\d+: error: `nope' undeclared", message, re.MULTILINE), message


def test_an_include_in_a_skipped_group_keeps_the_lines_after_it(gl_default, tmp_path):
    main = 'out vec4 color;\n#ifdef UNUSED\n#include "inc/helper.glsl"\n#endif\nvoid main() {\n    color = nope;\n}\n'
    message = compile_error(gl_default, tmp_path, {"main.frag": main, "inc/helper.glsl": HELPER})
    assert re.search(r"^main\.frag:6:\d+: error", message, re.MULTILINE), message


def test_variant_includes_are_numbered_in_order_of_first_inclusion(gl_default, tmp_path):
    main = MAIN.replace("void main", "// @variant-includes\nvoid main")
    files = {
        "main.frag": main,
        "inc/helper.glsl": '#include "inc/a.glsl"\n' + HELPER,
        "inc/a.glsl": "// a\n",
        "inc/b.glsl": "// b\nfloat b() { return missing; }\n",
    }
    message = compile_error(gl_default, tmp_path, files, includes=("inc/a.glsl", "inc/b.glsl"))
    assert re.search(r"^inc/b\.glsl:2:\d+: error: `missing' undeclared", message, re.MULTILINE), message
    library = ShaderLibrary(gl_default.ctx, root=tmp_path)
    text, table = library.expand("main.frag", {"X": 1}, ("inc/a.glsl", "inc/b.glsl"))
    assert table == ["main.frag", "inc/helper.glsl", "inc/a.glsl", "inc/b.glsl"]
    assert text.splitlines()[:3] == ["#version 410 core", "#define X 1", "#line 1 0"]
    assert text.count("// a") == 1 and "#include" not in text


# A spread of the real variants: every BRDF, every shading mode, every shadow-map layout and filter.
LIGHTING = (
    [
        (
            {
                "SHADING_PIXEL": 1,
                "HAS_NORMAL": 1,
                "HAS_UV": 1,
                "HAS_DIFFUSE_MAP": 1,
                "HAS_SPECULAR_MAP": 1,
                "HAS_NORMAL_MAP": 1,
                "HAS_TANGENT": 1,
                "HAS_PARALLAX": 1,
            },
            (brdf,),
        )
        for brdf in BRDF_FILES.values()
    ]
    + [
        (
            {f"SHADING_{s}": 1, "HAS_NORMAL": s != "FLAT", "HAS_POSITIONAL": 1, "HAS_SPOT": 1, "LIGHT_COUNT": 4},
            ("brdf/cook_torrance.glsl",),
        )
        for s in ("VERTEX", "FLAT")
    ]
    + [
        (
            {"SHADING_PIXEL": 1, "HAS_NORMAL": 1, "HAS_SHADOW_MAP": 1, f"SHADOW_FILTER_{f}": 1, **layout},
            ("brdf/blinn_phong.glsl", SHADOW_LOOKUP),
        )
        for f in ("NONE", "HW", "PCF3", "PCF5", "POISSON", "PCSS")
        for layout in ({"SHADOW_SPOT": 1}, {"SHADOW_CUBE": 1}, {"SHADOW_CASCADES": 4})
    ]
)


def test_the_real_shader_variants_compile(gl_default):
    library = ShaderLibrary(gl_default.ctx)
    for defines, includes in LIGHTING:
        library.program("lighting.vert", "lighting.frag", defines, includes)
    library.program(
        "prepass.vert",
        "prepass.frag",
        {
            "HAS_UV": 1,
            "HAS_DIFFUSE_MAP": 1,
            "HAS_EMISSION_MAP": 1,
            "HAS_PARALLAX": 1,
            "HAS_NORMAL": 1,
            "HAS_TANGENT": 1,
        },
    )
    for tonemap in (None, "TONEMAP_REINHARD", "TONEMAP_ACES"):
        library.program("fullscreen.vert", "resolve.frag", {tonemap: 1} if tonemap else {})
    library.program("shadow_depth.vert", "shadow_depth.frag")
    for extra in ({}, {"CPU_SILHOUETTE": 1}, {"NO_EXTRUDE": 1}):
        library.program("shadow_volume.vert", "shadow_volume.frag", extra)
    assert library.compiled_count == len(LIGHTING) + 8
    library.release()


def test_the_example_scene_renders(gl_default):
    scene = load_scene(ROOT / "scenes" / "simple.json", overrides=["settings.width=40", "settings.height=30"])
    with Renderer(scene, context=gl_default) as renderer:
        frame = renderer.render()
    assert np.isfinite(frame.hdr).all() and frame.hdr.max() > 0
