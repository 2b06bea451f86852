"""The command line: outputs, exit codes, batch behaviour, atomic writes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glrender import cli
from scenes import sphere_scene

ROOT = Path(__file__).resolve().parent.parent


def write_scene(folder, name="scene.json", **kw):
    data = sphere_scene(
        {"diffuse": [0.8, 0.5, 0.2]}, [{"type": "directional", "direction": [0, -1, -1]}], subdivisions=3, **kw
    )
    path = folder / name
    path.write_text(json.dumps(data))
    return path


def test_render_writes_png_of_requested_size(tmp_path, capsys):
    scene = write_scene(tmp_path)
    out = tmp_path / "out.png"
    assert cli.main(["render", str(scene), "-o", str(out), "--size", "40x30", "--backend", "egl"]) == 0
    image = np.asarray(Image.open(out))
    assert image.shape == (30, 40, 3)
    assert image[15, 20].max() > 100 and image[0, 0].max() == 0  # ball lit, background black
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_set_overrides_a_value(tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "out.png"
    assert (
        cli.main(["render", str(scene), "-o", str(out), "--size", "40x30", "--set", "settings.background=[1,0,0]"]) == 0
    )
    assert tuple(np.asarray(Image.open(out))[0, 0]) == (255, 0, 0)


def test_bad_scene_exits_2_naming_file_and_place(tmp_path, capsys):
    data = sphere_scene({}, [])
    data["nodes"][0]["material"] = "brick"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "bad.png"
    assert cli.main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f'{path}: nodes[0].material: unknown material "brick" (known: "m")' in err
    assert not out.exists()


def test_batch_keeps_going_past_a_bad_scene(tmp_path, capsys):
    good1 = write_scene(tmp_path, "a.json", width=32, height=24)
    bad = tmp_path / "b.json"
    bad.write_text("{ not json")
    good2 = write_scene(tmp_path, "c.json", width=32, height=24)
    outdir = tmp_path / "renders"
    code = cli.main(["render", str(good1), str(bad), str(good2), "-o", f"{outdir}/"])
    assert code == 2
    assert sorted(p.name for p in outdir.iterdir()) == ["a.png", "c.png"]
    assert "b.json: line 1" in capsys.readouterr().err


def test_validate_reports_ok_and_errors(tmp_path, capsys):
    good = write_scene(tmp_path)
    assert cli.main(["validate", str(good)]) == 0
    assert "ok" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "glrender-scene/1", "camera": {"fov_y": -3}}))
    assert cli.main(["validate", str(bad)]) == 2
    assert "camera.fov_y" in capsys.readouterr().err


def test_outside_paths_are_refused_unless_allowed(tmp_path, capsys):
    (tmp_path / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    folder = tmp_path / "scene"
    folder.mkdir()
    data = sphere_scene({}, [])
    data["meshes"]["ball"] = {"file": "../mesh.obj"}
    path = folder / "s.json"
    path.write_text(json.dumps(data))
    assert cli.main(["validate", str(path)]) == 2
    assert "outside the scene's folder" in capsys.readouterr().err
    assert cli.main(["validate", str(path), "--allow-outside-paths"]) == 0


def test_hdr_and_depth_outputs(tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "o.png"
    assert cli.main(["render", str(scene), "-o", str(out), "--size", "32x24", "--hdr", "--depth"]) == 0
    hdr = np.load(tmp_path / "o.hdr.npy")
    depth = np.load(tmp_path / "o.depth.npy")
    assert hdr.shape == (24, 32, 3) and depth.shape == (24, 32)
    assert depth.min() < 1.0 and depth.max() == 1.0


def test_info_prints_renderer(capsys):
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out
    assert "renderer:" in out and "llvmpipe" in out.lower()


def test_plan_prints_passes(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert cli.main(["plan", str(scene), "--shading", "forward"]) == 0
    out = capsys.readouterr().out
    assert "depth + ambient" in out and "lighting: light0" in out
    assert cli.main(["plan", str(scene), "--shading", "single"]) == 0
    out = capsys.readouterr().out
    assert "depth + ambient" not in out and "ambient + lighting: light0" in out and "with_ambient=True" in out


def test_missing_gl_gives_one_clear_message_and_exit_1(tmp_path):
    """With no usable libEGL/libOSMesa the CLI names the packages, without a traceback."""
    scene = write_scene(tmp_path)
    code = (
        "import ctypes.util, sys; ctypes.util.find_library = lambda name: None\n"
        "import moderngl\n"
        "def fail(*a, **k): raise RuntimeError('no EGL display')\n"
        "moderngl.create_standalone_context = fail\n"
        "import ctypes\n_cdll = ctypes.CDLL\n"
        "def cdll(name, *a, **k):\n"
        "    if 'OSMesa' in str(name): raise OSError('libOSMesa.so.8: cannot open shared object file')\n"
        "    return _cdll(name, *a, **k)\n"
        "ctypes.CDLL = cdll\n"
        "from glrender import cli; sys.exit(cli.main(sys.argv[1:]))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, "render", str(scene), "-o", str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert "libegl1" in result.stderr and "libosmesa6" in result.stderr
    assert not (tmp_path / "x.png").exists()


def test_help_everywhere():
    for args in (
        ["--help"],
        ["render", "--help"],
        ["batch", "--help"],
        ["validate", "--help"],
        ["plan", "--help"],
        ["info", "--help"],
        ["bench", "--help"],
    ):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(args)
        assert exit_info.value.code == 0
